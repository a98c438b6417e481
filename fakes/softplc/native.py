"""The native backend: the generated module compiled by Cython into a C extension module.

Touches: the compiler cache ($SOFTPLC_CACHE_DIR/native, default ~/.cache/softplc/native), a
temporary build directory, gcc (through setuptools), and the interpreter's module loader.

The Python source that codegen.py emits is turned into Cython source line for line: STRUCT and
FB classes become extension types whose LREAL/REAL members are C doubles, BOOL members C ints and
STRUCT/FB members typed references, so arithmetic on them runs unboxed. Everything else (integers,
whose wrap-around the generated code spells out; arrays, strings, references) stays a Python
object with exactly the Python backend's semantics. Helpers of rtlib.py that hot code calls are
replaced by C functions with the same results (rounding to REAL, division, SQRT, REAL_TO_INT).
Cython keeps Python's semantics for the rest: division by zero raises, list indexing is bounds
checked, an attribute of an unset reference raises AttributeError (nonecheck), and faults carry
the .pyx line, which the runtime maps back to the ST file:line as for the Python backend.

A compiled module is cached by the hash of its Cython source, so only the first load on a machine
pays the compile (about a minute or two for plc/). When Cython or a C compiler is missing, or the
build fails, ``load_native`` logs one line and returns None: the caller runs the Python backend.
"""

from __future__ import annotations

import ast
import fcntl
import hashlib
import importlib.util
import logging
import os
import shutil
import sys
import tempfile
import time
from pathlib import Path
from types import ModuleType
from typing import Any

from fakes.softplc.model import ElementaryType, SourceLocation, StructType, VarSection
from fakes.softplc.typesys import is_fb, unalias

_LOG = logging.getLogger("fakes.softplc")
_FORMAT = "1"  # bump when the translation below changes: old modules are never loaded again
CFLAGS = ("-O1",)  # -O2 compiles about twice as long for a few per cent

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
    "_FbBase", "_fdiv", "_f32", "_msqrt", "_nan", "_round_half_away")})

cdef class _FbBase:
    """Base of every generated function block / program class."""
    __slots__ = ()
    def _body(self):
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


def _ctype(d: Any, classes: dict[str, Any]) -> str:
    """The Cython type of one member: C types only where they hold every value exactly."""
    if d.var.section is VarSection.IN_OUT:
        return "object"  # a binding, unset (None) before the first call
    t = unalias(d.var.type)
    if isinstance(t, ElementaryType):
        if t.name == "BOOL":
            return "bint"
        return "double" if t.kind.value == "float" else "object"
    if isinstance(t, StructType) and not t.is_union and f"S_{t.name}" in classes:
        return f"S_{t.name}"
    if is_fb(t) and f"C_{t.name}" in classes:
        return f"C_{t.name}"
    return "object"


def cython_source(
    source: str,
    locs: list[SourceLocation | None],
    classes: dict[str, tuple[str | None, list[Any]]],
) -> tuple[str, list[SourceLocation | None]]:
    """The Cython translation of a generated module and the ST location of each of its lines."""
    from fakes.softplc.exprs import py_attr

    out: list[str] = [_DIRECTIVES, *_PRELUDE.splitlines()]
    out_locs: list[SourceLocation | None] = [None] * len(out)
    in_cdef = False
    lines = source.splitlines()
    i = 0
    in_init = False  # inside an extension type's __init__ (which Cython lets return no value)
    while i < len(lines):
        text = lines[i]
        if text.startswith("    def "):
            in_init = text.startswith("    def __init__(") and bool(out) and in_cdef
        elif not text.startswith(" "):
            in_cdef = False
        if in_init and text == "        return None":
            text = "        return"
        name = text[6:].split("(")[0].rstrip(":") if text.startswith("class ") else ""
        if name in classes:
            in_cdef = True
            out.append("cdef " + text)
            out_locs.append(locs[i])
            slots_line = lines[i + 1]
            out.append(slots_line)
            out_locs.append(locs[i + 1])
            slots = ast.literal_eval(slots_line.split("=", 1)[1].strip())
            by_attr = {py_attr(d.var.name, d.var.source): d for d in classes[name][1]}
            for attr in slots:
                d = by_attr.get(attr)
                ctype = _ctype(d, classes) if d is not None else "object"
                out.append(f"    cdef public {ctype} {attr}")
                out_locs.append(locs[i])
            i += 2
            continue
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
    import Cython

    h = hashlib.sha256()
    for part in (_FORMAT, Cython.__version__, sys.version, " ".join(CFLAGS)):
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
        try:
            Path(f"{modname}.pyx").write_text(pyx)
            ext = Extension(modname, [f"{modname}.pyx"], extra_compile_args=list(CFLAGS))
            mods = cythonize([ext], quiet=True, force=True)
            dist = Distribution({"ext_modules": mods})
            cmd: Any = dist.get_command_obj("build_ext")
            cmd.inplace = True
            cmd.ensure_finalized()
            cmd.run()
            built = next(Path(tmp).glob(f"{modname}*.so"))
            partial = target.with_suffix(f".{os.getpid()}.part")
            shutil.copyfile(built, partial)
            os.replace(partial, target)  # atomic: a concurrent loader sees all or nothing
        finally:
            os.chdir(cwd)
    return time.perf_counter() - t0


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
                    _LOG.warning("softplc: compiled the native module %s in %.1f s (cached in %s)",
                                 modname, seconds, cache)  # fmt: skip
        mod = _load(target, modname, names)
    except Exception as exc:  # no compiler, a Cython error, a broken cache file: run Python
        first = str(exc).strip().splitlines()[0] if str(exc).strip() else ""
        _LOG.warning("softplc: native backend unavailable (%s: %s); running the Python backend",
                     type(exc).__name__, first[:200])  # fmt: skip
        return None
    return mod.__dict__, f"{modname}.pyx", pyx_locs
