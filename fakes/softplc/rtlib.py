"""Helpers the generated code calls: arithmetic with IEC semantics, references, strings."""

from __future__ import annotations

import math
from typing import Any

from fakes.softplc.errors import PlcRuntimeError
from fakes.softplc.f32 import round_f32
from fakes.softplc.unions import _union_plan, _UnionArray, _UnionScalar  # noqa: F401 - for generated code

_f32 = round_f32


class _FbBase:
    """Base of every generated function block / program class."""

    __slots__ = ()

    def _body(self) -> None:  # pragma: no cover - overridden by every generated class
        return None


class _Stat:
    """Holder of a function block type's VAR_STAT variables (shared by all instances)."""


class _AttrRef:
    """A reference to an attribute (REFERENCE TO / POINTER TO a scalar)."""

    __slots__ = ("key", "obj")

    def __init__(self, obj: Any, key: str) -> None:
        self.obj = obj
        self.key = key

    def get(self) -> Any:
        return getattr(self.obj, self.key)

    def set(self, v: Any) -> None:
        setattr(self.obj, self.key, v)

    def __eq__(self, other: object) -> bool:
        return isinstance(other, _AttrRef) and other.obj is self.obj and other.key == self.key

    def __hash__(self) -> int:
        return hash((id(self.obj), self.key))


class _ItemRef:
    """A reference to an array element."""

    __slots__ = ("idx", "seq")

    def __init__(self, seq: list[Any], idx: int) -> None:
        self.seq = seq
        self.idx = idx

    def get(self) -> Any:
        return self.seq[self.idx]

    def set(self, v: Any) -> None:
        self.seq[self.idx] = v

    def __eq__(self, other: object) -> bool:
        return isinstance(other, _ItemRef) and other.seq is self.seq and other.idx == self.idx

    def __hash__(self) -> int:
        return hash((id(self.seq), self.idx))

    # a POINTER TO ARRAY set from the address of an element: p^[k] is the k-th element from it
    def __getitem__(self, k: int) -> Any:
        return self.seq[self._at(k)]

    def __setitem__(self, k: int, v: Any) -> None:
        self.seq[self._at(k)] = v

    def _at(self, k: int) -> int:
        i = self.idx + k
        if not 0 <= i < len(self.seq):
            raise IndexError(i)
        return i


class _OpenArray:
    """An ARRAY[*] argument: the caller's (flat, row-major) list and its declared bounds."""

    __slots__ = ("dims", "seq")

    def __init__(self, seq: list[Any], dims: tuple[tuple[int, int], ...]) -> None:
        self.seq = seq
        self.dims = dims

    def flat(self, *idx: int) -> int:
        n = 0
        for i, (lo, hi) in zip(idx, self.dims, strict=True):
            if not lo <= i <= hi:
                raise IndexError(f"index {i} outside {lo}..{hi}")
            n = n * (hi - lo + 1) + (i - lo)
        return n


def _ptr_base(p: Any) -> _ItemRef:
    if isinstance(p, _ItemRef):
        return p
    if isinstance(p, list):  # ADR of a whole array: its first element
        return _ItemRef(p, 0)
    if p is None:
        raise PlcRuntimeError("pointer arithmetic on a null pointer")
    raise PlcRuntimeError(
        "pointer arithmetic outside an array (only array elements have neighbours)"
    )


def _ptr_add(p: Any, nbytes: int, unit: int) -> _ItemRef:
    """``p + nbytes``: the element ``nbytes / unit`` further on in the same array."""
    base = _ptr_base(p)
    steps, rest = divmod(nbytes, unit)
    if rest:
        raise PlcRuntimeError(f"pointer moved by {nbytes} bytes, not a whole {unit}-byte element")
    return _ItemRef(base.seq, base.idx + steps)


def _ptr_diff(p: Any, q: Any, unit: int) -> int:
    """``p - q`` in bytes, for two addresses in the same array."""
    a, b = _ptr_base(p), _ptr_base(q)
    if a.seq is not b.seq:
        raise PlcRuntimeError("difference of pointers into different variables")
    return (a.idx - b.idx) * unit


