"""Reading a TwinCAT PLC project from disk: the ``.plcproj`` and every object it lists.

The result is a list of ``SourceUnit`` records (one per POU, DUT, GVL or interface) holding blark's
transformed declarations and bodies, plus the tasks and library references. Nothing here knows
the language's semantics; that is the compiler's job.
"""

from __future__ import annotations

import hashlib
import multiprocessing
import os
import pickle
import re
import threading
import xml.etree.ElementTree as ET
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import blark
import blark.parse as bparse
import blark.transform as tf

from fakes.softplc.errors import PlcLoadError
from fakes.softplc.model import SourceLocation, TaskConfig
from fakes.softplc.parser import get_parser

_MSBUILD_NS = "{http://schemas.microsoft.com/developer/msbuild/2003}"
_OBJECT_SUFFIXES = {".tcpou", ".tcdut", ".tcgvl", ".tcio"}


@dataclass
class PropertyUnit:
    name: str
    decl: Any  # tf.Property of the getter (or setter when there is no getter)
    get_decl: Any | None = None
    get_body: Any | None = None
    set_decl: Any | None = None
    set_body: Any | None = None
    location: SourceLocation | None = None


@dataclass
class SourceUnit:
    """One top-level object of the project (a POU, a DUT, a GVL or an interface)."""

    name: str
    decl: Any  # tf.FunctionBlock / Program / Function / Interface / DataTypeDeclaration / GVL
    file: str
    body: Any | None = None  # tf.StatementList
    methods: list[tuple[Any, Any]] = field(default_factory=list)  # (tf.Method, body)
    properties: list[PropertyUnit] = field(default_factory=list)
    actions: list[tuple[str, Any, SourceLocation]] = field(default_factory=list)
    gvl_blocks: list[Any] = field(default_factory=list)  # tf.GlobalVariableDeclarations
    comments: dict[int, list[str]] = field(default_factory=dict)  # line -> comment/pragma texts
    library: str | None = None  # name of the library this unit comes from


@dataclass
class ProjectSources:
    name: str
    path: Path
    units: list[SourceUnit]
    tasks: list[TaskConfig]
    library_refs: list[str]


def _loc(file: str, meta: Any) -> SourceLocation:
    line = getattr(meta, "line", None) or 0
    return SourceLocation(file, int(line))


def _syntax_error(result: Any, file: str) -> PlcLoadError:
    exc = result.exception
    # blark has already mapped the line of an UnexpectedInput into file coordinates; the text
    # lark wrote still names the line within the code section, so that part is dropped
    line = getattr(exc, "line", None)
    first = str(exc).strip().splitlines()[0] if str(exc).strip() else type(exc).__name__
    first = re.sub(r",? at line \d+ col \d+", "", first)
    col = getattr(exc, "column", None)
    if isinstance(col, int) and col > 0:
        first += f" (column {col})"
    if not isinstance(line, int) or line <= 0:  # end of input: the section's last line
        line = max(result.line_map.values()) if result.line_map else 0
        first += " (at the end of the section: an END_IF, END_VAR, ... is missing)"
    return PlcLoadError(
        SourceLocation(file, int(line) if isinstance(line, int) else 0),
        f"syntax error: {first}",
        "fix the Structured Text; TwinCAT XAE would reject it too",
    )


def _collect_comments(result: Any, into: dict[int, list[str]]) -> None:
    for tok in result.comments or []:
        into.setdefault(int(tok.line), []).append(str(tok))


def _first_item(result: Any, file: str) -> Any:
    if result.exception is not None:
        raise _syntax_error(result, file)
    code = result.transform()
    items = list(code.items)
    return items[0] if items else None


_FILE_CACHE: dict[tuple[str, int, int], list[SourceUnit]] = {}
_TEXT_CACHE: dict[tuple[str, str, str | None], list[SourceUnit]] = {}
_FAILED: dict[tuple[str, int, int], PlcLoadError] = {}  # files that do not parse, by stat
_CACHE_FORMAT = "softplc-units-2"  # bumped when the preprocessing changes


