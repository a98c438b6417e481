"""``cellctl deploy`` against ``python -m fakes serve`` over TCP: success, refusals, rollback.

The served cell keeps its files under a test's folder, so the boot folder it boots is visible
here; every check of what runs goes through ADS (pyads, a client nobody here wrote).
"""

from __future__ import annotations

import hashlib
import json
import re
import shutil
from collections.abc import Iterator
from pathlib import Path

import pyads
import pytest

from cellctl.bootproject import plc_version, write_manifest
from cellctl.contract import CellClient
from drivers.ads_session import AdsSession, parse_address
from fakes.ads.control import ControlClient
from tests.integration.supervisor.conftest import REPO, ServedCell, cellctl, one_line_error, serve
from tests.unit.boot.test_bootproject import boot_folder

pytestmark = pytest.mark.slow

PLC = REPO / "plc"
VERSION = plc_version(PLC)
GVL_ADS = Path("CellCtl/CellPlc/GVLs/GVL_Ads.TcGVL")
DEPLOY_TIMEOUT_S = 180.0
MANIFEST = "cellctl-boot.json"


def tree(folder: Path) -> dict[str, str]:
    """Relative path -> sha256 of every file below ``folder``."""
    return {
        p.relative_to(folder).as_posix(): hashlib.sha256(p.read_bytes()).hexdigest()
        for p in sorted(folder.rglob("*"))
        if p.is_file()
    }


def sources(folder: Path) -> dict[str, str]:
    return {k: v for k, v in tree(folder).items() if k != MANIFEST}


def copy_plc(dest: Path, version: str | None = None) -> Path:
    shutil.copytree(PLC, dest)
    if version is not None:
        gvl = dest / GVL_ADS
        text = gvl.read_text(encoding="utf-8")
        gvl.write_text(text.replace(f":= '{VERSION}';", f":= '{version}';"), encoding="utf-8")
        assert plc_version(dest) == version
    return dest


def deploy(cell: ServedCell, folder: Path, rollback: Path, *extra: str) -> tuple[int, str, str]:
    out = cellctl("deploy", str(folder), *cell.args, "--rollback-dir", str(rollback), *extra,
                  timeout=DEPLOY_TIMEOUT_S)  # fmt: skip
    return out.returncode, out.stdout, out.stderr


def running(cell: ServedCell) -> tuple[int, str]:
    """(ADS state of port 851, GVL_Ads.sVersion), read with pyads."""
    plc = pyads.Connection(cell.net_id, 851, f"{cell.host}:{cell.port}")
    plc.open()
    try:
        state = plc.read_state()[0]
        version = plc.read_by_name("GVL_Ads.sVersion", pyads.PLCTYPE_STRING)
        return state, str(version)
    finally:
        plc.close()


@pytest.fixture(scope="module")
def files(tmp_path_factory: pytest.TempPathFactory) -> Path:
    return tmp_path_factory.mktemp("target-files")


@pytest.fixture(scope="module")
def cell(files: Path) -> Iterator[ServedCell]:
    served = serve("--speed", "realtime", "--files", str(files), "--udp-port", "off")
    try:
        yield served
    finally:
        served.stop()


def test_the_served_target_boots_a_copy_of_its_project(cell: ServedCell, files: Path) -> None:
    assert sources(files / "boot") == tree(PLC)
    assert running(cell) == (5, VERSION)


def test_deploy_runs_the_new_version_and_keeps_the_old_one(
    cell: ServedCell, files: Path, tmp_path: Path
) -> None:
    before = tree(files / "boot")
    reloads = cell.inject("stats")["reloads"]
    new = copy_plc(tmp_path / "plc-next", "9.8.7")
    write_manifest(new, "9.8.7")  # a boot folder with its manifest, as build_boot.ps1 makes
    code, out, err = deploy(cell, new, tmp_path / "rb", "--allow-version-mismatch", "--json")
    assert code == 0, err
    result = json.loads(out)
    assert result["version"] == "9.8.7" and result["previous_version"] == VERSION
    assert running(cell) == (5, "9.8.7")
    assert cell.inject("stats")["reloads"] == reloads + 1
    assert tree(files / "boot") == tree(new)  # the manifest went along, nothing else is left
    kept = Path(result["rollback_dir"])
    assert kept.parent == tmp_path / "rb"
    assert sources(kept) == {k: v for k, v in before.items() if k != MANIFEST}
    assert json.loads((kept / MANIFEST).read_text())["project_version"] == VERSION
    # ... and plc/ itself (a source tree without a manifest) brings the version back
    code, out, err = deploy(cell, PLC, tmp_path / "rb")
    assert code == 0, err
    assert re.match(rf"deployed version {re.escape(VERSION)} to \S+ \(\d+ files", out)
    assert running(cell) == (5, VERSION)
    assert sources(files / "boot") == tree(PLC)


