"""The boot-project manifest: written, read and verified; plc/'s version from GVL_Ads."""

from __future__ import annotations

import hashlib
import json
from pathlib import Path

import pytest

from cellctl.bootproject import (
    MANIFEST_NAME,
    BootProjectError,
    VersionMismatchError,
    build_manifest,
    plc_version,
    read_manifest,
    verify,
    write_manifest,
)
from tests.conftest import REPO

GVL = """<?xml version="1.0" encoding="utf-8"?>
<TcPlcObject Version="1.1.0.1" ProductVersion="3.1.4024.12">
  <GVL Name="GVL_Ads" Id="{f4665934-3e3c-4db7-a240-7e1b08576c2b}">
    <Declaration><![CDATA[{attribute 'qualified_only'}
VAR_GLOBAL
    nSampleCount : UDINT;
%s
END_VAR
]]></Declaration>
  </GVL>
</TcPlcObject>
"""


def boot_folder(root: Path) -> Path:
    """A boot folder shaped like TwinCAT's export (names as XAE writes them)."""
    boot = root / "Boot"
    (boot / "Plc").mkdir(parents=True)
    (boot / "CurrentConfig.xml").write_text("<TcSmProject/>\n")
    (boot / "Plc" / "Port_851.app").write_bytes(bytes(range(256)) * 40)
    (boot / "Plc" / "Port_851.crc").write_bytes(b"\x01\x02\x03\x04")
    return boot


def test_the_version_of_this_repositorys_plc() -> None:
    version = plc_version(REPO / "plc")
    gvl = (REPO / "plc/CellCtl/CellPlc/GVLs/GVL_Ads.TcGVL").read_text()
    assert f"sVersion : STRING(31) := '{version}';" in gvl


@pytest.mark.parametrize(
    ("decl", "message"),
    [
        ("    sVersion : STRING(31);", "expected one declaration"),
        ("    sVersion : STRING(31) := '';", "empty"),
        ("    sVersion : STRING := '1.0'; // ok\n    sVersion : STRING := '2.0';", "found 2"),
    ],
)
def test_bad_version_declarations(tmp_path: Path, decl: str, message: str) -> None:
    (tmp_path / "GVL_Ads.TcGVL").write_text(GVL % decl)
    with pytest.raises(BootProjectError, match=message):
        plc_version(tmp_path)


def test_version_needs_exactly_one_gvl_ads(tmp_path: Path) -> None:
    with pytest.raises(BootProjectError, match="no GVL_Ads"):
        plc_version(tmp_path)
    for sub in ("a", "b"):
        (tmp_path / sub).mkdir()
        (tmp_path / sub / "GVL_Ads.TcGVL").write_text(GVL % "    sVersion : STRING := '1';")
    with pytest.raises(BootProjectError, match="several"):
        plc_version(tmp_path)
    (tmp_path / "b" / "GVL_Ads.TcGVL").unlink()
    assert plc_version(tmp_path) == "1"


def test_write_read_verify_round_trip(tmp_path: Path) -> None:
    boot = boot_folder(tmp_path)
    path = write_manifest(boot, "0.1.0")
    assert path == boot / MANIFEST_NAME
    doc = json.loads(path.read_text())
    assert doc["format"] == "cellctl-boot/1" and doc["project_version"] == "0.1.0"
    assert [f["path"] for f in doc["files"]] == [
        "CurrentConfig.xml",
        "Plc/Port_851.app",
        "Plc/Port_851.crc",
    ]
    app = (boot / "Plc" / "Port_851.app").read_bytes()
    assert doc["files"][1] == {
        "path": "Plc/Port_851.app",
        "size": len(app),
        "sha256": hashlib.sha256(app).hexdigest(),
    }
    manifest = verify(boot, expected_version="0.1.0")
    assert manifest == read_manifest(boot) == build_manifest(boot, "0.1.0")
    assert not list(boot.glob(".*.tmp"))


