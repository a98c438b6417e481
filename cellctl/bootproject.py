"""The boot-project manifest: which files a boot folder holds, their checksums, and its version.

``scripts/build_boot.ps1`` (Windows, TwinCAT XAE) writes it next to the exported boot project;
the deploy on any OS reads and verifies it before anything is sent to a target. Both write the
same file, ``cellctl-boot.json`` at the root of the boot folder (UTF-8 JSON)::

    {
      "format": "cellctl-boot/1",
      "project": "CellPlc",
      "project_version": "0.1.0",          # GVL_Ads.sVersion of the plc/ sources built
      "files": [                            # every file of the folder but the manifest,
        {"path": "Plc/Port_851.app",        #   relative, "/"-separated (order not significant)
         "size": 123456, "sha256": "<64 hex digits>"}
      ]
    }

Other keys (``created_utc``, ``tool``) are informative and not verified. Reads only files: the
boot folder and the ``GVL_Ads.TcGVL`` of a ``plc/`` tree.
"""

from __future__ import annotations

import hashlib
import json
import os
import re
from dataclasses import dataclass
from datetime import UTC, datetime
from pathlib import Path, PurePosixPath
from typing import Any

from cellctl.errors import UserError

MANIFEST_NAME = "cellctl-boot.json"
FORMAT = "cellctl-boot/1"
_SHA256 = re.compile(r"^[0-9a-f]{64}$")
# sVersion : STRING(31) := '0.1.0';  (the declaration in GVL_Ads, comments allowed after it)
_VERSION_DECL = re.compile(
    r"^\s*sVersion\s*:\s*STRING(?:\s*[\(\[]\s*\d+\s*[\)\]])?\s*:=\s*'([^'$]*)'\s*;", re.M
)
_MAX_LISTED = 10  # mismatching files named in one error message


class BootProjectError(UserError):
    """A boot folder, its manifest or the plc/ version is not what a deploy needs."""


class VersionMismatchError(BootProjectError):
    """The boot folder was built from another version than the plc/ sources at hand."""


@dataclass(frozen=True, slots=True)
class FileEntry:
    path: str  # relative, "/"-separated
    size: int
    sha256: str


@dataclass(frozen=True, slots=True)
class Manifest:
    project: str
    project_version: str
    files: tuple[FileEntry, ...]

    def to_json(self, *, tool: str = "cellctl") -> str:
        doc = {
            "format": FORMAT,
            "project": self.project,
            "project_version": self.project_version,
            "created_utc": datetime.now(UTC).strftime("%Y-%m-%dT%H:%M:%SZ"),
            "tool": tool,
            "files": [{"path": f.path, "size": f.size, "sha256": f.sha256} for f in self.files],
        }
        return json.dumps(doc, indent=2) + "\n"


def plc_version(plc_dir: str | Path) -> str:
    """``GVL_Ads.sVersion``'s initial value, read from the one GVL_Ads.TcGVL under ``plc_dir``."""
    root = Path(plc_dir)
    found = sorted(p for p in root.rglob("*.TcGVL") if p.stem.lower() == "gvl_ads")
    if not found:
        raise BootProjectError(f"{root}: no GVL_Ads.TcGVL below it; pass the plc/ folder")
    if len(found) > 1:
        names = ", ".join(str(p) for p in found)
        raise BootProjectError(f"{root}: several GVL_Ads.TcGVL ({names}); pass one project")
    text = found[0].read_text(encoding="utf-8-sig")
    versions = _VERSION_DECL.findall(text)
    if len(versions) != 1:
        raise BootProjectError(
            f"{found[0]}: expected one declaration like  sVersion : STRING(31) := '1.2.3';  "
            f"found {len(versions)}"
        )
    version: str = versions[0].strip()
    if not version:
        raise BootProjectError(f"{found[0]}: GVL_Ads.sVersion is empty; give the project a version")
    return version


def _sha256(path: Path) -> str:
    h = hashlib.sha256()
    with path.open("rb") as f:
        for block in iter(lambda: f.read(1 << 20), b""):
            h.update(block)
    return h.hexdigest()


def _folder_files(boot_dir: Path) -> dict[str, Path]:
    files: dict[str, Path] = {}
    for dirpath, dirnames, filenames in os.walk(boot_dir):
        dirnames.sort()
        for name in filenames:
            full = Path(dirpath) / name
            rel = full.relative_to(boot_dir).as_posix()
            if rel != MANIFEST_NAME:
                files[rel] = full
    return files


def build_manifest(
    boot_dir: str | Path, project_version: str, project: str = "CellPlc"
) -> Manifest:
    """The manifest of the folder as it is now."""
    root = Path(boot_dir)
    if not root.is_dir():
        raise BootProjectError(f"{root}: not a folder (the exported boot project)")
    files = _folder_files(root)
    if not files:
        raise BootProjectError(f"{root}: the boot folder is empty; export the boot project first")
    entries = tuple(
        FileEntry(rel, files[rel].stat().st_size, _sha256(files[rel])) for rel in sorted(files)
    )
    return Manifest(project, project_version, entries)