_LTIME = re.compile(r"\b(LTIME|LT)#(-?)([0-9_.]+(?:d|h|ms|m|s|us|ns)[0-9_.dhmsun]*)", re.I)
_LTIME_PART = re.compile(r"([0-9_.]+)(ms|us|ns|d|h|m|s)", re.I)
_NS_PER = {"d": 86_400 * 10**9, "h": 3_600 * 10**9, "m": 60 * 10**9, "s": 10**9,
           "ms": 10**6, "us": 10**3, "ns": 1}  # fmt: skip


def _ltime_in_ns(text: str) -> str:
    """blark's grammar rejects LTIME literals that mix us/ns with larger units
    (LTIME#1h7ns); they are rewritten as the same duration in ns before parsing."""

    def one(m: re.Match[str]) -> str:
        body = m.group(3)
        if not re.search(r"(us|ns)", body, re.I) or _LTIME_PART.fullmatch(body):
            return m.group(0)
        parts = _LTIME_PART.findall(body)
        if "".join(n + u for n, u in parts).lower() != body.lower():
            return m.group(0)  # not a duration: left for the parser to report
        total = sum(round(float(n.replace("_", "")) * _NS_PER[u.lower()]) for n, u in parts)
        return f"{m.group(1)}#{m.group(2)}{total}ns"

    return _LTIME.sub(one, text)


_PREPROCESSORS = (_ltime_in_ns,)


def _disk_cache_dir() -> Path | None:
    """Where parsed units are kept between processes ($SOFTPLC_CACHE_DIR, default
    ~/.cache/softplc; "off" disables). blark's Earley parser needs seconds per large POU."""
    env = os.environ.get("SOFTPLC_CACHE_DIR")
    if env is not None and env.lower() in ("", "off", "0", "none"):
        return None
    return Path(env) if env else Path.home() / ".cache" / "softplc"


def _disk_key(name: str, data: bytes, kind: str) -> str:
    h = hashlib.sha256()
    # the record layout is part of the key: a changed SourceUnit never meets an old pickle
    layout = ",".join([*SourceUnit.__dataclass_fields__, *PropertyUnit.__dataclass_fields__])
    for part in (_CACHE_FORMAT, getattr(blark, "__version__", "?"), layout, kind, name):
        h.update(part.encode() + b"\0")
    h.update(data)
    return h.hexdigest()


def _cached(name: str, data: bytes, kind: str, parse: Any) -> list[SourceUnit]:
    """Parse through the on-disk cache; keyed by content, so a changed file is parsed again."""
    cache = _disk_cache_dir()
    path = cache / f"{_disk_key(name, data, kind)}.pickle" if cache is not None else None
    if path is not None and path.is_file():
        try:
            units = pickle.loads(path.read_bytes())
        except Exception:  # a corrupt or foreign cache entry: parse again
            units = None
        if isinstance(units, list):
            return units
        if isinstance(units, dict) and "error" in units:  # a file that does not parse
            file, line, construct, hint = units["error"]
            raise PlcLoadError(SourceLocation(file, line), construct, hint)
    failure: PlcLoadError | None = None
    try:
        units = parse()
        record: Any = units
    except PlcLoadError as exc:  # kept too: an unchanged broken file is not parsed again
        failure = exc
        loc = exc.location or SourceLocation(name, 0)
        record = {"error": (loc.file, loc.line, exc.construct, exc.hint)}
    if path is not None:
        try:
            path.parent.mkdir(parents=True, exist_ok=True)
            tmp = path.with_suffix(f".{os.getpid()}.tmp")
            tmp.write_bytes(pickle.dumps(record, protocol=pickle.HIGHEST_PROTOCOL))
            tmp.replace(path)
        except OSError:  # a read-only home: run without the cache
            pass
    if failure is not None:
        raise failure
    return units  # type: ignore[no-any-return]


LibraryText = tuple[str, str, str | None]  # (ST text, file name, library), as parse_st_text takes