def test_a_manifest_as_powershell_writes_it_is_read(tmp_path: Path) -> None:
    boot = boot_folder(tmp_path)
    files = [
        {
            "sha256": hashlib.sha256(p.read_bytes()).hexdigest(),
            "size": p.stat().st_size,
            "path": p.relative_to(boot).as_posix(),
        }
        for p in sorted(boot.rglob("*"))
        if p.is_file()
    ]
    doc = {
        "tool": "build_boot.ps1",
        "files": files,
        "project_version": "0.1.0",
        "format": "cellctl-boot/1",
        "project": "CellPlc",
        "created_utc": "2026-01-01T00:00:00Z",
    }
    text = json.dumps(doc, indent=4).replace("\n", "\r\n")
    (boot / MANIFEST_NAME).write_bytes(b"\xef\xbb\xbf" + text.encode())  # UTF-8 with a BOM
    assert verify(boot, "0.1.0").project_version == "0.1.0"


def test_every_mismatch_is_named(tmp_path: Path) -> None:
    boot = boot_folder(tmp_path)
    write_manifest(boot, "0.1.0")
    app = boot / "Plc" / "Port_851.app"
    data = bytearray(app.read_bytes())
    data[100] ^= 0xFF  # same size, other content
    app.write_bytes(bytes(data))
    (boot / "Plc" / "Port_851.crc").write_bytes(b"\x01")
    (boot / "CurrentConfig.xml").unlink()
    (boot / "stray.txt").write_text("left behind\n")
    with pytest.raises(BootProjectError) as info:
        verify(boot)
    text = str(info.value)
    assert "missing CurrentConfig.xml" in text
    assert "Plc/Port_851.app: checksum differs" in text
    assert "Plc/Port_851.crc: 1 bytes, manifest 4" in text
    assert "not in the manifest: stray.txt" in text
    assert not isinstance(info.value, VersionMismatchError)


def test_many_mismatches_are_summarised(tmp_path: Path) -> None:
    boot = boot_folder(tmp_path)
    write_manifest(boot, "1")
    for i in range(15):
        (boot / f"extra{i:02}.bin").write_bytes(b"x")
    with pytest.raises(BootProjectError, match="and 5 more"):
        verify(boot)


def test_version_mismatch_is_its_own_error(tmp_path: Path) -> None:
    boot = boot_folder(tmp_path)
    write_manifest(boot, "0.1.0")
    with pytest.raises(VersionMismatchError, match=r"'0\.1\.0'.*'0\.2\.0'"):
        verify(boot, expected_version="0.2.0")
    assert verify(boot).project_version == "0.1.0"  # no expectation: files only


def _manifest_with(boot: Path, **changes: object) -> None:
    write_manifest(boot, "0.1.0")
    doc = json.loads((boot / MANIFEST_NAME).read_text())
    doc.update(changes)
    (boot / MANIFEST_NAME).write_text(json.dumps(doc))


ENTRY = {"path": "CurrentConfig.xml", "size": 15, "sha256": "0" * 64}


@pytest.mark.parametrize(
    ("changes", "message"),
    [
        ({"format": "other/2"}, "format 'other/2'"),
        ({"project_version": ""}, "project_version"),
        ({"files": []}, "non-empty list"),
        ({"files": [dict(ENTRY, path="Plc\\Port_851.app")]}, "not a relative"),
        ({"files": [dict(ENTRY, path="../etc/passwd")]}, "not a relative"),
        ({"files": [dict(ENTRY, path="/abs")]}, "not a relative"),
        ({"files": [dict(ENTRY, size=-1)]}, "size"),
        ({"files": [dict(ENTRY, sha256="XYZ")]}, "sha256"),
        ({"files": [ENTRY, ENTRY]}, "listed twice"),
    ],
)
def test_malformed_manifests_are_refused(
    tmp_path: Path, changes: dict[str, object], message: str
) -> None:
    boot = boot_folder(tmp_path)
    _manifest_with(boot, **changes)
    with pytest.raises(BootProjectError, match=message):
        read_manifest(boot)


def test_missing_or_broken_manifest(tmp_path: Path) -> None:
    boot = boot_folder(tmp_path)
    with pytest.raises(BootProjectError, match="no manifest"):
        verify(boot)
    (boot / MANIFEST_NAME).write_text("{not json")
    with pytest.raises(BootProjectError, match="not a JSON manifest"):
        verify(boot)
    with pytest.raises(BootProjectError, match="not a folder"):
        build_manifest(tmp_path / "nowhere", "1")
    empty = tmp_path / "empty"
    empty.mkdir()
    with pytest.raises(BootProjectError, match="empty"):
        write_manifest(empty, "1")