def test_a_version_other_than_plc_is_refused(cell: ServedCell, files: Path, tmp_path: Path) -> None:
    before, reloads = tree(files / "boot"), cell.inject("stats")["reloads"]
    code, _, err = deploy(cell, copy_plc(tmp_path / "plc-old", "0.0.1"), tmp_path / "rb")
    assert code == 2
    line = one_line_error(err)
    assert "'0.0.1'" in line and f"'{VERSION}'" in line and "--allow-version-mismatch" in line
    assert tree(files / "boot") == before and cell.inject("stats")["reloads"] == reloads
    assert not (tmp_path / "rb").exists()  # refused before the target was touched


def test_a_folder_that_does_not_match_its_manifest_is_refused(
    cell: ServedCell, files: Path, tmp_path: Path
) -> None:
    before = tree(files / "boot")
    folder = copy_plc(tmp_path / "boot")
    write_manifest(folder, VERSION)
    (folder / "README.md").write_text("changed after the build\n")
    code, _, err = deploy(cell, folder, tmp_path / "rb")
    assert code == 2
    assert "README.md: " in one_line_error(err) and "does not match its manifest" in err
    assert tree(files / "boot") == before


def test_a_write_that_fails_midway_leaves_the_boot_folder_as_it_was(
    cell: ServedCell, files: Path, tmp_path: Path
) -> None:
    before, reloads = tree(files / "boot"), cell.inject("stats")["reloads"]
    cell.inject("fail-write", "20")
    code, _, err = deploy(cell, PLC, tmp_path / "rb")
    assert code == 2
    line = one_line_error(err)
    assert "uploading failed: writing " in line and "ADS error 0x700" in line
    assert "the boot folder on the target is unchanged" in line
    assert tree(files / "boot") == before  # no temp file left, nothing replaced
    assert cell.inject("stats")["reloads"] == reloads and running(cell) == (5, VERSION)


def test_a_rename_that_fails_midway_is_rolled_back(
    cell: ServedCell, files: Path, tmp_path: Path
) -> None:
    before, reloads = tree(files / "boot"), cell.inject("stats")["reloads"]
    new = copy_plc(tmp_path / "plc-next", "9.8.8")
    (new / "README.md").write_text("the next release\n")  # among the first files replaced
    assert sources(new) != {k: v for k, v in before.items() if k != MANIFEST}
    cell.inject("fail-rename", "10")  # 10 files are replaced, then the disk fails
    code, _, err = deploy(cell, new, tmp_path / "rb", "--allow-version-mismatch")
    assert code == 2
    line = one_line_error(err)
    assert "replacing the boot folder failed: renaming " in line
    assert f"the previous boot project was put back (rollback copy {tmp_path / 'rb'}" in line
    assert tree(files / "boot") == before
    assert cell.inject("stats")["reloads"] == reloads and running(cell) == (5, VERSION)


def test_a_source_that_does_not_load_is_refused_and_the_old_program_runs_on(
    cell: ServedCell, files: Path, tmp_path: Path
) -> None:
    before, reloads = tree(files / "boot"), cell.inject("stats")["reloads"]
    broken = copy_plc(tmp_path / "plc-broken")
    main = broken / "CellCtl/CellPlc/POUs/MAIN.TcPOU"
    text = main.read_text(encoding="utf-8")
    main.write_text(text.replace("END_VAR", "END_VAR\n    nBroken := := 1;", 1), encoding="utf-8")
    cycles = cell.inject("state")["cycles"]
    code, _, err = deploy(cell, broken, tmp_path / "rb")
    assert code == 2
    line = one_line_error(err)
    assert re.search(r"the target refused the new program: MAIN\.TcPOU:\d+: syntax error", line)
    assert f"version {VERSION} runs on" in line
    stats = cell.inject("stats")
    assert stats["reloads"] == reloads and "MAIN.TcPOU" in stats["reload_error"]
    assert tree(files / "boot") == before
    assert running(cell) == (5, VERSION)
    assert cell.inject("state")["cycles"] > cycles  # the old program kept its cycles going


