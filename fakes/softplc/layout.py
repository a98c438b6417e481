"""TwinCAT 3 memory layout of a program model: sizes, alignments, member offsets, areas.

Pure computation on ``model`` records (no values, no I/O). The rules, and where they come from:

- Elementary types are aligned to their size, capped at 8 (Beckhoff InfoSys, TC3 PLC "Alignment":
  TwinCAT 3 uses 8-byte alignment on every platform, so LREAL after BOOL sits at offset 8 even on
  the 32-bit x86 runtime). BOOL is one byte. STRING(n) is n+1 bytes at any byte address
  (InfoSys "Attribute 'pack_mode'": "Strings always at byte addresses").
- A struct or function block is aligned to its largest member's alignment and its size is padded
  to a multiple of that (InfoSys "Alignment", examples ST_Test1..3; Tc2_System
  F_GetStructMemberAlignment: {BYTE, LREAL} is 16 bytes at 8-byte alignment, 9 at 1-byte).
- ``{attribute 'pack_mode' := 'N'}`` caps every member's alignment and the struct's own at N;
  0 and 1 both mean byte packing (InfoSys "Attribute 'pack_mode'"). It applies to the type it is
  written on, not to the types nested in it.
- EXTENDS: the base type's members come first and the derived members start at the base's padded
  size (pytmc test .tmc files: ST_BP_ArbInternal extends ST_BeamParams at bit 1760, its first
  own member at bit 1760).
- A FUNCTION_BLOCK instance starts with a hidden ``__VFTABLEPOINTER`` (POINTER_SIZE), then one
  hidden interface pointer per interface in IMPLEMENTS, then its variables in declaration order,
  whatever the section (.tmc files of TcUnit and lcls-twincat: TON's IN at bit 32 on x86;
  FB_ADSTestResultFormatter IMPLEMENTS one interface, first member at bit 64; FB_DummyArbIO
  implements two, first member at bit 96; lcls-twincat-motion's FB_PositionState1D declares
  VAR_IN_OUT, VAR_INPUT, VAR_OUTPUT, VAR in that order and its .tmc keeps that order). VAR_IN_OUT
  is a pointer, arrays included. VAR CONSTANT is allocated in the instance too (TcUnit's
  FB_AdjustAssertFailureMessageToMax252CharLength lists its VAR CONSTANT
  MSG_FMT_STRING_MAX_NUMBER_OF_CHARACTERS at bit 11568); VAR_TEMP (stack) and VAR_STAT (one
  static copy per type) are not.
- BIT (only in a STRUCT or FUNCTION_BLOCK): one bit; BIT members declared one after another share
  a byte, the first in its least significant bit, a ninth starts the next byte, and the member
  after them starts at the next byte (InfoSys "BIT": "BIT elements, which are declared
  sequentially, are consolidated to bytes"; Tc3_BA2_Common's ST_BA_Byte, eight BITs, is a byte).
  A BIT run is byte aligned; in a UNION a BIT takes a byte like BOOL.
- Interface variables, POINTER TO and REFERENCE TO are POINTER_SIZE bytes, aligned to it.

Areas: TwinCAT assigns each variable its own offset, in an order of its own choosing (in a
generated .tmc, MAIN's and a GVL's variables interleave); clients must take offsets from the
symbol table. Here every GVL and every PROGRAM instance is one contiguous, 8-aligned block of
index group 0x4040, in model order. ``AT %I*`` and ``AT %Q*`` variables live in the process image
(0xF020 inputs, 0xF030 outputs) in declaration order; an explicit byte address such as ``%IB4`` or
``%QW2`` places the variable at that byte (TwinCAT addresses are byte addresses: ``%ID100`` holds
``%IW100`` and ``%IW102``). Single-bit addresses (``%IX1.3``) are refused: the image keeps one
byte per BOOL.
"""

from __future__ import annotations

import re
from dataclasses import dataclass

