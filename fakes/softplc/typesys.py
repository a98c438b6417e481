"""Type predicates and the implicit conversions TwinCAT allows on assignment."""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any

from fakes.softplc.declarations import AnyType, int_range
from fakes.softplc.errors import PlcLoadError
from fakes.softplc.f32 import round_f32
from fakes.softplc.model import (
    ELEMENTARY,
    AliasType,
    ArrayType,
    DataType,
    ElementaryKind,
    ElementaryType,
    EnumType,
    OpenArrayType,
    PointerType,
    PouKind,
    PouType,
    ReferenceType,
    SourceLocation,
    StringType,
    StructType,
)

BOOL = ELEMENTARY["BOOL"]
DINT = ELEMENTARY["DINT"]
LINT = ELEMENTARY["LINT"]
ULINT = ELEMENTARY["ULINT"]
UDINT = ELEMENTARY["UDINT"]
REAL = ELEMENTARY["REAL"]
LREAL = ELEMENTARY["LREAL"]
TIME = ELEMENTARY["TIME"]
LTIME = ELEMENTARY["LTIME"]
INT = ELEMENTARY["INT"]

NOCONST: Any = object()

AnyT = DataType | AnyType | None


@dataclass
class Ex:
    """A compiled expression: Python code plus what the checker knows about it."""

    code: str
    type: Any  # DataType | AnyType | None (void)
    lit: bool = False  # untyped numeric literal: adapts to the context's type
    const: Any = NOCONST  # compile-time value when known
    exact: bool = True  # the value is within the range of ``type`` (no wrap needed)
    store: str | None = None  # "<target> = {}"-style statement template when assignable
    decl: Any = None  # the VarDecl this place stands for, for access checks
    kind: str = "value"  # value | place | ns_gvl | ns_enum | ns_lib | pou | method | fbtype
    extra: dict[str, Any] = field(default_factory=dict)


def unalias(t: Any) -> Any:
    while isinstance(t, AliasType):
        t = t.target
    return t


def is_int(t: Any) -> bool:
    t = unalias(t)
    return isinstance(t, ElementaryType) and t.kind in (
        ElementaryKind.SIGNED,
        ElementaryKind.UNSIGNED,
    )


def is_intlike(t: Any) -> bool:
    return is_int(t) or isinstance(unalias(t), EnumType)


def is_float(t: Any) -> bool:
    t = unalias(t)
    return isinstance(t, ElementaryType) and t.kind is ElementaryKind.FLOAT


def is_bool(t: Any) -> bool:
    return unalias(t) is BOOL


def is_num(t: Any) -> bool:
    return is_int(t) or is_float(t)


def is_time(t: Any) -> bool:
    t = unalias(t)
    return isinstance(t, ElementaryType) and t.kind in (
        ElementaryKind.DURATION,
        ElementaryKind.DATE,
    )


def is_string(t: Any) -> bool:
    return isinstance(unalias(t), StringType)


def is_fb(t: Any) -> bool:
    t = unalias(t)
    return isinstance(t, PouType) and t.kind in (PouKind.FUNCTION_BLOCK, PouKind.PROGRAM)


def is_interface(t: Any) -> bool:
    t = unalias(t)
    return isinstance(t, PouType) and t.kind is PouKind.INTERFACE


def is_aggregate(t: Any) -> bool:
    return isinstance(unalias(t), (StructType, ArrayType, OpenArrayType)) or is_fb(t)


def value_range(t: Any) -> tuple[int, int] | None:
    t = unalias(t)
    if isinstance(t, EnumType):
        return int_range(t.base)
    if isinstance(t, ElementaryType) and t.kind in (
        ElementaryKind.SIGNED,
        ElementaryKind.UNSIGNED,
        ElementaryKind.DURATION,
        ElementaryKind.DATE,
    ):
        if t.kind in (ElementaryKind.DURATION, ElementaryKind.DATE):
            return 0, (1 << t.bits) - 1
        return int_range(t)
    if t is BOOL:
        return 0, 1
    return None


def int_bits(t: Any) -> ElementaryType:
    t = unalias(t)
    if isinstance(t, EnumType):
        return t.base
    if isinstance(t, ElementaryType):
        return t
    return DINT