def _pool_parse(task: tuple[Any, ...]) -> bytes | None:
    """Worker: parse one object file ``("file", path)`` or library text ``("text", text, file,
    library)`` into the disk cache (units or its syntax error); with the cache off, the units
    come back through the pipe; None when it cannot be read (the parent then parses it itself)."""
    parse: Callable[[], list[SourceUnit]]
    if task[0] == "file":
        p = Path(task[1])
        name, kind = p.name, "object"

        def parse() -> list[SourceUnit]:
            return _parse_object_file(p)
    else:
        _, text, file, library = task
        name, kind = f"{file}|{library}", "text"

        def parse() -> list[SourceUnit]:
            return _parse_st_text(text, file, library)

    if _disk_cache_dir() is None:  # no disk cache: hand the units back through the pipe
        try:
            return pickle.dumps(parse(), protocol=pickle.HIGHEST_PROTOCOL)
        except Exception:
            return None
    try:
        data = Path(task[1]).read_bytes() if kind == "object" else task[1].encode()
        _cached(name, data, kind, parse)
    except PlcLoadError:
        return b"error"
    except Exception:
        return None
    return b"ok"


def _on_disk(name: str, data: bytes, kind: str) -> bool:
    cache = _disk_cache_dir()
    return cache is not None and (cache / f"{_disk_key(name, data, kind)}.pickle").is_file()


def _prefetch(paths: list[Path], texts: Sequence[LibraryText] = ()) -> None:
    """Parse the files and library texts missing from both caches in parallel, the largest
    first so that no worker is left with a big one at the end (blark needs seconds per large
    POU). Only from a single-threaded process: forking one that runs threads is not safe."""
    todo: list[tuple[int, tuple[Any, ...]]] = []
    for p in paths:
        st = p.stat()
        if (str(p.resolve()), st.st_size, st.st_mtime_ns) in _FILE_CACHE:
            continue
        if _on_disk(p.name, p.read_bytes(), "object"):
            continue
        todo.append((st.st_size, ("file", str(p))))
    for text, file, library in texts:
        if (text, file, library) in _TEXT_CACHE or _on_disk(
            f"{file}|{library}", text.encode(), "text"
        ):
            continue
        todo.append((len(text.encode()), ("text", text, file, library)))
    todo.sort(key=lambda t: -t[0])
    tasks = [t for _, t in todo]
    workers = min(os.cpu_count() or 1, len(tasks))
    if workers < 2 or len(tasks) < 3 or threading.active_count() > 1:
        return
    try:
        ctx = multiprocessing.get_context("fork")
    except ValueError:
        return
    with ctx.Pool(workers) as pool:  # the workers leave their results in the disk cache
        results = pool.map(_pool_parse, tasks, chunksize=1)
    for task, blob in zip(tasks, results, strict=True):
        if blob in (None, b"ok", b"error"):
            continue
        assert blob is not None
        if task[0] == "file":
            st = Path(task[1]).stat()
            _FILE_CACHE[(str(Path(task[1]).resolve()), st.st_size, st.st_mtime_ns)] = pickle.loads(
                blob
            )
        else:
            _TEXT_CACHE[(task[1], task[2], task[3])] = pickle.loads(blob)


def parse_object_file(path: Path) -> list[SourceUnit]:
    """Parse one .TcPOU/.TcDUT/.TcGVL/.TcIO file into its units (cached by content in memory
    and on disk; the units are never modified)."""
    st = path.stat()
    key = (str(path.resolve()), st.st_size, st.st_mtime_ns)
    hit = _FILE_CACHE.get(key)
    if hit is None:
        failed = _FAILED.get(key)
        if failed is not None:
            raise PlcLoadError(failed.location, failed.construct, failed.hint)
        try:
            hit = _cached(path.name, path.read_bytes(), "object", lambda: _parse_object_file(path))
        except PlcLoadError as exc:
            _FAILED[key] = exc
            raise
        _FILE_CACHE[key] = hit
    return hit