from fakes.softplc.declarations import BIT
from fakes.softplc.model import (
    POINTER_SIZE,
    AliasType,
    ArrayType,
    DataType,
    ElementaryType,
    EnumType,
    GlobalList,
    PointerType,
    PouKind,
    PouType,
    ProgramModel,
    ReferenceType,
    StringType,
    StructType,
    VarDecl,
    VarSection,
)
from fakes.softplc.tables import IG_INPUTS, IG_OUTPUTS, IG_PLC_MEMORY

# Flag memory (%M) of the PLC runtime (TwinCAT 3, port 851).
IG_FLAGS = 0x4020

NATURAL_PACK = 8  # TwinCAT 3 default alignment cap
VFTABLE_NAME = "__VFTABLEPOINTER"

# Sections whose variables occupy the FB or PROGRAM instance.
INSTANCE_SECTIONS = frozenset(
    {VarSection.INPUT, VarSection.OUTPUT, VarSection.IN_OUT, VarSection.LOCAL, VarSection.INST}
)

_ADDRESS = re.compile(r"^%([IQM])([XBWDL]?)(\*|\d+(?:\.\d+)*)$", re.IGNORECASE)
_AREA_OF_PREFIX = {"I": IG_INPUTS, "Q": IG_OUTPUTS, "M": IG_FLAGS}


class LayoutError(Exception):
    """A declaration the image cannot lay out as TwinCAT does; the message says where and why."""


@dataclass(frozen=True)
class Field:
    """One member of a struct or FB instance at its byte offset.

    ``decl`` is None for the hidden vtable and interface pointers (``hidden``); ``in_out`` marks
    a VAR_IN_OUT, which the instance holds as a pointer.
    """

    name: str
    type: DataType | None
    offset: int
    size: int
    decl: VarDecl | None
    hidden: bool = False
    in_out: bool = False
    bit: int | None = None  # a BIT member: its bit (0 = least significant) of byte ``offset``


@dataclass(frozen=True)
class Placement:
    """A top-level variable placed in an area: ``owner.attr`` holds its live value."""

    full_name: str  # "GVL_Ads.stStatus", "MAIN.fbCtrl"
    owner: str  # GVL or PROGRAM name: key of Runtime.instances
    decl: VarDecl
    index_group: int
    index_offset: int
    size: int


@dataclass
class ImageLayout:
    placements: list[Placement]
    area_sizes: dict[int, int]  # index group -> bytes
    block_offsets: dict[str, int]  # GVL / PROGRAM name -> start of its block in 0x4040


def _align_up(offset: int, align: int) -> int:
    return (offset + align - 1) // align * align


def resolve(t: DataType) -> DataType:
    """The type behind any chain of aliases."""
    seen = 0
    while isinstance(t, AliasType):
        t = t.target
        seen += 1
        if seen > 64:
            raise LayoutError(f"alias cycle through {t.name}")
    return t