def wrap_code(code: str, t: Any) -> str:
    """Python code that wraps an integer expression to the width of ``t`` (two's complement)."""
    et = int_bits(t)
    mask = (1 << et.bits) - 1
    if et.kind is ElementaryKind.SIGNED:
        half = 1 << (et.bits - 1)
        return f"((({code}) + {half}) & {mask:#x}) - {half}"
    return f"(({code}) & {mask:#x})"


def wrap_value(v: int, t: Any) -> int:
    et = int_bits(t)
    mask = (1 << et.bits) - 1
    v &= mask
    if et.kind is ElementaryKind.SIGNED and v >= 1 << (et.bits - 1):
        v -= 1 << et.bits
    return v


def literal_int_type(v: int) -> ElementaryType:
    if -(1 << 31) <= v < (1 << 31):
        return DINT
    if -(1 << 63) <= v < (1 << 63):
        return LINT
    return ULINT


def same_type(a: Any, b: Any) -> bool:
    a, b = unalias(a), unalias(b)
    if a is b:
        return True
    if isinstance(a, ArrayType) and isinstance(b, ArrayType):
        return a.dims == b.dims and same_type(a.element, b.element)
    if isinstance(a, StringType) and isinstance(b, StringType):
        return a.wide == b.wide
    if isinstance(a, (ReferenceType, PointerType)) and type(a) is type(b):
        return same_type(a.target, b.target)
    return False


def derives_from(fb: Any, base: Any, pous: dict[str, Any]) -> bool:
    """FB ``fb`` is ``base`` or extends it, or implements interface ``base``."""
    seen = 0
    cur = unalias(fb)
    base = unalias(base)
    while isinstance(cur, PouType) and seen < 64:
        if cur is base:
            return True
        for itf in cur.implements:
            info = pous.get(itf.lower())
            if info is not None and derives_from(info.model, base, pous):
                return True
        cur = pous[cur.extends.lower()].model if cur.extends else None
        seen += 1
    return False


