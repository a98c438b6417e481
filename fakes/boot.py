"""The soft target's boot folder: the PLC sources it loads at start and at every TwinCAT restart.

A CX5130 boots the project in ``C:\\TwinCAT\\3.1\\Boot``; deploy tools replace it through the ADS
file service and restart TwinCAT. The fake target does the same with Structured Text: its boot
folder is ``<files>/boot`` (the directory behind the file service's boot-project and boot-path
roots; ``serve --files DIR``, a temp dir per run by default), and what it boots is the one
``.plcproj`` in it, compiled by the soft PLC. ``cellctl deploy plc/`` uploads the ``plc/`` tree
there.

- At start, a boot folder without a ``.plcproj`` is seeded with the configured project's tree
  (the folder holding its ``.sln``, else the ``.plcproj``'s own folder), so the target's boot
  project is what it runs, as on a commissioned controller; a boot folder that holds one (a
  ``--files DIR`` kept from an earlier run) is booted instead of the configured project.
- On a restart the boot folder is loaded again. A project that does not load is refused: the
  old program keeps running, and the reason (file:line and what is wrong) is written to
  ``<files>/bootdata/softplc-load-error.txt`` (the boot-data root, path root 3, readable over
  ADS), which a successful load removes.
Touches only the boot folder and that report.
"""

from __future__ import annotations

import os
import shutil
from pathlib import Path

BOOT_SUBDIR = "boot"  # fakes.ads.files maps path roots 2 and 4 here
BOOTDATA_SUBDIR = "bootdata"  # path root 3
LOAD_ERROR_NAME = "softplc-load-error.txt"
_SKIPPED = {"__pycache__", "_Boot", "_CompileInfo"}
MAX_SEED_FILES = 5000  # a PLC project has tens to hundreds; more means the wrong folder


class BootFolderError(ValueError):
    """The boot folder holds no loadable project description (or several)."""


def boot_dir(files_root: Path) -> Path:
    return files_root / BOOT_SUBDIR


def load_error_path(files_root: Path) -> Path:
    return files_root / BOOTDATA_SUBDIR / LOAD_ERROR_NAME


def find_project(folder: Path) -> Path | None:
    """The one ``.plcproj`` below ``folder`` (None when there is none)."""
    if not folder.is_dir():
        return None
    found = sorted(p for p in folder.rglob("*.plcproj") if p.is_file())
    if len(found) > 1:
        names = ", ".join(str(p.relative_to(folder)) for p in found)
        raise BootFolderError(f"the boot folder {folder} holds several PLC projects ({names})")
    return found[0] if found else None


def boot_project(files_root: Path) -> Path:
    """The ``.plcproj`` a restart loads; BootFolderError says why there is none."""
    folder = boot_dir(files_root)
    project = find_project(folder)
    if project is None:
        raise BootFolderError(
            f"the boot folder {folder} holds no PLC project (.plcproj): the soft target boots "
            "Structured Text sources; deploy a plc/ tree, not a TwinCAT binary boot project"
        )
    return project


def project_tree(plcproj: Path) -> Path:
    """The folder a project is deployed as: the nearest one with a ``.sln`` up to XAE's
    solution / system (.tsproj) / PLC project nesting, else the ``.plcproj``'s own folder."""
    folder = plcproj.resolve().parent
    for candidate in [folder, *list(folder.parents)[:2]]:
        if any(candidate.glob("*.sln")):
            return candidate
    return folder


def seed(files_root: Path, plcproj: Path) -> Path:
    """Copy the configured project's tree into an empty boot folder; returns its ``.plcproj``."""
    tree = project_tree(plcproj)
    target = boot_dir(files_root)
    copies: list[tuple[Path, Path]] = []
    for dirpath, dirnames, filenames in os.walk(tree):
        dirnames[:] = sorted(d for d in dirnames if d not in _SKIPPED and not d.startswith("."))
        rel = Path(dirpath).relative_to(tree)
        copies += [(Path(dirpath) / n, target / rel / n) for n in filenames if n[0] != "."]
        if len(copies) > MAX_SEED_FILES:
            raise BootFolderError(f"{tree} holds more than {MAX_SEED_FILES} files: not a project")
    for source, dest in copies:
        dest.parent.mkdir(parents=True, exist_ok=True)
        shutil.copy2(source, dest)
    return target / plcproj.resolve().relative_to(tree)


def report_load(files_root: Path, error: str | None) -> None:
    """Write (or, after a good load, remove) the load-error report."""
    path = load_error_path(files_root)
    if error is None:
        path.unlink(missing_ok=True)
        return
    path.parent.mkdir(parents=True, exist_ok=True)
    tmp = path.with_name(f".{LOAD_ERROR_NAME}.tmp")
    tmp.write_text(error + "\n", encoding="utf-8")
    tmp.replace(path)
