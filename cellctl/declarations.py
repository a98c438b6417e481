"""The PLC program's declarations read from the ``plc/`` sources: enums, struct layouts, version.

Reads ``DUTs/*.TcDUT`` and ``GVLs/*.TcGVL`` of the PLC project under ``plc/`` with blark and
builds a ``drivers.plc_types.PlcTypeTable``, so the supervisor takes names, types, byte layouts
and enum values from the program itself. Touches only those files (and a JSON cache of the
result under ``~/.cache/cellctl``, keyed by their content: blark needs about a second per DUT).

Layout rules (Beckhoff InfoSys, TC3 PLC "Alignment" and "Attribute 'pack_mode'"): elementary
types are aligned to their size capped at 8; STRING(n) is n+1 bytes at any byte address; a
struct is aligned to its largest member's alignment and padded to a multiple of it; an enum has
its base type's size (INT unless declared); ``{attribute 'pack_mode' := 'N'}`` caps alignment at
N (0 and 1 both mean byte packing). Every ADS-exchanged struct of the cell is ``pack_mode 1``.
"""

from __future__ import annotations

import hashlib
import json
import os
import re
from dataclasses import asdict, dataclass, field
from functools import lru_cache
from pathlib import Path
from typing import Any

from cellctl.errors import ConfigError
from drivers.plc_types import PlcEnum, PlcMember, PlcStruct, PlcTypeTable

DEFAULT_PLC_DIR = Path(__file__).resolve().parent.parent / "plc"
_CACHE_FORMAT = "cellctl-declarations-3"
_NATURAL_PACK = 8  # TwinCAT 3 aligns to at most 8 bytes on every platform

ELEMENTARY_SIZES: dict[str, int] = {
    "BOOL": 1, "BYTE": 1, "SINT": 1, "USINT": 1,
    "WORD": 2, "INT": 2, "UINT": 2,
    "DWORD": 4, "DINT": 4, "UDINT": 4, "REAL": 4,
    "TIME": 4, "TOD": 4, "TIME_OF_DAY": 4, "DATE": 4, "DT": 4, "DATE_AND_TIME": 4,
    "LWORD": 8, "LINT": 8, "ULINT": 8, "LREAL": 8, "LTIME": 8,
}  # fmt: skip
_DEFAULT_STRING_LENGTH = 80
_UNIT = re.compile(r"\[([^\[\]]+)\]\s*$")
_PACK_MODE = re.compile(r"\{\s*attribute\s+'pack_mode'\s*:=\s*'(\d+)'\s*\}")
_STRING = re.compile(r"^STRING\((\d+)\)$")
_ARRAY = re.compile(r"^ARRAY \[([^\]]+)\] OF (.+)$")


class DeclarationError(ConfigError):
    """The ``plc/`` sources are missing or declare something this reader cannot lay out."""


def unit_of(comment: str) -> str | None:
    """The unit of a declaration comment ``meaning [unit]`` ("N", "m/s", "-"), None if absent."""
    m = _UNIT.search(comment.strip())
    return m.group(1).strip() if m else None


def find_project_dir(plc_dir: Path | str | None = None) -> Path:
    """The folder of the one ``.plcproj`` under ``plc_dir`` (default: the repository's ``plc/``)."""
    root = Path(plc_dir) if plc_dir is not None else DEFAULT_PLC_DIR
    if not root.is_dir():
        raise DeclarationError(
            f"no PLC sources at {root}: cellctl reads the program's declarations from the "
            "repository's plc/ folder; run from a checkout of the repository or give its plc/ path"
        )
    projects = sorted(root.rglob("*.plcproj"))
    if len(projects) != 1:
        found = ", ".join(str(p) for p in projects) or "none"
        raise DeclarationError(f"expected one .plcproj under {root}, found {found}")
    return projects[0].parent


def load_declarations(plc_dir: Path | str | None = None) -> PlcTypeTable:
    """Every enum and struct the PLC program declares, with TwinCAT's byte layout."""
    data = _parse_cached(find_project_dir(plc_dir))
    table = PlcTypeTable()
    for e in data["enums"]:
        table.enums[e["name"]] = PlcEnum(
            e["name"], e["base_type"], dict(e["values"]), dict(e.get("comments", {}))
        )
    for s in data["structs"]:
        members = tuple(PlcMember(**m) for m in s["members"])
        table.structs[s["name"]] = PlcStruct(s["name"], s["size"], members)
    return table


def plc_version(plc_dir: Path | str | None = None) -> str:
    """The project version the sources declare: ``GVL_Ads.sVersion``'s initial value."""
    project = find_project_dir(plc_dir)
    version = _parse_cached(project)["globals"].get("GVL_Ads.sVersion")
    if version is None or not version.get("default"):
        raise DeclarationError(f"{project}: GVL_Ads declares no sVersion with an initial value")
    text = str(version["default"])
    return text[1:-1] if len(text) >= 2 and text[0] == text[-1] == "'" else text