def coerce(ex: Ex, target: Any, loc: SourceLocation, what: str, pous: dict[str, Any]) -> str:
    """Code for ``ex`` converted to ``target`` as TwinCAT's implicit conversion does, or a
    PlcLoadError where TwinCAT rejects the conversion."""
    t = unalias(target)
    s = unalias(ex.type)
    if isinstance(t, AnyType):
        return ex.code
    if isinstance(t, ReferenceType):
        t = unalias(t.target)
    if isinstance(s, ReferenceType):
        s = unalias(s.target)

    def fail(hint: str) -> PlcLoadError:
        return PlcLoadError(
            loc, f"{what}: cannot convert {_tn(ex.type, ex)} to {_tn(target, None)}", hint
        )

    if s is None:
        raise fail("the expression has no value")
    if isinstance(t, OpenArrayType):
        if isinstance(s, OpenArrayType) and s.ndims == t.ndims and same_type(s.element, t.element):
            return ex.code
        if isinstance(s, ArrayType) and len(s.dims) == t.ndims and same_type(s.element, t.element):
            return f"_OpenArray({ex.code}, {tuple(s.dims)!r})"
        raise fail(f"pass an array of {t.ndims} dimension(s) of {_tn(t.element, None)}")
    if t is BOOL:
        if s is BOOL:
            return ex.code
        raise fail("compare with 0 (x <> 0) or use a *_TO_BOOL conversion")
    if isinstance(t, ElementaryType) and t.kind in (ElementaryKind.SIGNED, ElementaryKind.UNSIGNED):
        if is_intlike(s):
            rng = value_range(t)
            assert rng is not None
            if ex.const is not NOCONST:
                if not rng[0] <= ex.const <= rng[1]:
                    if ex.lit:
                        raise fail(f"the constant {ex.const} is outside {rng[0]}..{rng[1]}")
                    return repr(wrap_value(ex.const, t))
                return repr(ex.const)
            srng = value_range(s)
            if ex.exact and srng is not None and rng[0] <= srng[0] and srng[1] <= rng[1]:
                return ex.code
            return wrap_code(ex.code, t)
        if s is BOOL:
            raise fail(f"use BOOL_TO_{t.name}")
        if is_float(s):
            raise fail(f"use {s.name}_TO_{t.name} (rounds) or TRUNC (truncates)")
        if is_time(s):
            raise fail(f"use {s.name}_TO_{t.name}")
        raise fail("")
    if isinstance(t, ElementaryType) and t.kind is ElementaryKind.FLOAT:
        if is_num(s):
            if ex.const is not NOCONST:
                v = float(ex.const)
                return repr(round_f32(v) if t.name == "REAL" else v)
            if t.name == "LREAL":
                return ex.code if is_float(s) else f"float({ex.code})"
            if unalias(s) is REAL and ex.exact:
                return ex.code
            return f"_f32({ex.code})"
        raise fail(f"use {_tn(ex.type, ex)}_TO_{t.name}")
    if isinstance(t, ElementaryType):  # TIME, LTIME, DATE, DT, TOD
        if s is t or (isinstance(s, ElementaryType) and s.name == t.name):
            return ex.code if ex.exact else wrap_code(ex.code, t)
        if t is LTIME and s is TIME and ex.const is not NOCONST:
            return repr(ex.const * 1_000_000)
        if ex.lit and ex.const is not NOCONST and isinstance(ex.const, int):
            raise fail(f"write a typed literal such as {'T#' if t is TIME else t.name + '#'}...")
        raise fail(f"use {_tn(ex.type, ex)}_TO_{t.name}")
    if isinstance(t, StringType):
        if isinstance(s, StringType) and s.wide != t.wide and ex.const is NOCONST:
            src, dst = ("WSTRING", "STRING") if s.wide else ("STRING", "WSTRING")
            raise fail(f"use {src}_TO_{dst}")
        if isinstance(s, StringType):
            if ex.const is not NOCONST:
                return repr(ex.const[: t.length])
            if s.length <= t.length:
                return ex.code
            return f"({ex.code})[:{t.length}]"
        raise fail(f"use {_tn(ex.type, ex)}_TO_STRING")
    if isinstance(t, EnumType):
        if s is t:
            return ex.code
        if is_int(s) and "strict" not in t.attributes:
            return coerce(Ex(ex.code, s, ex.lit, ex.const, ex.exact), t.base, loc, what, pous)
        raise fail(f"use a value of {t.name}")
    if isinstance(t, (StructType, ArrayType)):
        if same_type(s, t):
            return ex.code
        raise fail("both sides must have the same type")
    if isinstance(t, PouType) and t.kind is PouKind.INTERFACE:
        if ex.const is not NOCONST and ex.const == 0:
            return "None"
        if isinstance(s, PouType) and derives_from(s, t, pous):
            return ex.code
        raise fail(f"the value must be a function block that implements {t.name}")
    if isinstance(t, PouType):
        if isinstance(s, PouType) and derives_from(s, t, pous):
            return ex.code
        raise fail("")
    if isinstance(t, PointerType):
        if ex.const is not NOCONST and ex.const == 0:
            return "None"
        if isinstance(s, PointerType) and (
            same_type(s.target, t.target) or isinstance(unalias(t.target), AnyType)
        ):
            return ex.code
        if ex.kind == "adr":
            return ex.code
        raise fail("")
    raise fail("")


def _tn(t: Any, ex: Ex | None) -> str:
    if ex is not None and ex.lit:
        return f"the literal {ex.const!r}"
    t = unalias(t)
    return str(getattr(t, "name", t))


def result_int_type(a: Ex, b: Ex) -> Any:
    """The type of an integer operation: the wider operand (literals adapt)."""
    ta, tb = int_bits(a.type), int_bits(b.type)
    if a.lit and not b.lit:
        return tb if _fits(a.const, tb) else literal_int_type(a.const)
    if b.lit and not a.lit:
        return ta if _fits(b.const, ta) else literal_int_type(b.const)
    if ta.size != tb.size:
        return ta if ta.size > tb.size else tb
    if ta.kind != tb.kind:
        return ta if ta.kind is ElementaryKind.SIGNED else tb
    return ta


def _fits(v: Any, t: ElementaryType) -> bool:
    if not isinstance(v, int):
        return True
    lo, hi = int_range(t)
    return lo <= v <= hi
