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

from fakes.softplc.cython_src import FORMAT, cython_source
from fakes.softplc.model import SourceLocation

_LOG = logging.getLogger("fakes.softplc")
CFLAGS = ("-O1", "-g0")  # gcc options of the build (part of the cache key); no debug info


# ---- building and caching ------------------------------------------------------------------------
def _cache_dir() -> Path:
    env = os.environ.get("SOFTPLC_CACHE_DIR")
    if env is not None and env.lower() in ("", "off", "0", "none"):
        return Path(tempfile.gettempdir()) / f"softplc-native-{os.getuid()}"
    return (Path(env) if env else Path.home() / ".cache" / "softplc") / "native"


def module_key(pyx: str) -> str:
    from importlib.metadata import version

    h = hashlib.sha256()
    for part in (FORMAT, version("cython"), sys.version, " ".join(CFLAGS)):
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
