"""The Cython translation of the generated module, for the native backend (native.py).

Touches nothing: text in, text out. The Python source that codegen.py emits becomes Cython source
line for line (each line keeps its ST location): STRUCT and FB classes become extension types
with typed members (``_ctype``: C doubles for REAL/LREAL, C ints for BOOL, the classes of STRUCT
and FB members and of references to them; integers, arrays, strings and pointers stay Python
objects), FB bodies and methods become cpdef, reads of REAL/LREAL array elements through the
body's aliases are converted to C doubles, and a prelude replaces the rtlib.py helpers that hot
code calls by C functions with the same results.
"""

from __future__ import annotations

import ast
import re
from typing import Any

from fakes.softplc.model import (
    ArrayType,
    ElementaryType,
    ReferenceType,
    SourceLocation,
    StructType,
    VarSection,
)
from fakes.softplc.typesys import is_fb, unalias

FORMAT = "4"  # bump when the translation below changes: old modules are never loaded again

_DIRECTIVES = (
    "# cython: language_level=3, binding=False, nonecheck=True, boundscheck=True, "
    "wraparound=True, cdivision=False, initializedcheck=True, embedsignature=False, "
    "auto_pickle=False"
)

# Cython source placed before the generated module. The C versions of rtlib's helpers give the
# same results as the Python ones (see their docstrings in rtlib.py).
_PRELUDE = '''
from libc.math cimport sqrt as _c_sqrt, floor as _c_floor, fabs as _c_fabs, copysign as _c_copysign
from libc.math cimport isnan as _c_isnan, isinf as _c_isinf, NAN as _C_NAN, INFINITY as _C_INF
from fakes.softplc import rtlib as _rtlib_mod
from fakes.softplc.errors import PlcRuntimeError as _PlcRuntimeError
globals().update({_k: _v for _k, _v in _rtlib_mod.namespace().items() if _k not in (
    "_FbBase", "_fdiv", "_f32", "_msqrt", "_nan", "_round_half_away", "_idiv", "_imod", "_ix")})

cdef class _FbBase:
    """Base of every generated function block / program class."""
    __slots__ = ()
    cpdef _body(self):
        return None

cdef double _nan = _C_NAN

cdef inline double _f32(double v):
    return <double>(<float>v)

cdef inline double _fdiv(double a, double b):
    if b == 0.0:
        if a == 0.0 or a != a:
            return _C_NAN
        return _c_copysign(_C_INF, a) * _c_copysign(1.0, b)
    return a / b

cdef inline double _msqrt(double x) except? -1.0:
    if x < 0.0:
        raise ValueError("math domain error")
    return _c_sqrt(x)

# the integer helpers on Python ints, as in rtlib.py (the same operations, without a frame)
cdef object _idiv(object a, object b):
    if b == 0:
        raise _PlcRuntimeError("integer division by zero")
    q = abs(a) // abs(b)
    return q if (a >= 0) == (b >= 0) else -q

cdef object _imod(object a, object b):
    if b == 0:
        raise _PlcRuntimeError("MOD by zero")
    r = abs(a) % abs(b)
    return r if a >= 0 else -r

cdef object _ix(object i, object lo, object hi):
    if lo <= i <= hi:
        return i - lo
    raise _PlcRuntimeError(f"array index {i} outside {lo}..{hi}")

cdef object _round_half_away(double x):
    cdef double a, r
    if _c_isnan(x) or _c_isinf(x):
        raise _PlcRuntimeError(f"conversion of {x} to an integer")
    a = _c_fabs(x)
    r = _c_floor(a)
    if a - r >= 0.5:
        r += 1.0
    return int(r) if x >= 0 else -int(r)
'''


def _run_loop() -> list[str]:
    """Runtime.run's loop, compiled: runtime.run_cycles itself, as ``_run_cycles``."""
    import inspect

    from fakes.softplc import runtime

    lines = inspect.getsource(runtime.run_cycles).splitlines()
    assert lines[0] == "def run_cycles(rt: Runtime, cycles: int) -> None:", lines[0]
    return ["def _run_cycles(rt, long cycles):", *lines[1:]]


def _ctype(d: Any, classes: dict[str, Any], extended: set[str]) -> str:
    """The Cython type of one member: C types only where they hold every value exactly."""
    t = unalias(d.var.type)
    if isinstance(t, ReferenceType) or d.var.section is VarSection.IN_OUT:
        # a binding (unset: None) to a STRUCT or FB instance is that object itself
        t = unalias(t.target) if isinstance(t, ReferenceType) else t
        if not (isinstance(t, StructType) or is_fb(t)):
            return "object"
    elif isinstance(t, ElementaryType):
        if t.name == "BOOL":
            return "bint"
        return "double" if t.kind.value == "float" else "object"
    if isinstance(t, StructType) and not t.is_union and f"S_{t.name}" in classes:
        # a STRUCT another one EXTENDS may be bound to the other's (unrelated) class
        return f"S_{t.name}" if f"s_{t.name}".lower() not in extended else "object"
    if is_fb(t) and f"C_{t.name}" in classes:
        return f"C_{t.name}"
    return "object"


def _is_float_array(d: Any) -> bool:
    t = unalias(d.var.type)
    if not isinstance(t, ArrayType) or d.var.section is VarSection.IN_OUT:
        return False
    e = unalias(t.element)
    return isinstance(e, ElementaryType) and e.kind.value == "float"