def _idiv(a: int, b: int) -> int:
    """Integer division truncating toward zero (IEC), faulting on a zero divisor."""
    if b == 0:
        raise PlcRuntimeError("integer division by zero")
    q = abs(a) // abs(b)
    return q if (a >= 0) == (b >= 0) else -q


def _imod(a: int, b: int) -> int:
    """MOD with the sign of the dividend."""
    if b == 0:
        raise PlcRuntimeError("MOD by zero")
    r = abs(a) % abs(b)
    return r if a >= 0 else -r


def _fdiv(a: float, b: float) -> float:
    """Floating-point division with IEEE results for a zero divisor (as the FPU gives)."""
    try:
        return a / b
    except ZeroDivisionError:
        if a == 0 or a != a:
            return math.nan
        return math.copysign(math.inf, a) * math.copysign(1.0, b)


def _ix(i: int, lo: int, hi: int) -> int:
    """Offset of index ``i`` into an array ``[lo..hi]``, faulting outside the bounds."""
    if lo <= i <= hi:
        return i - lo
    raise PlcRuntimeError(f"array index {i} outside {lo}..{hi}")


def _round_half_away(x: float) -> int:
    """REAL_TO_<int>: nearest integer, halves away from zero (REAL_TO_INT(-1.5) = -2)."""
    if x != x or x in (math.inf, -math.inf):
        raise PlcRuntimeError(f"conversion of {x} to an integer")
    a = abs(x)
    r = math.floor(a)
    if a - r >= 0.5:  # exact: a - floor(a) has no rounding error for doubles
        r += 1
    return r if x >= 0 else -r


def _expt(a: float, b: float) -> float:
    try:
        r = float(a) ** b
    except ZeroDivisionError:
        return math.inf
    except OverflowError:
        return math.inf
    return r if isinstance(r, float) else math.nan


def _sqrt(x: float) -> float:
    return math.sqrt(x) if x >= 0 else math.nan


_msqrt = math.sqrt  # SQRT inline (builtins): (_msqrt(x) if x >= 0 else _nan)
_nan = math.nan


def _exp(x: float) -> float:
    try:
        return math.exp(x)
    except OverflowError:
        return math.inf


def _ln(x: float) -> float:
    if x > 0:
        return math.log(x)
    return -math.inf if x == 0 else math.nan


def _log10(x: float) -> float:
    if x > 0:
        return math.log10(x)
    return -math.inf if x == 0 else math.nan


def _asin(x: float) -> float:
    return math.asin(x) if -1 <= x <= 1 else math.nan


def _acos(x: float) -> float:
    return math.acos(x) if -1 <= x <= 1 else math.nan


_sin = math.sin
_cos = math.cos
_tan = math.tan
_atan = math.atan
_atan2 = math.atan2


def _rol(x: int, n: int, bits: int) -> int:
    n %= bits
    mask = (1 << bits) - 1
    return ((x << n) | (x >> (bits - n))) & mask


def _ror(x: int, n: int, bits: int) -> int:
    n %= bits
    mask = (1 << bits) - 1
    return ((x >> n) | (x << (bits - n))) & mask


def _deep_set(dst: list[Any], src: list[Any]) -> None:
    """Array assignment: copy values, element by element for structs and nested arrays."""
    if dst is src:
        return
    if dst and hasattr(dst[0], "_set"):
        for d, s in zip(dst, src, strict=True):
            d._set(s)
    elif dst and isinstance(dst[0], list):
        for d, s in zip(dst, src, strict=True):
            _deep_set(d, s)
    else:
        dst[:] = src


def _clone(v: Any) -> Any:
    """A value copy of a struct/FB/array (by-value inputs of FUNCTIONs and METHODs)."""
    if isinstance(v, list):
        out = (
            [_clone(x) for x in v]
            if v and (isinstance(v[0], list) or hasattr(v[0], "_set"))
            else list(v)
        )
        return out
    if hasattr(v, "_set"):
        n = type(v)()
        n._set(v)
        return n
    return v


def _zero_of(v: Any) -> Any:
    if isinstance(v, bool):
        return False
    if isinstance(v, int):
        return 0
    if isinstance(v, float):
        return 0.0
    if isinstance(v, str):
        return ""
    return None  # references, pointers, interfaces: all bits zero is "unset"


