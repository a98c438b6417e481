"""Loading a project into a runnable ``Runtime``: compile, exec, schedule tasks, access values."""

from __future__ import annotations

import dataclasses
import math
import os
import traceback
from collections.abc import Sequence
from pathlib import Path
from typing import Any

from fakes.softplc import rtlib, stdlibs
from fakes.softplc.access import Accessors, Snapshot, snapshot_fn
from fakes.softplc.codegen import ModuleGen
from fakes.softplc.compiler import ProjectCompiler
from fakes.softplc.errors import PlcLoadError, PlcRuntimeError
from fakes.softplc.library import Library, resolve_library
from fakes.softplc.model import PouKind, ProgramModel, SourceLocation, TaskConfig
from fakes.softplc.project import (
    LibraryText,
    SourceUnit,
    load_project_sources,
    parse_st_text,
)


class Runtime:
    """A loaded PLC project. Not thread-safe: one caller drives ``run`` and the accessors."""

    def __init__(self) -> None:
        self.model: ProgramModel
        self.instances: dict[str, Any] = {}
        self.image: Any = None
        self.cycle_count = 0
        self.time_ns = 0
        self.current_task_index = 0
        self.task_start_ns = 0
        self.source = ""
        self.backend = "python"  # or "native": which one runs (load_project's backend)
        self._native_run: Any = None
        self._locs: list[SourceLocation | None] = []
        self._filename = ""
        self._tasks: list[tuple[int, int, TaskConfig, list[Any]]] = []
        self._tick_ns = 1_000_000
        self._task_info: list[Any] = []
        self._lib_state: dict[str, dict[str, Any]] = {}
        self._ns: dict[str, Any] = {}
        self._task_configs: list[TaskConfig] = []
        self._acc: Accessors
        self._snapshots: dict[int, Snapshot] = {}  # compiled per type of the model

    # -- running -------------------------------------------------------------------------------
    @property
    def tick_ns(self) -> int:
        """The base tick (gcd of the task cycle times): one ``run`` cycle."""
        return self._tick_ns

    def run(self, cycles: int = 1) -> None:
        """Run ``cycles`` base ticks; a task runs on the ticks that are multiples of its period."""
        try:
            (self._native_run or run_cycles)(self, cycles)
        except PlcRuntimeError as exc:
            raise self._locate(exc, str(exc)) from exc
        except (ArithmeticError, IndexError, AttributeError, TypeError, ValueError) as exc:
            raise self._locate(exc, f"{type(exc).__name__}: {exc}") from exc

    def reset(self) -> None:
        """Cold start: every variable back to its initial value, cycle count and time to zero.
        The instance objects stay the same (accessors and the image keep working)."""
        fresh = self._ns["_fresh"]()
        for name, obj in fresh.items():
            self.instances[name]._set(obj)
        self.cycle_count = 0
        self.time_ns = 0
        self.task_start_ns = 0
        self.current_task_index = 0
        _fill_task_info(self, self._task_configs, self.model.name)

    def locate(self, exc: BaseException, message: str | None = None) -> PlcRuntimeError:
        """A PlcRuntimeError for an exception raised by generated code, carrying the ST
        file:line of the innermost generated frame."""
        return self._locate(exc, message if message is not None else f"{type(exc).__name__}: {exc}")

    def _locate(self, exc: BaseException, message: str) -> PlcRuntimeError:
        loc = None
        for frame, lineno in traceback.walk_tb(exc.__traceback__):
            if frame.f_code.co_filename == self._filename and 0 < lineno <= len(self._locs):
                loc = self._locs[lineno - 1] or loc
        if isinstance(exc, PlcRuntimeError) and exc.location is not None:
            return exc
        if isinstance(exc, AttributeError) and "NoneType" in message:
            message = "access through an invalid (unset) reference or interface"
        if isinstance(exc, IndexError):
            message = "array index out of bounds"
        return PlcRuntimeError(message.split(": ", 1)[-1] if loc else message, loc)

    def library_state(self, name: str) -> dict[str, Any]:
        return self._lib_state.setdefault(name.lower(), {})

    # -- values --------------------------------------------------------------------------------
    def read(self, name: str) -> Any:
        """The value at a full path (``GVL.var``, ``MAIN.fb.out``, ``MAIN.aBuf[-2]``); structs and
        FB instances as dicts, arrays as lists (copies)."""
        value, t = self._acc.value(name)
        return snapshot_fn(t, self.model, self._snapshots)(value)

    def write(self, name: str, value: Any) -> None:
        """Store ``value`` (checked against the declared type) at a full path."""
        self._acc.resolve(name)[1](value)

    def accessor(self, name: str) -> tuple[Any, Any]:
        """(getter, setter) closures for fast repeated access to one path."""
        getter, setter, _t = self._acc.resolve(name)
        return getter, setter

    def type_of(self, name: str) -> Any:
        return self._acc.resolve(name)[2]

    def symbols(self) -> list[Any]:
        return list(self.image.symbols()) if self.image is not None else []


