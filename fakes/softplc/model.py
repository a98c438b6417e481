"""The PLC program model: the types and declarations a loaded TwinCAT project consists of.

This module is the contract between the parts of the soft PLC:
- the compiler (``compiler``/``codegen``) builds these records from blark's parse trees and
  generates Python code that holds variable values in Python objects;
- the memory image (``image``) lays the records out in bytes as TwinCAT does (natural alignment,
  ``pack_mode``), and serialises the live Python values to and from those bytes for ADS;
- the symbol and data-type tables are derived from the same records.

Value representation at run time (what the generated code stores and ``Runtime.read`` returns):
- BOOL -> ``bool``; every integer type and ENUM -> ``int``; REAL/LREAL -> ``float`` (REAL values
  are rounded to float32 on assignment); TIME/TOD -> ``int`` milliseconds; LTIME -> ``int``
  nanoseconds; DATE/DT -> ``int`` seconds since 1970; STRING(n) -> ``str``.
- ARRAY -> a flat Python ``list`` in row-major order (the last index varies fastest), whatever
  the number of dimensions; element ``[i, j]`` of ``ARRAY[l0..h0, l1..h1]`` is at
  ``(i - l0) * (h1 - l1 + 1) + (j - l1)``.
- STRUCT, FUNCTION_BLOCK and PROGRAM instances -> Python objects whose attribute names are the
  declared names exactly as spelled in the declaration (ST is case-insensitive; the compiler
  resolves every use to the declared spelling).
- REFERENCE TO / POINTER TO / interface variables -> opaque run-time objects; in the memory image
  they occupy ``POINTER_SIZE`` bytes and read as an address-like token.
"""

from __future__ import annotations

import enum
from dataclasses import dataclass, field
from typing import Union

# The CX5130 runs TwinCAT 3 for x86 (32-bit); 8-byte types are still aligned to 8 in TwinCAT 3.
POINTER_SIZE = 4


@dataclass(frozen=True)
class SourceLocation:
    """Where a construct stands in the project, for error messages (``file:line``)."""

    file: str
    line: int

    def __str__(self) -> str:
        return f"{self.file}:{self.line}"


class ElementaryKind(enum.Enum):
    BOOL = "bool"
    UNSIGNED = "unsigned"  # BYTE WORD DWORD LWORD USINT UINT UDINT ULINT
    SIGNED = "signed"  # SINT INT DINT LINT
    FLOAT = "float"  # REAL LREAL
    DURATION = "duration"  # TIME (ms, 32-bit unsigned), LTIME (ns, 64-bit unsigned)
    DATE = "date"  # DATE, DT, TOD


@dataclass(frozen=True)
class ElementaryType:
    name: str  # canonical upper-case IEC name, e.g. "UDINT"
    size: int  # bytes
    kind: ElementaryKind

    @property
    def bits(self) -> int:
        return self.size * 8


def _elementary(name: str, size: int, kind: ElementaryKind) -> ElementaryType:
    return ElementaryType(name, size, kind)


_K = ElementaryKind
ELEMENTARY: dict[str, ElementaryType] = {
    t.name: t
    for t in (
        _elementary("BOOL", 1, _K.BOOL),
        _elementary("BYTE", 1, _K.UNSIGNED),
        _elementary("WORD", 2, _K.UNSIGNED),
        _elementary("DWORD", 4, _K.UNSIGNED),
        _elementary("LWORD", 8, _K.UNSIGNED),
        _elementary("SINT", 1, _K.SIGNED),
        _elementary("USINT", 1, _K.UNSIGNED),
        _elementary("INT", 2, _K.SIGNED),
        _elementary("UINT", 2, _K.UNSIGNED),
        _elementary("DINT", 4, _K.SIGNED),
        _elementary("UDINT", 4, _K.UNSIGNED),
        _elementary("LINT", 8, _K.SIGNED),
        _elementary("ULINT", 8, _K.UNSIGNED),
        _elementary("REAL", 4, _K.FLOAT),
        _elementary("LREAL", 8, _K.FLOAT),
        _elementary("TIME", 4, _K.DURATION),
        _elementary("LTIME", 8, _K.DURATION),
        _elementary("DATE", 4, _K.DATE),
        _elementary("DT", 4, _K.DATE),
        _elementary("TOD", 4, _K.DATE),
    )
}
# TwinCAT spellings that mean the same type.
ELEMENTARY_ALIASES = {
    "DATE_AND_TIME": "DT",
    "TIME_OF_DAY": "TOD",
}


@dataclass(frozen=True)
class StringType:
    length: int = 80  # characters; the image holds length + 1 of them (NUL terminated)
    wide: bool = False  # WSTRING: UTF-16 characters of 2 bytes

    @property
    def name(self) -> str:
        return f"{'WSTRING' if self.wide else 'STRING'}({self.length})"


@dataclass
class EnumType:
    name: str
    base: ElementaryType  # INT unless declared otherwise
    values: dict[str, int]  # member name -> value, in declaration order
    attributes: dict[str, str] = field(default_factory=dict)
    comment: str = ""
    location: SourceLocation | None = None


