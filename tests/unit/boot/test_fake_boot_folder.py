"""The soft target's boot folder: seeded from the configured project, found, reported on."""

from __future__ import annotations

from pathlib import Path

import pytest

from fakes.boot import (
    BootFolderError,
    boot_project,
    find_project,
    load_error_path,
    project_tree,
    report_load,
    seed,
)
from tests.conftest import PLC_PROJECT, REPO


def test_the_plc_tree_is_the_solution_folder() -> None:
    assert project_tree(PLC_PROJECT) == REPO / "plc"


def test_seeding_copies_the_tree_the_target_then_boots(tmp_path: Path) -> None:
    project = seed(tmp_path, PLC_PROJECT)
    assert project == tmp_path / "boot" / "CellCtl" / "CellPlc" / "CellPlc.plcproj"
    assert boot_project(tmp_path) == project
    copied = sorted(p.relative_to(tmp_path / "boot") for p in (tmp_path / "boot").rglob("*.*"))
    original = sorted(p.relative_to(REPO / "plc") for p in (REPO / "plc").rglob("*.*"))
    assert copied == original
    assert (project.parent / "GVLs" / "GVL_Ads.TcGVL").read_bytes() == (
        PLC_PROJECT.parent / "GVLs" / "GVL_Ads.TcGVL"
    ).read_bytes()


def test_a_boot_folder_without_one_project_is_refused(tmp_path: Path) -> None:
    assert find_project(tmp_path / "boot") is None
    (tmp_path / "boot" / "Plc").mkdir(parents=True)
    (tmp_path / "boot" / "Plc" / "Port_851.app").write_bytes(b"\x00" * 16)
    with pytest.raises(BootFolderError, match="holds no PLC project"):
        boot_project(tmp_path)
    for name in ("A", "B"):
        (tmp_path / "boot" / f"{name}.plcproj").write_text("<Project/>\n")
    with pytest.raises(BootFolderError, match="several PLC projects"):
        boot_project(tmp_path)


def test_the_load_report_is_written_and_removed(tmp_path: Path) -> None:
    report_load(tmp_path, "MAIN.TcPOU:3: syntax error")
    assert load_error_path(tmp_path) == tmp_path / "bootdata" / "softplc-load-error.txt"
    assert load_error_path(tmp_path).read_text() == "MAIN.TcPOU:3: syntax error\n"
    report_load(tmp_path, None)
    assert not load_error_path(tmp_path).exists()
    report_load(tmp_path, None)  # nothing to remove: no error