BACKENDS = ("python", "native")


def select_backend(backend: str | None) -> str:
    """``backend``, or $SOFTPLC_BACKEND when None (default "python"); PlcLoadError if unknown."""
    name = (backend if backend is not None else os.environ.get("SOFTPLC_BACKEND", "")) or "python"
    if name.lower() not in BACKENDS:
        raise PlcLoadError(
            None,
            f"unknown soft PLC backend {name!r}",
            f"use one of {', '.join(BACKENDS)} (argument backend= or $SOFTPLC_BACKEND)",
        )
    return name.lower()


def run_cycles(rt: Runtime, cycles: int) -> None:
    """``cycles`` base ticks of ``rt`` (Runtime.run's loop). The native backend compiles this
    same function into its module (cython_src.py takes its source)."""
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


def _system_info_unit(tasks: list[TaskConfig]) -> SourceUnit:
    n = max(1, len(tasks))
    text = (
        "VAR_GLOBAL\n"
        f"    _TaskInfo : ARRAY[1..{n}] OF PlcTaskSystemInfo;\n"
        "    _AppInfo : PlcAppSystemInfo;\n"
        "END_VAR\n"
    )
    (unit,) = parse_st_text(text, "TwinCAT_SystemInfoVarList", library="Tc2_System")
    return unit


def select_tasks(found: list[TaskConfig], names: Sequence[str], project: str) -> list[TaskConfig]:
    """The tasks of ``found`` that ``names`` lists (case-insensitive, as TwinCAT's names)."""
    by_name = {t.name.lower(): t for t in found}
    missing = [n for n in names if n.lower() not in by_name]
    if missing or not names:
        raise PlcLoadError(
            SourceLocation(project, 0),
            f"no task {missing[0]!r} in the project" if missing else "no task selected",
            f"its tasks: {', '.join(t.name for t in found) or 'none'}",
        )
    wanted = {n.lower() for n in names}
    return [t for t in found if t.name.lower() in wanted]


def _gcd_all(values: list[int]) -> int:
    g = 0
    for v in values:
        g = math.gcd(g, v)
    return g


def _resolve_libraries(
    refs: list[str], libraries: list[Library] | None
) -> tuple[dict[str, Library], list[str]]:
    """The libraries by lower-case name (the built-in ones, those given, those registered for
    the references) and the references no library answers."""
    libs: dict[str, Library] = {}
    explicit = {lib.name.lower(): lib for lib in libraries or []}
    for lib in libraries or []:
        for alias in lib.aliases:
            explicit[alias.lower()] = lib
    for base in stdlibs.builtin_libraries():
        libs[base.name.lower()] = base
    missing: list[str] = []
    for ref in refs:
        key = ref.lower()
        if key in libs:
            continue
        found: Library | None = explicit.get(key) or resolve_library(ref)
        if found is None and key == "tcunit":
            import fakes.softplc.tcunit  # registers the TcUnit subset on import

            del fakes
            found = resolve_library(ref)
        if found is None:
            missing.append(ref)
        else:
            libs[key] = found
    for lib in libraries or []:
        libs.setdefault(lib.name.lower(), lib)
    return libs, missing