def _parse_object_file(path: Path) -> list[SourceUnit]:
    file = path.name
    units: dict[str, SourceUnit] = {}
    props: dict[tuple[str, str], PropertyUnit] = {}
    try:
        results = list(bparse.parse(path, preprocessors=_PREPROCESSORS, parser=get_parser()))
    except Exception as exc:  # blark raises for XML it cannot read
        raise PlcLoadError(
            SourceLocation(file, 0), f"cannot read TwinCAT object: {exc}", "check the XML"
        ) from exc
    for res in results:
        ident = res.identifier or ""
        owner_name = (res.parent.identifier if res.parent is not None else None) or ident
        owner_name = owner_name.split("/")[0].split(".")[0]
        unit = units.get(owner_name.lower())
        base, _, part = ident.partition("/")
        pieces = base.split(".")
        item = _first_item(res, file)
        if unit is None:
            unit = SourceUnit(name=owner_name, decl=None, file=file)
            units[owner_name.lower()] = unit
        _collect_comments(res, unit.comments)
        stype = str(res.item.type)
        if len(pieces) == 1 and stype == "var_global":
            if item is not None:
                unit.gvl_blocks.extend(
                    i for i in res.transform().items if isinstance(i, tf.GlobalVariableDeclarations)
                )
                unit.decl = unit.decl or "GVL"
            continue
        if len(pieces) == 1:
            if part == "implementation":
                unit.body = item
            else:
                unit.decl = item
            continue
        member = pieces[1]
        if stype == "action":
            first = res.item.lines[0].lineno if res.item.lines else 0
            unit.actions.append((member, item, SourceLocation(file, first)))
        elif stype == "method":
            if part == "implementation":
                decl, _ = unit.methods[-1]
                unit.methods[-1] = (decl, item)
            else:
                unit.methods.append((item, None))
        elif stype in ("property_get", "property_set", "property"):
            key = (owner_name.lower(), member.lower())
            prop = props.get(key)
            if prop is None:
                prop = PropertyUnit(member, None)
                props[key] = prop
                unit.properties.append(prop)
            if part == "declaration":
                prop.decl = prop.decl or item
                prop.location = prop.location or _loc(file, getattr(item, "meta", None))
                if stype == "property_get":
                    prop.get_decl = item
                elif stype == "property_set":
                    prop.set_decl = item
            elif stype == "property_get":
                prop.get_body = item if item is not None else tf.StatementList([])
            elif stype == "property_set":
                prop.set_body = item if item is not None else tf.StatementList([])
        else:
            raise PlcLoadError(
                SourceLocation(file, 0), f"unsupported object part {ident!r} ({stype})", ""
            )
    return [u for u in units.values() if u.decl is not None]


def parse_st_text(text: str, file: str, library: str | None = None) -> list[SourceUnit]:
    """Parse plain ST text (as libraries ship it): TYPE, FUNCTION, FUNCTION_BLOCK, PROGRAM,
    INTERFACE, VAR_GLOBAL, and METHOD/PROPERTY/ACTION items following their function block."""
    key = (text, file, library)
    hit = _TEXT_CACHE.get(key)
    if hit is None:
        hit = _cached(
            f"{file}|{library}", text.encode(), "text", lambda: _parse_st_text(text, file, library)
        )
        _TEXT_CACHE[key] = hit
    return hit


def _parse_st_text(text: str, file: str, library: str | None) -> list[SourceUnit]:
    res = bparse.parse_source_code(text, fn=file, preprocessors=_PREPROCESSORS, parser=get_parser())
    if res.exception is not None:
        raise _syntax_error(res, file)
    code = res.transform()
    units: list[SourceUnit] = []
    comments: dict[int, list[str]] = {}
    _collect_comments(res, comments)
    owner: SourceUnit | None = None
    for item in code.items:
        if isinstance(item, (tf.FunctionBlock, tf.Program, tf.Function, tf.Interface)):
            owner = SourceUnit(
                str(item.name), item, file, body=getattr(item, "body", None), library=library
            )
            owner.comments = comments
            units.append(owner)
        elif isinstance(item, tf.DataTypeDeclaration):
            name = str(getattr(item.declaration, "name", "?"))
            unit = SourceUnit(name, item, file, library=library)
            unit.comments = comments
            units.append(unit)
        elif isinstance(item, tf.GlobalVariableDeclarations):
            name = str(item.name or Path(file).stem)
            unit = SourceUnit(name, "GVL", file, gvl_blocks=[item], library=library)
            unit.comments = comments
            units.append(unit)
        elif isinstance(item, (tf.Method, tf.Property, tf.Action)):
            if owner is None:
                raise PlcLoadError(
                    _loc(file, item.meta),
                    f"{type(item).__name__.upper()} {item.name} outside a FUNCTION_BLOCK",
                    "put it after the FUNCTION_BLOCK it belongs to",
                )
            if isinstance(item, tf.Method):
                owner.methods.append((item, item.body))
            elif isinstance(item, tf.Action):
                owner.actions.append((str(item.name), item.body, _loc(file, item.meta)))
            else:
                raise PlcLoadError(
                    _loc(file, item.meta),
                    "PROPERTY in plain ST library text",
                    "libraries declare methods; write properties in .TcPOU objects",
                )
        else:
            raise PlcLoadError(
                _loc(file, getattr(item, "meta", None)),
                f"unsupported top-level item {type(item).__name__}",
                "",
            )
    return units