def test_a_twincat_binary_boot_project_is_refused_by_the_soft_target(
    cell: ServedCell, files: Path, tmp_path: Path
) -> None:
    before = tree(files / "boot")
    boot = boot_folder(tmp_path)  # CurrentConfig.xml, Plc/Port_851.app, ... as XAE exports them
    write_manifest(boot, VERSION)
    code, _, err = deploy(cell, boot, tmp_path / "rb")
    assert code == 2
    line = one_line_error(err)
    assert "holds no PLC project (.plcproj): the soft target boots Structured Text" in line
    assert f"version {VERSION} runs on" in line
    assert tree(files / "boot") == before and running(cell) == (5, VERSION)


def test_sources_are_not_sent_to_a_twincat_boot_folder(
    cell: ServedCell, files: Path, tmp_path: Path
) -> None:
    marker = files / "boot" / "CurrentConfig.xml"  # what every TwinCAT 3 boot folder holds
    marker.write_text("<TcSmProject/>\n")
    try:
        before = tree(files / "boot")
        code, _, err = deploy(cell, PLC, tmp_path / "rb")
        assert code == 2
        assert "boots a TwinCAT boot project (CurrentConfig.xml), not PLC sources" in (
            one_line_error(err)
        )
        assert tree(files / "boot") == before and not (tmp_path / "rb").exists()
    finally:
        marker.unlink()


@pytest.fixture
def stepped(tmp_path: Path) -> Iterator[ServedCell]:
    served = serve("--speed", "stepped", "--files", str(tmp_path / "files"), "--udp-port", "off")
    try:
        yield served
    finally:
        served.stop()


def test_deploy_is_refused_while_a_pass_runs(stepped: ServedCell, tmp_path: Path) -> None:
    boot = tmp_path / "files" / "boot"
    before = tree(boot)
    with ControlClient(stepped.host, stepped.port, stepped.net_id) as control, AdsSession(
        parse_address(stepped.ads), timeout_s=2.0
    ) as session:  # fmt: skip
        holder: list[CellClient] = []

        def step(_: float) -> None:  # the PLC advances only while the supervisor waits
            holder[0].beat()
            control.call("step", cycles=20)

        client = CellClient(session, session.types, wait=step, clock=lambda: 0.0)
        holder.append(client)
        client.request("ARM")
        client.wait_until(lambda: bool(session.read("GVL_Ads.stStatus.bReady")), 1.0, "ready")
        client.request("START_PASS")
        step(0.0)
        assert client.state() == "APPROACH"
    code, _, err = deploy(stepped, PLC, tmp_path / "rb")
    assert code == 2
    assert "is APPROACH (a pass runs: let it end first); nothing was changed" in one_line_error(err)
    assert tree(boot) == before and not (tmp_path / "rb").exists()


def test_deploy_plc_to_the_simulated_target_of_the_command(tmp_path: Path) -> None:
    code, out, err = deploy_sim(tmp_path)
    assert code == 0, err
    assert out.startswith(f"deployed version {VERSION} to sim (")
    assert "restarting TwinCAT (CONFIG, then RUN)" in err


def deploy_sim(tmp_path: Path) -> tuple[int, str, str]:
    out = cellctl("deploy", "plc", "--target", "sim", "--rollback-dir", str(tmp_path / "rb"),
                  timeout=DEPLOY_TIMEOUT_S)  # fmt: skip
    return out.returncode, out.stdout, out.stderr


def test_a_kept_boot_folder_is_booted_instead_of_the_configured_project(tmp_path: Path) -> None:
    copy_plc(tmp_path / "files" / "boot", "5.5.5")
    served = serve("--speed", "realtime", "--files", str(tmp_path / "files"), "--udp-port", "off")
    try:
        assert running(served) == (5, "5.5.5")
    finally:
        served.stop()


def test_help_says_what_deploy_does() -> None:
    out = cellctl("deploy", "--help")
    assert out.returncode == 0
    for text in ("BOOT_DIR", "--rollback-dir", "--allow-version-mismatch", "restores the previous"):
        assert text in out.stdout