def load_project(
    path: str | Path,
    libraries: list[Library] | None = None,
    *,
    tasks: Sequence[str] | None = None,
    backend: str | None = None,
) -> Runtime:
    """Load, check and compile a TwinCAT PLC project (.plcproj). Raises PlcLoadError.

    Every task of the project runs, or with ``tasks`` only those named (as a TwinCAT
    configuration that disables the others: a test task calling PRG_Tests, say).
    ``backend``: "python" (the generated module exec'd) or "native" (compiled by Cython, see
    native.py; falls back to "python" with a log line when it cannot be built); None takes
    $SOFTPLC_BACKEND, default "python". ``Runtime.backend`` says which one runs.
    """
    resolved: list[tuple[dict[str, Library], list[str]]] = []

    def library_texts(refs: list[str]) -> list[LibraryText]:
        resolved.append(_resolve_libraries(refs, libraries))
        libs = {id(v): v for v in resolved[-1][0].values()}.values()
        return [(text, file, lib.name) for lib in libs for file, text in lib.sources]

    src = load_project_sources(path, library_texts)
    if tasks is not None and src.tasks:  # without task objects: the implicit PlcTask (MAIN)
        src = dataclasses.replace(src, tasks=select_tasks(src.tasks, tasks, src.path.name))
    libs, missing = resolved[-1] if resolved else _resolve_libraries(src.library_refs, libraries)
    units = list(src.units)
    for lib in {id(v): v for v in libs.values()}.values():
        for file, text in lib.sources:
            units.extend(parse_st_text(text, file, library=lib.name))
    plc_tasks = list(src.tasks)
    if not plc_tasks:
        if not any(
            type(u.decl).__name__ == "Program" and str(u.decl.name).upper() == "MAIN" for u in units
        ):
            raise PlcLoadError(
                SourceLocation(src.path.name, 0),
                "the project has no task",
                "add a .TcTTO task object calling the programs",
            )
        plc_tasks = [TaskConfig("PlcTask", 1000, 20, ["MAIN"])]
    units.append(_system_info_unit(plc_tasks))
    pc = ProjectCompiler(src.name, units, plc_tasks, libs)
    pc.missing_libs = missing
    pc.types.missing_libs = missing
    try:
        model = pc.build_model()
    except PlcLoadError:
        raise
    except Exception as exc:  # a compiler defect: still say where, never a bare traceback
        unit = pc.current_unit
        raise PlcLoadError(
            SourceLocation(unit.file, 0) if unit is not None else None,
            f"internal compiler error while reading the declarations of "
            f"{unit.name if unit is not None else 'the project'}: {type(exc).__name__}: {exc}",
            "report it with the ST source",
        ) from exc
    for t in plc_tasks:
        for prog in t.programs:
            info = pc.pous.get(prog.lower())
            if info is None or info.kind is not PouKind.PROGRAM:
                raise PlcLoadError(
                    SourceLocation(f"{t.name}.TcTTO", 0),
                    f"task {t.name} calls {prog}, which is not a PROGRAM",
                    "fix the <PouCall> or declare the PROGRAM",
                )
    gen = ModuleGen(pc)
    try:
        em = gen.generate()
    except PlcLoadError:
        raise
    except Exception as exc:  # a compiler defect: name the POU being generated
        raise PlcLoadError(
            gen.current,
            f"internal compiler error: {type(exc).__name__}: {exc}",
            "report it with the ST source",
        ) from exc
    rt = Runtime()
    rt.model = model
    rt.source = em.source
    rt._locs = em.locs
    rt._filename = f"<softplc:{src.name}>"
    ns: dict[str, Any] = rtlib.namespace()
    ns.update(pc.extra_names)
    ns["_rt"] = rt
    try:
        code = compile(em.source, rt._filename, "exec")
    except SyntaxError as exc:  # a compiler defect, never a user error
        raise PlcLoadError(  # noqa: B904 - the generated source is not the user's concern
            em.locs[(exc.lineno or 1) - 1] if exc.lineno else None,
            f"internal code generation error: {exc.msg}",
            "report this with the ST source",
        )
    rt.backend = "python"
    if select_backend(backend) == "native":
        from fakes.softplc.native import load_native

        native = load_native(em.source, em.locs, em.classes, {**pc.extra_names, "_rt": rt})
        if native is not None:
            ns, rt._filename, rt._locs = native
            rt.backend = "native"
            rt._native_run = ns["_run_cycles"]
    if rt.backend == "python":
        exec(code, ns)
    try:
        ns["_make"]()
    except Exception as exc:
        raise PlcLoadError(
            None, f"initialisation failed: {exc}", "check the initial values"
        ) from exc
    for gi in pc.gvls.values():
        rt.instances[gi.name] = ns[gi.pyname]
    for p in pc.pous.values():
        if p.kind is PouKind.PROGRAM:
            rt.instances[p.name] = ns[f"P_{p.name}"]
    periods = [t.cycle_time_us * 1000 for t in plc_tasks]
    rt._tick_ns = _gcd_all(periods)
    ordered = sorted(enumerate(plc_tasks, start=1), key=lambda it: (it[1].priority, it[0]))
    rt._tasks = [
        (i, t.cycle_time_us * 1000, t, [rt.instances[_prog_name(pc, p)]._body for p in t.programs])
        for i, t in ordered
    ]
    rt._ns = ns
    rt._task_configs = plc_tasks
    _fill_task_info(rt, plc_tasks, src.name)
    rt._acc = Accessors(model, rt.instances)
    rt.image = _make_image(model, rt.instances)
    return rt


def _fill_task_info(rt: Runtime, tasks: list[TaskConfig], project: str) -> None:
    sysinfo = rt.instances["TwinCAT_SystemInfoVarList"]
    rt._task_info = sysinfo._TaskInfo
    for i, t in enumerate(tasks, start=1):
        ti = sysinfo._TaskInfo[i - 1]
        ti.CycleTime = t.cycle_time_us * 10
        ti.Priority = t.priority
        ti.AdsPort = 350 + i - 1
        ti.TaskName = t.name[:63]
    sysinfo._AppInfo.TaskCnt = len(tasks)
    sysinfo._AppInfo.AdsPort = 851
    sysinfo._AppInfo.AppName = "Port_851"
    sysinfo._AppInfo.ProjectName = project[:63]


def _prog_name(pc: ProjectCompiler, name: str) -> str:
    return pc.pous[name.lower()].name


def _make_image(model: ProgramModel, instances: dict[str, Any]) -> Any:
    from fakes.softplc.image import MemoryImage
    from fakes.softplc.layout import LayoutError

    try:
        return MemoryImage(model, instances)
    except LayoutError as exc:  # the message says what to change in the declarations
        raise PlcLoadError(
            None,
            f"memory image: {exc}",
            "TwinCAT would lay this out differently or reject it; see the message",
        ) from exc