def global_type(name: str, plc_dir: Path | str | None = None) -> str:
    """The declared type of a global variable, e.g. ``GVL_Ads.stParams`` -> ``ST_Params``."""
    data = _parse_cached(find_project_dir(plc_dir))
    try:
        return str(data["globals"][name]["type_name"])
    except KeyError:
        raise DeclarationError(f"the PLC program declares no global {name!r}") from None


# ---- parsing (cached by content) -------------------------------------------------------------
@dataclass
class _RawMember:
    name: str
    type_name: str
    comment: str
    default: str | None


@dataclass
class _RawStruct:
    name: str
    pack_mode: int | None
    members: list[_RawMember] = field(default_factory=list)


@dataclass
class _Raw:
    enums: dict[str, PlcEnum] = field(default_factory=dict)
    structs: dict[str, _RawStruct] = field(default_factory=dict)
    globals: dict[str, dict[str, str | None]] = field(default_factory=dict)


def _source_files(project: Path) -> list[Path]:
    files = sorted((project / "DUTs").glob("*.TcDUT")) + sorted((project / "GVLs").glob("*.TcGVL"))
    if not files:
        raise DeclarationError(f"{project}: no DUTs/*.TcDUT or GVLs/*.TcGVL files")
    return files


def _parse_cached(project: Path) -> dict[str, Any]:
    files = _source_files(project)
    # the key covers this reader's own source too: a changed reader never reads old entries
    digest = hashlib.sha256(_CACHE_FORMAT.encode() + Path(__file__).read_bytes())
    for f in files:
        digest.update(f.name.encode() + b"\0" + f.read_bytes() + b"\0")
    return _cached_json(digest.hexdigest(), tuple(files))


def _cache_dir() -> Path | None:
    env = os.environ.get("CELLCTL_CACHE_DIR")
    if env is not None and env.lower() in ("", "off", "0", "none"):
        return None
    return Path(env) if env else Path.home() / ".cache" / "cellctl"


@lru_cache(maxsize=8)
def _cached_json(key: str, files: tuple[Path, ...]) -> dict[str, Any]:
    cache = _cache_dir()
    path = cache / f"{key}.json" if cache is not None else None
    if path is not None and path.is_file():
        try:
            data: dict[str, Any] = json.loads(path.read_text())
            return data
        except (OSError, ValueError):
            pass  # a damaged cache entry is rebuilt below
    raw = _Raw()
    for f in files:
        _parse_file(f, raw)
    table = _lay_out(raw)
    data = {
        "enums": [asdict(e) for e in table.enums.values()],
        "structs": [asdict(s) for s in table.structs.values()],
        "globals": raw.globals,
    }
    if path is not None:
        try:
            path.parent.mkdir(parents=True, exist_ok=True)
            tmp = path.with_suffix(f".{os.getpid()}.tmp")
            tmp.write_text(json.dumps(data))
            tmp.replace(path)
        except OSError:
            pass  # the cache only saves time; the table is complete without it
    return data


def _comment(lines: dict[int, list[str]], meta: Any) -> str:
    texts = lines.get(getattr(meta, "end_line", None) or -1) or lines.get(
        getattr(meta, "line", None) or -1, []
    )
    out = []
    for t in texts:
        s = t.strip()
        if s.startswith("//"):
            out.append(s[2:].strip())
        elif s.startswith("(*") and s.endswith("*)"):
            out.append(s[2:-2].strip())
    return " ".join(out)