class Layouts:
    """Size, alignment and member layout of every type of one model, computed once per type."""

    def __init__(self, model: ProgramModel) -> None:
        self._model = model
        self._by_name = {name.upper(): t for name, t in model.data_types.items()}
        self._sizes: dict[int, tuple[int, int]] = {}
        self._fields: dict[int, list[Field]] = {}
        self._keep: list[DataType] = []  # keeps id() keys valid for the model's lifetime
        self._busy: set[int] = set()

    def named(self, name: str) -> DataType:
        t = self._by_name.get(name.upper())
        if t is None:
            raise LayoutError(f"type {name} is not declared in project {self._model.name}")
        return t

    def size_align(self, t: DataType) -> tuple[int, int]:
        """(size in bytes, natural alignment in bytes) of ``t`` before any enclosing pack_mode."""
        t = resolve(t)
        if isinstance(t, ElementaryType):
            return t.size, min(t.size, NATURAL_PACK)
        if isinstance(t, StringType):
            return (2 * (t.length + 1), 2) if t.wide else (t.length + 1, 1)
        if isinstance(t, EnumType):
            return t.base.size, min(t.base.size, NATURAL_PACK)
        if isinstance(t, (PointerType, ReferenceType)):
            return POINTER_SIZE, POINTER_SIZE
        if isinstance(t, ArrayType):
            size, align = self.size_align(t.element)
            return size * t.count, align
        if isinstance(t, PouType) and t.kind is PouKind.INTERFACE:
            return POINTER_SIZE, POINTER_SIZE
        key = id(t)
        cached = self._sizes.get(key)
        if cached is None:
            self._compute(t)
            cached = self._sizes[key]
        return cached

    def fields(self, t: DataType) -> list[Field]:
        """Members of a struct, FB or PROGRAM in layout order, hidden pointers and base included."""
        t = resolve(t)
        if not isinstance(t, (StructType, PouType)):
            raise LayoutError(f"{t.name} has no members")
        key = id(t)
        if key not in self._fields:
            self._compute(t)
        return self._fields[key]

    def _compute(self, t: DataType) -> None:
        if not isinstance(t, (StructType, PouType)):
            raise LayoutError(f"cannot lay out {t.name}")
        key = id(t)
        if key in self._busy:
            raise LayoutError(f"{t.name} contains itself")
        self._busy.add(key)
        try:
            fields, size, align = self._lay_out(t)
        finally:
            self._busy.discard(key)
        self._sizes[key] = (size, align)
        self._fields[key] = fields
        self._keep.append(t)

    def _pack_of(self, t: StructType | PouType) -> int:
        pack = t.pack_mode
        if pack is None:
            return NATURAL_PACK
        if pack not in (0, 1, 2, 4, 8):
            where = f" ({t.location})" if t.location else ""
            raise LayoutError(f"{t.name}{where}: pack_mode {pack} is not one of 0, 1, 2, 4, 8")
        return max(pack, 1)

    def _lay_out(self, t: StructType | PouType) -> tuple[list[Field], int, int]:
        pack = self._pack_of(t)
        fields: list[Field] = []
        offset = 0
        max_align = 1
        inherited_itfs: set[str] = set()
        if t.extends:
            base = resolve(self.named(t.extends))
            if type(base) is not type(t):
                raise LayoutError(f"{t.name} EXTENDS {t.extends}, which is not of the same kind")
            assert isinstance(base, (StructType, PouType))
            fields.extend(self.fields(base))
            offset, base_align = self.size_align(base)
            max_align = max(max_align, min(base_align, pack))
            if isinstance(base, PouType):
                inherited_itfs = {i.upper() for i in self._all_interfaces(base)}
        members: list[VarDecl]
        if isinstance(t, PouType):
            if t.kind is PouKind.FUNCTION_BLOCK:
                hidden: list[str] = []
                if not t.extends:
                    hidden.append(VFTABLE_NAME)
                hidden += [
                    f"__INTERFACEPOINTER__{i}"
                    for i in t.implements
                    if i.upper() not in inherited_itfs
                ]
                for name in hidden:
                    align = min(POINTER_SIZE, pack)
                    offset = _align_up(offset, align)
                    fields.append(Field(name, None, offset, POINTER_SIZE, None, hidden=True))
                    offset += POINTER_SIZE
                    max_align = max(max_align, align)
            elif t.kind is not PouKind.PROGRAM:
                raise LayoutError(f"{t.kind.value} {t.name} has no instance to lay out")
            # an FB's AT %I* / %Q* variables live in each instance (TwinCAT links the instance's
            # variable to the I/O); here they are laid out like the FB's other members
            members = [v for v in t.vars if v.section in INSTANCE_SECTIONS]
            for v in members:
                fixed = v.location is not None and "*" not in v.location
                if fixed and t.kind is PouKind.FUNCTION_BLOCK:
                    where = f" ({v.source})" if v.source else ""
                    raise LayoutError(f"{t.name}.{v.name}{where}: AT {v.location} in a "
                                      "FUNCTION_BLOCK: only %I* / %Q* there")  # fmt: skip
        else:
            members = list(t.members)
        union_size = 0
        bit = 0  # next free bit of the byte at ``offset`` while BIT members follow each other
        for v in members:
            if v.type is BIT and not (isinstance(t, StructType) and t.is_union):
                if bit == 8:  # a ninth BIT in a row starts the next byte
                    offset, bit = offset + 1, 0
                fields.append(Field(v.name, v.type, offset, 1, v, bit=bit))
                bit += 1
                continue
            if bit:  # the member after a run of BITs starts after the byte they share
                offset, bit = offset + 1, 0
            if v.section is VarSection.IN_OUT:
                size, natural = POINTER_SIZE, POINTER_SIZE
            else:
                size, natural = self.size_align(v.type)
            align = min(natural, pack)
            if isinstance(t, StructType) and t.is_union:
                fields.append(Field(v.name, v.type, offset, size, v))
                union_size = max(union_size, size)
            else:
                offset = _align_up(offset, align)
                in_out = v.section is VarSection.IN_OUT
                fields.append(Field(v.name, v.type, offset, size, v, in_out=in_out))
                offset += size
            max_align = max(max_align, align)
        if bit:
            offset += 1
        if isinstance(t, StructType) and t.is_union:
            offset = max(offset, union_size)
        return fields, _align_up(offset, max_align), max_align

    def _all_interfaces(self, pou: PouType) -> list[str]:
        names = list(pou.implements)
        if pou.extends:
            base = resolve(self.named(pou.extends))
            if isinstance(base, PouType):
                names += self._all_interfaces(base)
        return names