def write_manifest(
    boot_dir: str | Path, project_version: str, project: str = "CellPlc", *, tool: str = "cellctl"
) -> Path:
    """Write ``cellctl-boot.json`` into ``boot_dir`` (atomically: never a half-written one)."""
    manifest = build_manifest(boot_dir, project_version, project)
    path = Path(boot_dir) / MANIFEST_NAME
    tmp = path.with_name(f".{MANIFEST_NAME}.{os.getpid()}.tmp")
    tmp.write_text(manifest.to_json(tool=tool), encoding="utf-8")
    tmp.replace(path)
    return path


def _entry(raw: Any, where: str) -> FileEntry:
    if not isinstance(raw, dict):
        raise BootProjectError(f"{where}: a file entry must be an object with path, size, sha256")
    path, size, digest = raw.get("path"), raw.get("size"), raw.get("sha256")
    if not isinstance(path, str) or not path:
        raise BootProjectError(f"{where}: a file entry without a path")
    pure = PurePosixPath(path)
    if "\\" in path or pure.is_absolute() or ".." in pure.parts or path != pure.as_posix():
        raise BootProjectError(f"{where}: {path!r} is not a relative '/'-separated path")
    if not isinstance(size, int) or isinstance(size, bool) or size < 0:
        raise BootProjectError(f"{where}: {path}: size must be a byte count, got {size!r}")
    if not isinstance(digest, str) or not _SHA256.match(digest):
        raise BootProjectError(f"{where}: {path}: sha256 must be 64 lower-case hex digits")
    return FileEntry(path, size, digest)


def read_manifest(boot_dir: str | Path) -> Manifest:
    """Parse and check the manifest of ``boot_dir`` (its form only; ``verify`` checks files)."""
    path = Path(boot_dir) / MANIFEST_NAME
    if not path.is_file():
        raise BootProjectError(
            f"{path}: no manifest; build the boot folder with scripts/build_boot.ps1"
        )
    try:
        doc = json.loads(path.read_text(encoding="utf-8-sig"))
    except (json.JSONDecodeError, UnicodeDecodeError) as exc:
        raise BootProjectError(f"{path}: not a JSON manifest: {exc}") from exc
    if not isinstance(doc, dict) or doc.get("format") != FORMAT:
        got = doc.get("format") if isinstance(doc, dict) else type(doc).__name__
        raise BootProjectError(f"{path}: format {got!r}, expected {FORMAT!r}")
    version, project, files = doc.get("project_version"), doc.get("project"), doc.get("files")
    if not isinstance(version, str) or not version.strip():
        raise BootProjectError(f"{path}: project_version missing or empty")
    if not isinstance(project, str) or not project:
        raise BootProjectError(f"{path}: project missing")
    if not isinstance(files, list) or not files:
        raise BootProjectError(f"{path}: files must be a non-empty list")
    entries = tuple(_entry(raw, str(path)) for raw in files)
    paths = [e.path for e in entries]
    if len(set(paths)) != len(paths):
        raise BootProjectError(f"{path}: a file is listed twice")
    return Manifest(project, version, entries)


def verify(boot_dir: str | Path, expected_version: str | None = None) -> Manifest:
    """The manifest, after checking that the folder holds exactly its files with their sizes and
    checksums, and (when given) that it was built from ``expected_version``. Raises
    ``BootProjectError`` naming every mismatch (the first few), ``VersionMismatchError`` for a
    version that differs (checked last: a deploy may allow it, never broken files)."""
    root = Path(boot_dir)
    manifest = read_manifest(root)
    present = _folder_files(root)
    problems: list[str] = []
    for entry in manifest.files:
        full = present.pop(entry.path, None)
        if full is None:
            problems.append(f"missing {entry.path}")
        elif full.stat().st_size != entry.size:
            problems.append(f"{entry.path}: {full.stat().st_size} bytes, manifest {entry.size}")
        elif _sha256(full) != entry.sha256:
            problems.append(f"{entry.path}: checksum differs from the manifest")
    problems += [f"not in the manifest: {rel}" for rel in sorted(present)]
    if problems:
        more = len(problems) - _MAX_LISTED
        shown = "; ".join(problems[:_MAX_LISTED]) + (f"; and {more} more" if more > 0 else "")
        raise BootProjectError(
            f"{root}: the boot folder does not match its manifest ({shown}); rebuild it"
        )
    if expected_version is not None and manifest.project_version != expected_version:
        raise VersionMismatchError(
            f"{root}: built from version {manifest.project_version!r}, but plc/ is at "
            f"{expected_version!r} (GVL_Ads.sVersion); rebuild, or allow the mismatch explicitly"
        )
    return manifest
