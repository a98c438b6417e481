"""The native backend: the generated module compiled by Cython into a C extension module.

Touches: the compiler cache ($SOFTPLC_CACHE_DIR/native, default ~/.cache/softplc/native), a
temporary build directory, gcc (through setuptools), and the interpreter's module loader.

The Python source that codegen.py emits is turned into Cython source line for line: STRUCT and
FB classes become extension types whose LREAL/REAL members are C doubles, BOOL members C ints and
STRUCT/FB members (and references to them) typed, so arithmetic on them runs unboxed and FB
bodies and methods call each other as C functions (cpdef); reads of REAL/LREAL array elements
are converted to C doubles where they are read. Everything else (integers, whose wrap-around the
generated code spells out; arrays, strings, pointers) stays a Python object with exactly the
Python backend's semantics. Helpers of rtlib.py that hot code calls are replaced by C functions
with the same results (rounding to REAL, division, SQRT, REAL_TO_INT). Cython keeps Python's
semantics for the rest: division by zero raises, list indexing is bounds checked, an attribute of
an unset reference raises AttributeError (nonecheck), and faults carry the .pyx line, which the
runtime maps back to the ST file:line as for the Python backend.

A compiled module is cached by the hash of its Cython source, so only the first load on a machine
pays the compile (plc/: about 140 s of CPU, 2-4 min on the shared 2-core machine; a small test
project 10-20 s). When Cython or a C compiler is missing, or the build fails, ``load_native``
logs one line and returns None: the caller runs the Python backend.
"""

from __future__ import annotations

import ast
import fcntl
import hashlib
import importlib.util
import logging
import os
import re
import shutil
import sys
import tempfile
import time
from pathlib import Path
from types import ModuleType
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

_LOG = logging.getLogger("fakes.softplc")
_FORMAT = "3"  # bump when the translation below changes: old modules are never loaded again
CFLAGS = ("-O1", "-g0")  # gcc options of the build (part of the cache key); no debug info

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

def _run_cycles(rt, long cycles):
    """Runtime.run's loop (see there), compiled: the same statements in the same order."""
    tasks = rt._tasks
    tick = rt._tick_ns
    info = rt._task_info
    for _ in range(cycles):
        now = rt.time_ns
        rt.task_start_ns = now
        for index, period, _cfg, bodies in tasks:
            if now % period:
                continue
            rt.current_task_index = index
            ti = info[index - 1]
            ti.CycleCount = (ti.CycleCount + 1) & 0xFFFFFFFF
            ti.FirstCycle = ti.CycleCount == 1
            ti.DcTaskTime = now // 100
            for body in bodies:
                body()
            ti.FirstCycle = False
        rt.time_ns = now + tick
        rt.cycle_count += 1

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

    out: list[str] = [_DIRECTIVES, *_PRELUDE.splitlines()]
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


# ---- building and caching ------------------------------------------------------------------------
def _cache_dir() -> Path:
    env = os.environ.get("SOFTPLC_CACHE_DIR")
    if env is not None and env.lower() in ("", "off", "0", "none"):
        return Path(tempfile.gettempdir()) / f"softplc-native-{os.getuid()}"
    return (Path(env) if env else Path.home() / ".cache" / "softplc") / "native"


def module_key(pyx: str) -> str:
    from importlib.metadata import version

    h = hashlib.sha256()
    for part in (_FORMAT, version("cython"), sys.version, " ".join(CFLAGS)):
        h.update(part.encode() + b"\0")
    h.update(pyx.encode())
    return h.hexdigest()[:24]