def _wrap_float_reads(text: str, arrays: set[str]) -> str:
    """``(<double>a[i])`` for each read of an element of a REAL/LREAL array alias ``a``: the
    arithmetic around it then runs on C doubles (the elements are Python floats, stored by the
    generated code only after coercion, so the conversion is exact)."""
    out: list[str] = []
    pos = 0
    stripped = len(text) - len(text.lstrip())
    for m in _ALIAS_INDEX.finditer(text):
        if m.start() < pos or m.group(1) not in arrays:
            continue
        depth, j = 0, m.end() - 1
        while j < len(text):
            depth += {"[": 1, "]": -1}.get(text[j], 0)
            if depth == 0:
                break
            j += 1
        if j >= len(text):
            return text  # unbalanced (inside a string?): leave the line alone
        if m.start() == stripped and text[j + 1 : j + 4] == " = ":
            continue  # the assignment target
        inner = _wrap_float_reads(text[m.end() : j], arrays)
        out.append(text[pos : m.start()])
        out.append(f"(<double>{m.group(1)}[{inner}])")
        pos = j + 1
    out.append(text[pos:])
    return "".join(out)


def _cpdef_methods(lines: list[str], classes: dict[str, Any]) -> set[str]:
    """Bodies and methods of the extension types that can be cpdef: every definition of the
    name (an override included) has the same parameters, as Cython requires of overrides."""
    params: dict[str, set[int]] = {"_body": {1}}
    current = ""
    for text in lines:
        if text.startswith("class "):
            current = text[6:].split("(")[0].rstrip(":")
        elif text.startswith("    def ") and current in classes:
            name, _, rest = text[8:].partition("(")
            if name == "_body" or name.startswith("_m_"):
                args = rest.rsplit(")", 1)[0]
                if "=" in args or "*" in args:
                    params.setdefault(name, set()).add(-1)  # defaults or varargs: leave as def
                else:
                    params.setdefault(name, set()).add(args.count(",") + 1)
    return {name for name, counts in params.items() if len(counts) == 1 and -1 not in counts}


_ALIAS_INDEX = re.compile(r"(?<![\w.])(_a_\w+)\[")
_ALIAS_LINE = re.compile(r"^ +(_a_\w+) = self\.(\w+)$")


def cython_source(
    source: str,
    locs: list[SourceLocation | None],
    classes: dict[str, tuple[str | None, list[Any]]],
) -> tuple[str, list[SourceLocation | None]]:
    """The Cython translation of a generated module and the ST location of each of its lines."""
    from fakes.softplc.exprs import py_attr

    out: list[str] = [_DIRECTIVES, *_PRELUDE.splitlines(), *_run_loop(), ""]
    out_locs: list[SourceLocation | None] = [None] * len(out)
    extended = {base.lower() for base, _items in classes.values() if base and base.startswith("S_")}
    float_arrays: dict[str, set[str]] = {}  # class -> its (and its bases') REAL/LREAL arrays
    for name in classes:
        arrays: set[str] = set()
        cls: str | None = name
        while cls in classes:
            arrays |= {py_attr(d.var.name, d.var.source) for d in classes[cls][1]
                       if _is_float_array(d)}  # fmt: skip
            cls = classes[cls][0] if cls.startswith("C_") else None
        float_arrays[name] = arrays
    lines = source.splitlines()
    cpdef_names = _cpdef_methods(lines, classes)
    in_cdef = False
    in_init = False  # inside an extension type's __init__ (which Cython lets return no value)
    current = ""  # the extension type being translated
    aliases: set[str] = set()  # aliases of its REAL/LREAL arrays in the current method
    i = 0
    while i < len(lines):
        text = lines[i]
        if text.startswith("    def "):
            in_init = text.startswith("    def __init__(") and in_cdef
            aliases = set()
            if in_cdef and text[8:].split("(")[0] in cpdef_names:
                text = "    cpdef " + text[8:]  # called from typed code: a C call
        elif not text.startswith(" "):
            in_cdef = False
        if in_init and text == "        return None":
            text = "        return"
        name = text[6:].split("(")[0].rstrip(":") if text.startswith("class ") else ""
        if name in classes:
            in_cdef, current = True, name
            out.append("cdef " + text)
            out_locs.append(locs[i])
            slots_line = lines[i + 1]
            out.append(slots_line)
            out_locs.append(locs[i + 1])
            slots = ast.literal_eval(slots_line.split("=", 1)[1].strip())
            by_attr = {py_attr(d.var.name, d.var.source): d for d in classes[name][1]}
            for attr in slots:
                d = by_attr.get(attr)
                ctype = _ctype(d, classes, extended) if d is not None else "object"
                out.append(f"    cdef public {ctype} {attr}")
                out_locs.append(locs[i])
            i += 2
            continue
        if in_cdef:
            m = _ALIAS_LINE.match(text)
            if m is not None and m.group(2) in float_arrays[current]:
                aliases.add(m.group(1))
            elif aliases and "_a_" in text:
                text = _wrap_float_reads(text, aliases)
        out.append(text)
        out_locs.append(locs[i])
        i += 1
    return "\n".join(out) + "\n", out_locs