@dataclass
class ArrayType:
    element: DataType
    dims: list[tuple[int, int]]  # inclusive (lower, upper) per dimension

    @property
    def count(self) -> int:
        n = 1
        for lo, hi in self.dims:
            n *= hi - lo + 1
        return n

    @property
    def name(self) -> str:
        bounds = ", ".join(f"{lo}..{hi}" for lo, hi in self.dims)
        return f"ARRAY [{bounds}] OF {type_name(self.element)}"


@dataclass
class ReferenceType:
    target: DataType

    @property
    def name(self) -> str:
        return f"REFERENCE TO {type_name(self.target)}"


@dataclass
class OpenArrayType:
    """ARRAY[*] / ARRAY[*, *] OF T: a VAR_IN_OUT of a FUNCTION or METHOD that takes arrays of
    any bounds; the value is an ``_OpenArray`` (the caller's list and its bounds)."""

    element: DataType
    ndims: int

    @property
    def name(self) -> str:
        return f"ARRAY [{', '.join('*' * self.ndims)}] OF {type_name(self.element)}"


@dataclass
class PointerType:
    target: DataType

    @property
    def name(self) -> str:
        return f"POINTER TO {type_name(self.target)}"


@dataclass
class AliasType:
    name: str
    target: DataType
    attributes: dict[str, str] = field(default_factory=dict)
    comment: str = ""
    location: SourceLocation | None = None


class VarSection(enum.Enum):
    INPUT = "VAR_INPUT"
    OUTPUT = "VAR_OUTPUT"
    IN_OUT = "VAR_IN_OUT"
    LOCAL = "VAR"
    TEMP = "VAR_TEMP"
    STAT = "VAR_STAT"
    GLOBAL = "VAR_GLOBAL"
    INST = "VAR_INST"


@dataclass
class VarDecl:
    """One declared variable (or struct member)."""

    name: str  # as spelled in the declaration
    type: DataType
    section: VarSection = VarSection.LOCAL
    initial: object = None  # Python value per the representation above, or None for the default
    constant: bool = False  # VAR CONSTANT: allocated as TwinCAT does (in the .tmc), read-only
    location: str | None = None  # "%I*", "%Q*", "%IX0.0"... (AT ...), None when not in the image
    comment: str = ""  # the declaration's trailing or preceding comment
    attributes: dict[str, str] = field(default_factory=dict)  # {attribute 'name' := 'value'}
    source: SourceLocation | None = None


@dataclass
class StructType:
    name: str
    members: list[VarDecl]
    extends: str | None = None  # base struct name; its members come first in the layout
    pack_mode: int | None = None  # {attribute 'pack_mode' := 'N'}; None = natural (8)
    attributes: dict[str, str] = field(default_factory=dict)
    comment: str = ""
    location: SourceLocation | None = None
    is_union: bool = False


class PouKind(enum.Enum):
    PROGRAM = "PROGRAM"
    FUNCTION_BLOCK = "FUNCTION_BLOCK"
    FUNCTION = "FUNCTION"
    METHOD = "METHOD"
    INTERFACE = "INTERFACE"


@dataclass
class PouType:
    """A PROGRAM, FUNCTION_BLOCK or INTERFACE (a FUNCTION has no instance, so no image)."""

    name: str
    kind: PouKind
    vars: list[VarDecl]  # every section, in declaration order (TEMP and STAT included)
    extends: str | None = None
    implements: list[str] = field(default_factory=list)
    methods: list[str] = field(default_factory=list)
    properties: list[str] = field(default_factory=list)
    pack_mode: int | None = None
    attributes: dict[str, str] = field(default_factory=dict)
    comment: str = ""
    location: SourceLocation | None = None


DataType = Union[  # noqa: UP007 - forward references need the Union spelling
    ElementaryType,
    StringType,
    EnumType,
    ArrayType,
    OpenArrayType,
    ReferenceType,
    PointerType,
    AliasType,
    StructType,
    PouType,
]


def type_name(t: DataType) -> str:
    """The type's name as TwinCAT prints it in symbol and data-type tables."""
    return t.name


@dataclass
class GlobalList:
    """A GVL: its variables live in the image under ``<GVL name>.<var>``."""

    name: str
    vars: list[VarDecl]
    qualified_only: bool = False
    attributes: dict[str, str] = field(default_factory=dict)
    location: SourceLocation | None = None


@dataclass
class TaskConfig:
    """A cyclic task (from a .TcTTO object or the .tsproj)."""

    name: str
    cycle_time_us: int
    priority: int
    programs: list[str]  # PROGRAM names called each cycle, in order


@dataclass
class ProgramModel:
    """Everything the image and the tables need to know about a loaded project."""

    name: str  # PLC project name
    data_types: dict[str, DataType]  # user types (STRUCT, ENUM, alias, FB, PROGRAM) by name
    globals: list[GlobalList]
    programs: list[PouType]  # PROGRAM instances; symbol prefix is the program name
    tasks: list[TaskConfig]
