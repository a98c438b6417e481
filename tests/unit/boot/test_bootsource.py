"""What a deploy uploads: a verified boot folder or a PLC source tree, and what it refuses."""

from __future__ import annotations

import json
import shutil
from pathlib import Path

import pytest

from cellctl.bootproject import (
    MANIFEST_NAME,
    BootProjectError,
    VersionMismatchError,
    plc_version,
    write_manifest,
)
from cellctl.bootsource import load_source
from tests.conftest import REPO
from tests.unit.boot.test_bootproject import boot_folder

VERSION = plc_version(REPO / "plc")


def test_a_boot_folder_goes_with_its_manifest(tmp_path: Path) -> None:
    boot = boot_folder(tmp_path)
    write_manifest(boot, VERSION)
    source = load_source(boot, VERSION, allow_mismatch=False)
    assert source.kind == "boot" and source.version == VERSION
    assert sorted(source.files) == [
        "CurrentConfig.xml", "Plc/Port_851.app", "Plc/Port_851.crc", MANIFEST_NAME,
    ]  # fmt: skip
    assert source.files["Plc/Port_851.app"] == (boot / "Plc" / "Port_851.app").read_bytes()
    assert source.size_bytes == sum(p.stat().st_size for p in boot.rglob("*") if p.is_file())


def test_a_boot_folder_that_changed_after_its_build_is_refused(tmp_path: Path) -> None:
    boot = boot_folder(tmp_path)
    write_manifest(boot, VERSION)
    (boot / "Plc" / "Port_851.crc").write_bytes(b"\x09\x09\x09\x09")
    with pytest.raises(BootProjectError, match=r"Plc/Port_851\.crc: checksum differs"):
        load_source(boot, VERSION, allow_mismatch=True)  # never allowed, whatever the flag


def test_the_version_must_be_plcs_unless_allowed(tmp_path: Path) -> None:
    boot = boot_folder(tmp_path)
    write_manifest(boot, "7.7.7")
    with pytest.raises(VersionMismatchError, match="--allow-version-mismatch"):
        load_source(boot, VERSION, allow_mismatch=False)
    assert load_source(boot, VERSION, allow_mismatch=True).version == "7.7.7"


def test_a_source_tree_gets_a_manifest_of_its_files(tmp_path: Path) -> None:
    tree = tmp_path / "plc"
    shutil.copytree(REPO / "plc", tree)
    (tree / ".hidden").write_text("editor state\n")
    (tree / "CellCtl" / "_CompileInfo").mkdir()
    (tree / "CellCtl" / "_CompileInfo" / "x.compileinfo").write_text("xae output\n")
    source = load_source(tree, VERSION, allow_mismatch=False)
    assert source.kind == "sources" and source.manifest.project == "CellPlc"
    listed = {e.path for e in source.manifest.files}
    assert (
        "CellCtl/CellPlc/CellPlc.plcproj" in listed
        and "CellCtl/CellPlc/GVLs/GVL_Ads.TcGVL" in listed
    )
    assert ".hidden" not in listed and not any("_CompileInfo" in p for p in listed)
    assert set(source.files) == listed | {MANIFEST_NAME}
    manifest = json.loads(source.files[MANIFEST_NAME])
    assert manifest["project_version"] == VERSION and len(manifest["files"]) == len(listed)


def test_what_is_not_a_boot_project(tmp_path: Path) -> None:
    (tmp_path / "notes.txt").write_text("not a project\n")
    with pytest.raises(BootProjectError, match="not a folder"):
        load_source(tmp_path / "missing", VERSION, allow_mismatch=False)
    with pytest.raises(BootProjectError, match=r"neither a boot folder .* nor a PLC source tree"):
        load_source(tmp_path, VERSION, allow_mismatch=False)


def test_several_projects_are_refused(tmp_path: Path) -> None:
    for name in ("A", "B"):
        (tmp_path / name).mkdir()
        (tmp_path / name / f"{name}.plcproj").write_text("<Project/>\n")
    with pytest.raises(BootProjectError, match="several PLC projects"):
        load_source(tmp_path, VERSION, allow_mismatch=False)