def parse_address(location: str) -> tuple[int, int | None]:
    """(index group, byte offset or None for ``*``) of an AT address such as ``%I*``, ``%QB4``."""
    m = _ADDRESS.match(location.strip())
    if m is None:
        raise LayoutError(f"AT {location}: not an address of the form %I*, %Q*, %IB<n>, %QW<n>")
    area, size_prefix, position = m.group(1).upper(), m.group(2).upper(), m.group(3)
    group = _AREA_OF_PREFIX[area]
    if position == "*":
        return group, None
    if size_prefix in ("", "X") or "." in position:
        raise LayoutError(
            f"AT {location}: single-bit addresses are not supported by the image; use %{area}*"
        )
    return group, int(position)


def lay_out_program(model: ProgramModel, layouts: Layouts | None = None) -> ImageLayout:
    """Place every GVL variable and PROGRAM variable in its area."""
    layouts = layouts or Layouts(model)
    placements: list[Placement] = []
    ends = {IG_PLC_MEMORY: 0, IG_INPUTS: 0, IG_OUTPUTS: 0, IG_FLAGS: 0}
    blocks: dict[str, int] = {}

    def place_block(owner: str, decls: list[VarDecl]) -> None:
        start = _align_up(ends[IG_PLC_MEMORY], NATURAL_PACK)
        blocks[owner] = start
        offset = start
        for v in decls:
            full = f"{owner}.{v.name}"
            if v.type is BIT:
                where = f" ({v.source})" if v.source else ""
                raise LayoutError(
                    f"{full}{where}: BIT outside a STRUCT or FUNCTION_BLOCK; use BOOL"
                )
            if v.section is VarSection.IN_OUT:
                size, align = POINTER_SIZE, POINTER_SIZE
            else:
                size, align = layouts.size_align(v.type)
            if v.location is not None:
                group, fixed = parse_address(v.location)
                at = _align_up(ends[group], align) if fixed is None else fixed
                placements.append(Placement(full, owner, v, group, at, size))
                ends[group] = max(ends[group], at + size)
                continue
            at = _align_up(offset, align)
            placements.append(Placement(full, owner, v, IG_PLC_MEMORY, at, size))
            offset = at + size
        ends[IG_PLC_MEMORY] = max(offset, start)

    for gvl in model.globals:
        place_block(gvl.name, _global_vars(gvl))
    for prog in model.programs:
        decls = [v for v in prog.vars if v.section in INSTANCE_SECTIONS]
        place_block(prog.name, decls)
    sizes = {g: _align_up(end, NATURAL_PACK) for g, end in ends.items()}
    return ImageLayout(placements, sizes, blocks)


def _global_vars(gvl: GlobalList) -> list[VarDecl]:
    return [v for v in gvl.vars if v.section not in (VarSection.TEMP, VarSection.STAT)]
