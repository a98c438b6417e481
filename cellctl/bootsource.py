"""What a deploy uploads: a verified boot folder, or a PLC source tree for the soft target.

- A boot folder exported by ``scripts/build_boot.ps1`` carries its manifest
  (``cellctl-boot.json``, ``cellctl.bootproject``): it is verified file by file before anything is
  sent, and uploaded with its manifest.
- A ``plc/`` source tree (a folder with one ``.plcproj`` below it and no manifest) is what the
  soft target boots: its files (but hidden ones, ``__pycache__`` and XAE's ``_Boot`` and
  ``_CompileInfo`` output) are uploaded with a manifest made here, its version read from its
  own ``GVL_Ads``.
Either way the version must equal that of this installation's ``plc/`` unless the mismatch is
allowed. Reads only the folder it is given.
"""

from __future__ import annotations

import hashlib
import os
from dataclasses import dataclass
from pathlib import Path

import structlog

from cellctl.bootproject import (
    MANIFEST_NAME,
    BootProjectError,
    FileEntry,
    Manifest,
    VersionMismatchError,
    plc_version,
    verify,
)

log = structlog.get_logger(__name__)

SKIPPED_DIRS = frozenset({"__pycache__", "_Boot", "_CompileInfo"})
TEMP_SUFFIX = ".cellctl-new"  # uploads land under this suffix first, then are renamed
MAX_BOOT_BYTES = 512 * 1024 * 1024  # a boot project is megabytes; this catches a wrong folder


@dataclass(frozen=True)
class BootSource:
    """A boot project ready to upload: its manifest and the bytes of every file, the manifest
    file included (``files`` maps "/"-separated relative paths to contents)."""

    root: Path
    kind: str  # "boot" (a TwinCAT boot folder) or "sources" (a PLC source tree)
    manifest: Manifest
    files: dict[str, bytes]

    @property
    def version(self) -> str:
        return self.manifest.project_version

    @property
    def size_bytes(self) -> int:
        return sum(len(data) for data in self.files.values())


def _source_files(root: Path) -> dict[str, Path]:
    files: dict[str, Path] = {}
    for dirpath, dirnames, filenames in os.walk(root):
        dirnames[:] = sorted(d for d in dirnames if d not in SKIPPED_DIRS and d[0] != ".")
        for name in sorted(filenames):
            if name.startswith(".") or name == MANIFEST_NAME or name.endswith(TEMP_SUFFIX):
                continue
            full = Path(dirpath) / name
            files[full.relative_to(root).as_posix()] = full
    return files


def _check_version(root: Path, version: str, expected: str, allow_mismatch: bool) -> None:
    if version == expected:
        return
    if not allow_mismatch:
        raise VersionMismatchError(
            f"{root}: built from version {version!r}, but plc/ is at {expected!r} "
            "(GVL_Ads.sVersion); rebuild it, or pass --allow-version-mismatch"
        )
    log.warning("deploying another version than plc/", version=version, plc=expected)


def _bounded(root: Path, total: int) -> None:
    if total > MAX_BOOT_BYTES:
        raise BootProjectError(
            f"{root}: {total} bytes, more than a boot project's {MAX_BOOT_BYTES}; "
            "is this the right folder?"
        )


def load_source(path: str | Path, expected_version: str, *, allow_mismatch: bool) -> BootSource:
    """The boot folder or source tree at ``path``, checked (raises ``BootProjectError``)."""
    root = Path(path)
    if not root.is_dir():
        raise BootProjectError(f"{root}: not a folder; pass a boot folder or a plc/ tree")
    if (root / MANIFEST_NAME).is_file():
        manifest = verify(root)  # files against the manifest; the version is checked next
        _check_version(root, manifest.project_version, expected_version, allow_mismatch)
        _bounded(root, sum(e.size for e in manifest.files))
        files = {e.path: (root / e.path).read_bytes() for e in manifest.files}
        files[MANIFEST_NAME] = (root / MANIFEST_NAME).read_bytes()
        return BootSource(root, "boot", manifest, files)
    projects = sorted(root.rglob("*.plcproj"))
    if not projects:
        raise BootProjectError(
            f"{root}: neither a boot folder (no {MANIFEST_NAME}: build one with "
            "scripts/build_boot.ps1) nor a PLC source tree (no .plcproj below it)"
        )
    if len(projects) > 1:
        names = ", ".join(str(p.relative_to(root)) for p in projects)
        raise BootProjectError(f"{root}: several PLC projects ({names}); pass one project's tree")
    version = plc_version(root)
    _check_version(root, version, expected_version, allow_mismatch)
    paths = _source_files(root)
    _bounded(root, sum(p.stat().st_size for p in paths.values()))
    files = {rel: full.read_bytes() for rel, full in paths.items()}
    entries = tuple(
        FileEntry(rel, len(data), hashlib.sha256(data).hexdigest()) for rel, data in files.items()
    )
    manifest = Manifest(projects[0].stem, version, entries)
    files[MANIFEST_NAME] = manifest.to_json(tool="cellctl deploy").encode("utf-8")
    return BootSource(root, "sources", manifest, files)