def _text(el: ET.Element | None) -> str:
    return (el.text or "").strip() if el is not None else ""


def parse_task_file(path: Path) -> TaskConfig:
    """A .TcTTO task object: name, cycle time (µs), priority, programs called."""
    try:
        root = ET.parse(path).getroot()
    except ET.ParseError as exc:
        raise PlcLoadError(SourceLocation(path.name, 0), f"bad task XML: {exc}", "") from exc
    task = root.find("Task")
    if task is None:
        raise PlcLoadError(SourceLocation(path.name, 0), "no <Task> element", "")
    name = task.get("Name") or path.stem
    cycle = _text(task.find("CycleTime"))
    prio = _text(task.find("Priority"))
    calls = [_text(pc.find("Name")) for pc in task.findall("PouCall")]
    if not cycle.isdigit() or int(cycle) <= 0:
        raise PlcLoadError(
            SourceLocation(path.name, 0),
            f"task {name}: <CycleTime> {cycle!r} is not a positive number of µs",
            "1 ms is <CycleTime>1000</CycleTime>",
        )
    return TaskConfig(
        name=name,
        cycle_time_us=int(cycle),
        priority=int(prio) if prio.lstrip("-").isdigit() else 20,
        programs=[c for c in calls if c],
    )


def load_project_sources(
    path: str | Path, library_texts: Callable[[list[str]], list[LibraryText]] | None = None
) -> ProjectSources:
    """Read the .plcproj and parse every object it lists. ``library_texts`` maps the library
    references to the ST texts the caller will parse (``parse_st_text``): they are parsed in
    the same parallel pass as the objects."""
    proj = Path(path)
    if not proj.is_file():
        raise PlcLoadError(SourceLocation(str(proj), 0), "project file not found", "")
    try:
        root = ET.parse(proj).getroot()
    except ET.ParseError as exc:
        raise PlcLoadError(SourceLocation(proj.name, 0), f"bad .plcproj XML: {exc}", "") from exc
    ns = _MSBUILD_NS if root.tag.startswith(_MSBUILD_NS) else ""
    name_el = root.find(f"./{ns}PropertyGroup/{ns}Name")
    name = _text(name_el) or proj.stem
    units: list[SourceUnit] = []
    tasks: list[TaskConfig] = []
    items: list[Path] = []
    for item in root.iter(f"{ns}Compile"):
        include = item.get("Include") or ""
        rel = Path(*re.split(r"[\\/]", include))
        full = proj.parent / rel
        if not full.is_file():
            raise PlcLoadError(
                SourceLocation(proj.name, 0),
                f"<Compile Include={include!r}> names a missing file",
                "add the file or remove the item from the .plcproj",
            )
        items.append(full)
    libs = [
        (el.get("Include") or "").strip()
        for el in root.iter(f"{ns}PlaceholderReference")
        if el.get("Include")
    ]
    libs += [
        (el.get("Include") or "").split(",")[0].strip()
        for el in root.iter(f"{ns}LibraryReference")
        if el.get("Include")
    ]
    _prefetch(
        [f for f in items if f.suffix.lower() in _OBJECT_SUFFIXES],
        library_texts(libs) if library_texts is not None else [],
    )
    for full in items:
        suffix = full.suffix.lower()
        if suffix in _OBJECT_SUFFIXES:
            units.extend(parse_object_file(full))
        elif suffix == ".tctto":
            tasks.append(parse_task_file(full))
    return ProjectSources(name=name, path=proj, units=units, tasks=tasks, library_refs=libs)