def _build(pyx: str, modname: str, target: Path) -> float:
    """Cythonize and compile ``pyx`` into ``target``; the seconds it took."""
    import Cython.Compiler.Options as cy_options
    from Cython.Build import cythonize
    from setuptools import Extension
    from setuptools.dist import Distribution

    t0 = time.perf_counter()
    cy_options.error_on_unknown_names = False  # rtlib's names and _rt are injected at load time
    with tempfile.TemporaryDirectory(prefix="softplc-build-") as tmp:
        cwd = os.getcwd()
        os.chdir(tmp)  # the .pyx name Cython records in tracebacks is the relative one
        # Cython's and gcc's diagnostics go to a file: shown only when the build fails
        sys.stderr.flush()
        saved_fd = os.dup(2)
        log = open(Path(tmp) / "build.log", "w+b")  # noqa: SIM115 - closed below
        os.dup2(log.fileno(), 2)
        try:
            Path(f"{modname}.pyx").write_text(pyx)
            ext = Extension(modname, [f"{modname}.pyx"], extra_compile_args=list(CFLAGS))
            mods = cythonize([ext], quiet=True, force=True)  # type: ignore[no-untyped-call]
            dist = Distribution({"ext_modules": mods})
            cmd: Any = dist.get_command_obj("build_ext")
            cmd.inplace = True
            cmd.ensure_finalized()
            cmd.run()
            built = next(Path(tmp).glob(f"{modname}*.so"))
            partial = target.with_suffix(f".{os.getpid()}.part")
            shutil.copyfile(built, partial)
            os.replace(partial, target)  # atomic: a concurrent loader sees all or nothing
        except BaseException as exc:
            sys.stderr.flush()
            log.seek(0)
            errors = [ln for ln in log.read().decode(errors="replace").splitlines()
                      if "rror" in ln]  # fmt: skip
            raise RuntimeError(f"{type(exc).__name__}: {exc}; "
                               + (errors[0] if errors else "no error line")) from exc  # fmt: skip
        finally:
            sys.stderr.flush()
            os.dup2(saved_fd, 2)
            os.close(saved_fd)
            log.close()
            os.chdir(cwd)
    return time.perf_counter() - t0


KEEP_MODULES = 8  # compiled modules kept in the cache (about 20 MB each for plc/)


def _evict(cache: Path, keep: int) -> None:
    """Remove all but the ``keep`` most recently built modules (and their lock files)."""
    built = sorted(cache.glob("softplc_*.so"), key=lambda p: p.stat().st_mtime, reverse=True)
    for old in built[keep:]:
        old.unlink(missing_ok=True)  # a process that loaded it keeps its mapping
        old.with_suffix(".lock").unlink(missing_ok=True)


_loaded: set[str] = set()  # paths of modules this process has loaded (each loads only once)


def _load(path: Path, modname: str, names: dict[str, Any]) -> ModuleType:
    """A fresh instance of the compiled module with ``names`` in its globals. An extension module
    is initialised once per process, so a second load goes through a copy of the file."""
    src = path
    copy: Path | None = None
    if str(path) in _loaded:
        fd, tmp = tempfile.mkstemp(suffix=".so", prefix=f"{modname}-")
        os.close(fd)
        copy = Path(tmp)
        shutil.copyfile(path, copy)
        src = copy
    try:
        spec = importlib.util.spec_from_file_location(modname, src)
        if spec is None or spec.loader is None:
            raise ImportError(f"cannot load {src}")
        mod = importlib.util.module_from_spec(spec)
        mod.__dict__.update(names)
        spec.loader.exec_module(mod)
    finally:
        if copy is not None:
            copy.unlink(missing_ok=True)  # the loaded mapping stays valid
    _loaded.add(str(path))
    return mod


def load_native(
    source: str,
    locs: list[SourceLocation | None],
    classes: dict[str, tuple[str | None, list[Any]]],
    names: dict[str, Any],
) -> tuple[dict[str, Any], str, list[SourceLocation | None]] | None:
    """The compiled module's namespace (with ``names`` added), the file name its tracebacks
    carry and the ST location of each of its lines; None (logged) when it cannot be built."""
    try:
        import Cython  # noqa: F401
    except ImportError:
        _LOG.warning("softplc: native backend unavailable (Cython is not installed: pip install "
                     "cython); running the Python backend")  # fmt: skip
        return None
    pyx, pyx_locs = cython_source(source, locs, classes)
    modname = f"softplc_{module_key(pyx)}"
    cache = _cache_dir()
    target = cache / f"{modname}.so"
    try:
        if not target.exists():
            cache.mkdir(parents=True, exist_ok=True)
            with open(cache / f"{modname}.lock", "w") as lock:
                fcntl.flock(lock, fcntl.LOCK_EX)  # one process compiles, the others wait
                if not target.exists():
                    seconds = _build(pyx, modname, target)
                    _evict(cache, keep=KEEP_MODULES)
                    _LOG.warning("softplc: compiled the native module %s in %.1f s (cached in %s)",
                                 modname, seconds, cache)  # fmt: skip
        mod = _load(target, modname, names)
    except Exception as exc:  # no compiler, a Cython error, a broken cache file: run Python
        first = str(exc).strip().splitlines()[0] if str(exc).strip() else ""
        _LOG.warning("softplc: native backend unavailable (%s: %s); running the Python backend",
                     type(exc).__name__, first[:200])  # fmt: skip
        return None
    return mod.__dict__, f"{modname}.pyx", pyx_locs