def _parse_file(path: Path, raw: _Raw) -> None:
    import blark.parse as bparse  # slow to import: only when the cache misses
    import blark.transform as tf

    try:
        results = list(bparse.parse(path))
    except Exception as exc:  # blark raises assorted errors for XML it cannot read
        raise DeclarationError(f"{path}: cannot read the TwinCAT object ({exc})") from exc
    for res in results:
        if res.exception is not None:
            raise DeclarationError(f"{path}: blark cannot parse it: {res.exception}")
        lines: dict[int, list[str]] = {}
        for tok in res.comments or []:
            lines.setdefault(int(tok.line), []).append(str(tok))
        pack = None
        for tok in res.comments or []:
            m = _PACK_MODE.search(str(tok))
            if m:
                pack = int(m.group(1))
        gvl = (res.identifier or path.stem).split("/")[0]
        for item in res.transform().items:
            if isinstance(item, tf.GlobalVariableDeclarations):
                for var in item.items:
                    spec = getattr(var.init, "spec", var.init)
                    value = getattr(var.init, "value", None)
                    for name in var.spec.variables:
                        raw.globals[f"{gvl}.{name}"] = {
                            "type_name": _spell(str(spec)),
                            "default": None if value is None else str(value),
                            "comment": _comment(lines, var.meta),
                        }
                continue
            decl = getattr(item, "declaration", None)
            if isinstance(decl, tf.StructureTypeDeclaration):
                if decl.extends is not None:
                    raise DeclarationError(f"{path}: {decl.name} EXTENDS is not supported here")
                struct = _RawStruct(str(decl.name), pack)
                for el in decl.declarations:
                    spec = getattr(el.init, "spec", el.init)
                    value = getattr(el.init, "value", None)
                    for v in el.variables:
                        struct.members.append(_RawMember(
                            str(v.variable.name), _spell(str(spec)), _comment(lines, el.meta),
                            None if value is None else str(value),
                        ))  # fmt: skip
                raw.structs[struct.name] = struct
            elif isinstance(decl, tf.EnumeratedTypeDeclaration):
                spec = decl.init.spec
                values: dict[str, int] = {}
                comments: dict[str, str] = {}
                nxt = 0
                for ev in spec.values:
                    if ev.value is not None:
                        nxt = _int_literal(str(ev.value), f"{path}: {decl.name}.{ev.name}")
                    values[str(ev.name)] = nxt
                    comments[str(ev.name)] = _comment(lines, getattr(ev, "meta", None))
                    nxt += 1
                base = str(spec.type_name) if spec.type_name is not None else "INT"
                raw.enums[str(decl.name)] = PlcEnum(str(decl.name), base.upper(), values, comments)
            elif decl is not None:
                raise DeclarationError(
                    f"{path}: {getattr(decl, 'name', '?')} is a {type(decl).__name__}, "
                    "which this reader does not lay out (structs and enums only)"
                )


def _spell(type_name: str) -> str:
    """TwinCAT's spelling of a type: upper-case elementary names, ``ARRAY [a..b] OF T``."""
    t = " ".join(type_name.split())
    return t.upper() if t.upper() in ELEMENTARY_SIZES or t.upper().startswith("STRING") else t


def _int_literal(text: str, where: str) -> int:
    t = text.replace("_", "").strip()
    m = re.fullmatch(r"(-?)(?:(2|8|16)#)?([0-9A-Fa-f]+)", t)
    if not m:
        raise DeclarationError(f"{where}: {text!r} is not an integer literal")
    return int(m.group(1) + m.group(3), int(m.group(2) or 10))


# ---- layout ----------------------------------------------------------------------------------
def _lay_out(raw: _Raw) -> PlcTypeTable:
    """Offsets and sizes of the parsed structs, by the rules in the module docstring."""
    table = PlcTypeTable(enums=dict(raw.enums))
    known: dict[str, tuple[int, int]] = {}  # struct name -> (size, alignment)

    def size_align(t: str, owner: str, stack: tuple[str, ...]) -> tuple[int, int]:
        upper = t.upper()
        if upper in ELEMENTARY_SIZES:
            n = ELEMENTARY_SIZES[upper]
            return n, min(n, _NATURAL_PACK)
        if upper == "STRING":
            return _DEFAULT_STRING_LENGTH + 1, 1
        m = _STRING.match(upper)
        if m:
            return int(m.group(1)) + 1, 1
        m = _ARRAY.match(t)
        if m:
            count = 1
            for dim in m.group(1).split(","):
                lo, _, hi = dim.partition("..")
                count *= _int_literal(hi, owner) - _int_literal(lo, owner) + 1
            size, align = size_align(m.group(2), owner, stack)
            return size * max(count, 0), align
        if t in table.enums:
            return size_align(table.enums[t].base_type, owner, stack)
        if t in raw.structs:
            if t in stack:
                raise DeclarationError(f"{t} contains itself ({' -> '.join((*stack, t))})")
            if t not in known:
                lay_out_struct(t, (*stack, t))
            return known[t]
        raise DeclarationError(f"{owner}: cannot lay out type {t!r} (not declared in DUTs/)")

    def lay_out_struct(name: str, stack: tuple[str, ...]) -> None:
        decl = raw.structs[name]
        # pack_mode caps the alignment; 0 and 1 both mean byte packing
        pack = _NATURAL_PACK if decl.pack_mode is None else max(1, decl.pack_mode)
        offset, struct_align = 0, 1
        members = []
        for m in decl.members:
            size, align = size_align(m.type_name, f"{name}.{m.name}", stack)
            align = max(1, min(align, pack))
            offset = -(-offset // align) * align
            members.append(PlcMember(m.name, m.type_name, offset, size, m.comment, m.default))
            offset += size
            struct_align = max(struct_align, align)
        known[name] = (-(-offset // struct_align) * struct_align, struct_align)
        table.structs[name] = PlcStruct(name, known[name][0], tuple(members))

    for name in raw.structs:
        if name not in known:
            lay_out_struct(name, (name,))
    return table


__all__ = [
    "DEFAULT_PLC_DIR",
    "ELEMENTARY_SIZES",
    "DeclarationError",
    "find_project_dir",
    "global_type",
    "load_declarations",
    "plc_version",
    "unit_of",
]
