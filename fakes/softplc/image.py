"""The PLC memory image: TwinCAT's byte view of the live program, for the ADS server.

``MemoryImage(model, instances)`` implements ``tables.PlcImage``. It touches only the Python objects
the generated code keeps its variables in (``Runtime.instances``): reads serialise their current
values (``image_codec``), writes assign the scalar leaves the bytes touch. Layout: ``layout``.

Areas: 0x4040 (GVLs and PROGRAM instances), 0xF020 (``AT %I*``), 0xF030 (``AT %Q*``), 0x4020
(``AT %M``). A read of padding or of a gap between variables returns zeros. Error codes follow
TwinCAT: 0x702 unknown index group, 0x703 offset past the area's end, 0x705 a length that runs past
it, 0x710 unknown symbol or member path, 0x706 a write that would change a constant, a pointer, a
reference (REFERENCE TO, VAR_IN_OUT, interface) or a vtable pointer. TwinCAT itself would let such
a write corrupt the pointer; refusing keeps the soft PLC's objects consistent, and writing back the
bytes just read (a read-modify-write of a whole struct) is still accepted.
"""

from __future__ import annotations

import bisect
import re
import struct
import zlib
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from typing import Any

from fakes.softplc import tables as t
from fakes.softplc.image_codec import (
    ArrayPlan,
    Pending,
    Plan,
    PlanCompiler,
    ReadOnlyPlan,
    apply,
    in_out_plan,
)
from fakes.softplc.image_readers import Leaf, Part, batch_reader, leaf_path
from fakes.softplc.image_types import ads_type_of, data_type_table, symbol_flags
from fakes.softplc.layout import Layouts, Placement, lay_out_program, resolve
from fakes.softplc.model import (
    ArrayType,
    DataType,
    PouType,
    ProgramModel,
    ReferenceType,
    StructType,
    VarSection,
)
from fakes.softplc.tables import DataTypeEntry, ImageError, Symbol

ERR_BAD_GROUP = 0x702
ERR_BAD_OFFSET = 0x703
ERR_BAD_SIZE = 0x705
ERR_INVALID_DATA = 0x706
ERR_NOT_FOUND = 0x710

_STEP = re.compile(r"\s*(?:\.\s*([A-Za-z_][A-Za-z0-9_]*)|\[([^\]]*)\])")


@dataclass
class _Span:
    offset: int
    end: int
    plan: Plan
    holder: Any
    key: str
    name: str


class _Area:
    def __init__(self, group: int, size: int, spans: list[_Span]) -> None:
        self.group = group
        self.size = size
        self.spans = sorted(spans, key=lambda s: s.offset)
        self.starts = [s.offset for s in self.spans]
        self.longest = max((s.end - s.offset for s in self.spans), default=0)

    def overlapping(self, offset: int, end: int) -> list[_Span]:
        i = bisect.bisect_right(self.starts, offset - self.longest)
        out = []
        while i < len(self.spans) and self.spans[i].offset < end:
            s = self.spans[i]
            if s.end > offset:
                out.append(s)
            i += 1
        return out