def _zero(obj: Any) -> int:
    """MEMSET(ADR(x), 0, SIZEOF(x)): every leaf of a struct/array/FB to its zero value."""
    if isinstance(obj, list):
        for i, v in enumerate(obj):
            if isinstance(v, list) or hasattr(v, "_set"):
                _zero(v)
            else:
                obj[i] = _zero_of(v)
        return 1
    for cls in type(obj).__mro__:
        for name in getattr(cls, "__slots__", ()):
            v = getattr(obj, name)
            if isinstance(v, list) or hasattr(v, "_set"):
                _zero(v)
            else:
                setattr(obj, name, _zero_of(v))
    return 1


def _init_obj(obj: Any, pairs: tuple[tuple[str, Any], ...]) -> Any:
    for name, value in pairs:
        setattr(obj, name, value)
    return obj


# ---- strings (1-based positions as in IEC) -------------------------------------------------------
def _left(s: str, n: int) -> str:
    return s[: max(n, 0)]


def _right(s: str, n: int) -> str:
    return s[len(s) - n :] if 0 < n <= len(s) else (s if n > len(s) else "")


def _mid(s: str, n: int, pos: int) -> str:
    if pos < 1 or n <= 0:
        return ""
    return s[pos - 1 : pos - 1 + n]


def _insert(s1: str, s2: str, pos: int) -> str:
    pos = max(0, min(pos, len(s1)))
    return (s1[:pos] + s2 + s1[pos:])[:255]


def _delete(s: str, n: int, pos: int) -> str:
    if pos < 1 or n <= 0:
        return s
    return s[: pos - 1] + s[pos - 1 + n :]


def _replace(s1: str, s2: str, n: int, pos: int) -> str:
    if pos < 1:
        return s1
    return (s1[: pos - 1] + s2 + s1[pos - 1 + max(n, 0) :])[:255]


def _time_string(ms: int, prefix: str, unit_ns: bool = False) -> str:
    parts = []
    total = ms
    units = (
        [
            ("d", 86_400_000_000_000),
            ("h", 3_600_000_000_000),
            ("m", 60_000_000_000),
            ("s", 1_000_000_000),
            ("ms", 1_000_000),
            ("us", 1000),
            ("ns", 1),
        ]
        if unit_ns
        else [("d", 86_400_000), ("h", 3_600_000), ("m", 60_000), ("s", 1000), ("ms", 1)]
    )
    for name, size in units:
        if total >= size:
            parts.append(f"{total // size}{name}")
            total %= size
    return prefix + ("".join(parts) or ("0ms" if not unit_ns else "0ns"))


def _to_string(v: Any, kind: str) -> str:
    if kind == "BOOL":
        return "TRUE" if v else "FALSE"
    if kind == "REAL":
        return _float_text(v, 7)
    if kind == "LREAL":
        return _float_text(v, 15)
    if kind == "TIME":
        return _time_string(int(v), "T#")
    if kind == "LTIME":
        return _time_string(int(v), "LTIME#", unit_ns=True)
    if kind == "STRING":
        return str(v)[:255]
    return str(v)


def _float_text(v: float, digits: int) -> str:
    if v != v:
        return "NaN"
    if v in (math.inf, -math.inf):
        return "INF" if v > 0 else "-INF"
    # TwinCAT keeps a decimal point in whole values (LREAL_TO_STRING(1.0) = '1.0') and writes
    # the exponent as E+nn: the shortest text with at most ``digits`` significant digits
    text = f"{v:.{digits}g}"
    mantissa, e, exp = text.partition("e")
    if "." not in mantissa:
        mantissa += ".0"
    return mantissa + ("E" + exp if e else "")


def _str_to_int(s: str) -> int:
    t = s.strip().replace("_", "")
    try:
        if "#" in t:
            base_s, _, digits = t.partition("#")
            return int(digits, int(base_s))
        return int(float(t)) if t else 0
    except ValueError:
        return 0


def _str_to_float(s: str) -> float:
    try:
        return float(s.strip())
    except ValueError:
        return 0.0


def _str_to_bool(s: str) -> bool:
    return s.strip().upper() in ("TRUE", "1")


def namespace() -> dict[str, Any]:
    """The names the generated module starts with."""
    g = globals()
    return {k: g[k] for k in g if k.startswith("_") and not k.startswith("__")}