class MemoryImage:
    """Byte-level view of a running program (see module docstring)."""

    def __init__(
        self, model: ProgramModel, instances: dict[str, object], symbol_version: int | None = None
    ) -> None:
        self.model = model
        self.layouts = Layouts(model)
        self.layout = lay_out_program(model, self.layouts)
        self.plans = PlanCompiler(self.layouts)
        by_owner = {k.upper(): v for k, v in instances.items()}
        spans: dict[int, list[_Span]] = {g: [] for g in self.layout.area_sizes}
        self._top: dict[str, tuple[Placement, Plan]] = {}
        self._symbols: list[Symbol] = []
        for p in self.layout.placements:
            holder = by_owner.get(p.owner.upper())
            if holder is None:
                raise ImageError(ERR_NOT_FOUND, f"no instance object for {p.owner}")
            plan = (
                in_out_plan()
                if p.decl.section is VarSection.IN_OUT
                else self.plans.plan(p.decl.type)
            )
            if p.decl.constant:
                plan = ReadOnlyPlan(plan, f"constant {p.full_name}")
            spans[p.index_group].append(
                _Span(
                    p.index_offset, p.index_offset + p.size, plan, holder, p.decl.name, p.full_name
                )
            )
            self._top[p.full_name.upper()] = (p, plan)
            self._symbols.append(self._top_symbol(p))
        self._areas = {g: _Area(g, self.layout.area_sizes[g], s) for g, s in spans.items()}
        self._derived: dict[str, Symbol] = {}
        names = "\n".join(s.name for s in self._symbols)
        self._version = (
            symbol_version if symbol_version is not None else (zlib.crc32(names.encode()) & 0xFF)
        )
        roots: list[DataType] = [
            ReferenceType(p.decl.type) if p.decl.section is VarSection.IN_OUT else p.decl.type
            for p in self.layout.placements
        ]
        self._types = data_type_table(self.layouts, roots)
        self._types_by_name = {e.name.upper(): e for e in self._types}

    # --- tables ---------------------------------------------------------------------------------

    def symbols(self) -> list[Symbol]:
        return list(self._symbols)

    def data_types(self) -> list[DataTypeEntry]:
        return list(self._types)

    def data_type(self, name: str) -> DataTypeEntry:
        entry = self._types_by_name.get(" ".join(name.split()).upper())
        if entry is None:
            raise ImageError(ERR_NOT_FOUND, f"data type {name} not found")
        return entry

    @property
    def symbol_version(self) -> int:
        return self._version

    def _top_symbol(self, p: Placement) -> Symbol:
        decl = p.decl
        in_out = decl.section is VarSection.IN_OUT
        type_name = f"REFERENCE TO {decl.type.name}" if in_out else decl.type.name
        return Symbol(
            name=p.full_name,
            type_name=type_name,
            index_group=p.index_group,
            index_offset=p.index_offset,
            size=p.size,
            ads_type=t.ADST_UINT32 if in_out else ads_type_of(decl.type),
            comment=decl.comment,
            attributes=dict(decl.attributes),
            flags=symbol_flags(decl.type, decl.constant, in_out),
        )

    def lookup(self, name: str) -> Symbol:
        key = "".join(name.split()).upper()
        found = self._derived.get(key)
        if found is not None:
            return found
        symbol = self._resolve(name)
        if len(self._derived) > 50_000:  # bound the cache; paths are unbounded in number
            self._derived.clear()
        self._derived[key] = symbol
        return symbol

    def _resolve(self, name: str) -> Symbol:
        m = re.match(r"\s*([A-Za-z_]\w*)\s*\.\s*([A-Za-z_]\w*)", name)
        if m is None:
            raise ImageError(ERR_NOT_FOUND, f"symbol {name!r} not found")
        top = self._top.get(f"{m.group(1)}.{m.group(2)}".upper())
        if top is None:
            raise ImageError(ERR_NOT_FOUND, f"symbol {name!r} not found")
        p, _ = top
        rest = name[m.end() :]
        if not rest.strip():
            return self._symbols[self.layout.placements.index(p)]
        dt: DataType = p.decl.type
        offset, spelled = p.index_offset, p.full_name
        decl = p.decl
        readonly, in_out = decl.constant, decl.section is VarSection.IN_OUT
        pos = 0
        while pos < len(rest.rstrip()):
            step = _STEP.match(rest, pos)
            if step is None or in_out:
                raise ImageError(ERR_NOT_FOUND, f"symbol {name!r} not found")
            pos = step.end()
            rt = resolve(dt)
            if step.group(1) is not None:
                if not isinstance(rt, (StructType, PouType)):
                    raise ImageError(ERR_NOT_FOUND, f"{spelled} has no member {step.group(1)}")
                want = step.group(1).upper()
                field = next(
                    (f for f in self.layouts.fields(rt) if not f.hidden and f.name.upper() == want),
                    None,
                )
                if field is None or field.type is None or field.decl is None:
                    raise ImageError(ERR_NOT_FOUND, f"{spelled} has no member {step.group(1)}")
                if field.bit is not None:  # shares its byte with other BITs: no byte of its own
                    raise ImageError(ERR_NOT_FOUND, f"{spelled}.{field.name} is a BIT: read "
                                     f"{spelled}, whose bytes hold it")  # fmt: skip
                offset += field.offset
                spelled += "." + field.name
                dt, decl = field.type, field.decl
                readonly = readonly or decl.constant
                in_out = field.in_out
            else:
                if not isinstance(rt, ArrayType):
                    raise ImageError(ERR_NOT_FOUND, f"{spelled} is not an array")
                try:
                    idx = [int(x) for x in step.group(2).split(",")]
                except ValueError:
                    raise ImageError(ERR_NOT_FOUND, f"bad index in {name!r}") from None
                flat = _flat_index(rt, idx)
                if flat is None:
                    raise ImageError(ERR_NOT_FOUND, f"{name!r}: index out of {rt.name}")
                offset += flat * self.layouts.size_align(rt.element)[0]
                spelled += "[" + ",".join(str(i) for i in idx) + "]"
                dt = rt.element
        size = 4 if in_out else self.layouts.size_align(dt)[0]
        return Symbol(
            name=spelled,
            type_name=f"REFERENCE TO {dt.name}" if in_out else dt.name,
            index_group=p.index_group,
            index_offset=offset,
            size=size,
            ads_type=t.ADST_UINT32 if in_out else ads_type_of(dt),
            comment=decl.comment,
            attributes=dict(decl.attributes),
            flags=symbol_flags(dt, readonly, in_out),
        )

    # --- bytes ----------------------------------------------------------------------------------

    def _area(self, group: int, offset: int, length: int) -> _Area:
        area = self._areas.get(group)
        if area is None:
            raise ImageError(ERR_BAD_GROUP, f"index group 0x{group:X} is not a PLC memory area")
        if offset < 0 or offset > area.size:
            raise ImageError(ERR_BAD_OFFSET, f"offset {offset} outside 0x{group:X} ({area.size} B)")
        if length < 0 or offset + length > area.size:
            raise ImageError(
                ERR_BAD_SIZE, f"{length} B at {offset} runs past 0x{group:X} ({area.size} B)"
            )
        return area

    def area_size(self, group: int) -> int:
        return self._area(group, 0, 0).size

    def read_bytes(self, index_group: int, index_offset: int, length: int) -> bytes:
        return self.reader(index_group, index_offset, length)()

    def reader(self, index_group: int, index_offset: int, length: int) -> Callable[[], bytes]:
        """A function that reads the same range again and again (for handles, notifications)."""
        area = self._area(index_group, index_offset, length)
        end = index_offset + length
        spans = area.overlapping(index_offset, end)
        leaf = _leaf(spans, index_offset, end)
        if leaf is not None:  # one whole scalar: its value, not its variable, serialised
            return batch_reader([leaf])
        parts = []
        for s in spans:
            lo, hi = max(index_offset, s.offset), min(end, s.end)
            parts.append(
                (
                    s.plan.read_into,
                    s.holder,
                    s.key,
                    lo - s.offset,
                    hi - s.offset,
                    lo - index_offset,
                    s.name,
                )
            )

        def read() -> bytes:
            buf = bytearray(length)
            for read_into, holder, key, start, stop, pos, name in parts:
                try:
                    read_into(getattr(holder, key), start, stop, buf, pos)
                except (struct.error, AttributeError, IndexError, TypeError) as exc:
                    raise ImageError(
                        ERR_INVALID_DATA, f"value of {name} does not fit its declared type: {exc}"
                    ) from exc
            return bytes(buf)

        return read

    def batch_reader(self, ranges: Sequence[tuple[int, int, int]]) -> Callable[[], bytes]:
        """One reader of many ranges ``(group, offset, length)``, their bytes back to back (a sum
        read); ``ImageError`` now for a range that is not valid."""
        parts: list[Part] = []
        for group, offset, length in ranges:
            area = self._area(group, offset, length)
            leaf = _leaf(area.overlapping(offset, offset + length), offset, offset + length)
            parts.append(leaf if leaf is not None else (self.reader(group, offset, length), length))
        return batch_reader(parts)

    def write_bytes(self, index_group: int, index_offset: int, data: bytes) -> None:
        area = self._area(index_group, index_offset, len(data))
        end = index_offset + len(data)
        pending: Pending = []
        view = bytes(data)
        for s in area.overlapping(index_offset, end):
            lo, hi = max(index_offset, s.offset), min(end, s.end)
            try:
                s.plan.write(
                    s.holder,
                    s.key,
                    lo - s.offset,
                    view[lo - index_offset : hi - index_offset],
                    pending,
                )
            except (struct.error, AttributeError, IndexError, TypeError) as exc:
                raise ImageError(ERR_INVALID_DATA, f"cannot write {s.name}: {exc}") from exc
        apply(pending)

    # --- process image --------------------------------------------------------------------------

    def process_inputs(self) -> bytes:
        """All of the input image (%I), as the I/O map sees it."""
        return self.read_bytes(t.IG_INPUTS, 0, self._areas[t.IG_INPUTS].size)

    def process_outputs(self) -> bytes:
        """All of the output image (%Q)."""
        return self.read_bytes(t.IG_OUTPUTS, 0, self._areas[t.IG_OUTPUTS].size)

    def write_process_inputs(self, data: bytes, offset: int = 0) -> None:
        self.write_bytes(t.IG_INPUTS, offset, data)

    def write_process_outputs(self, data: bytes, offset: int = 0) -> None:
        self.write_bytes(t.IG_OUTPUTS, offset, data)

    def element_plan(self, name: str) -> tuple[Plan, int] | None:
        """(element plan, stride) when ``name`` is an array symbol; used by batch readers."""
        top = self._top.get(name.upper())
        if top is None or not isinstance(top[1], ArrayPlan):
            return None
        return top[1].element, top[1].stride


def _leaf(spans: list[_Span], start: int, end: int) -> Leaf | None:
    """The scalar that is exactly ``[start, end)`` of the area, if it is one."""
    if len(spans) != 1:
        return None
    s = spans[0]
    found = leaf_path(s.plan, start - s.offset, end - s.offset)
    if found is None:
        return None
    path, scalar = found
    return Leaf(s.holder, (s.key, *path), scalar, s.name)


def _flat_index(arr: ArrayType, idx: list[int]) -> int | None:
    if len(idx) != len(arr.dims):
        return None
    flat = 0
    for i, (lo, hi) in zip(idx, arr.dims, strict=True):
        if not lo <= i <= hi:
            return None
        flat = flat * (hi - lo + 1) + (i - lo)
    return flat
