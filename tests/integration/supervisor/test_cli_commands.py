"""``cellctl`` status, requests and parameters over ADS against the simulated cell."""

from __future__ import annotations

import json
import re
import shutil
import socket
from pathlib import Path

import pytest

from tests.integration.supervisor.conftest import (
    REPO,
    Cell,
    ServedCell,
    cellctl,
    one_line_error,
    serve,
    status,
)

pytestmark = pytest.mark.slow


def test_status_reports_the_cell(cell: Cell) -> None:
    s = status(cell)
    assert s["state"] == "IDLE" and s["fault"] == "NONE"
    if isinstance(cell, ServedCell):
        assert s["z_m"] == pytest.approx(0.1, abs=1e-3)  # the scenario's start height, 100 mm
    assert s["cycle_count"] > 0
    text = cellctl("status", *cell.args)
    assert text.returncode == 0 and text.stdout.startswith("IDLE")


def test_requests_are_acknowledged_or_rejected_in_words(cell: Cell) -> None:
    arm = cellctl("arm", "--json", *cell.args)
    assert arm.returncode == 0, arm.stderr
    assert json.loads(arm.stdout) == {"request": "ARM", "accepted": True, "state": "ARMED"}
    again = cellctl("arm", *cell.args)
    assert again.returncode == 1
    assert "request ARM: WRONG_STATE: the request is not valid in the current state" in again.stderr
    assert cellctl("disarm", *cell.args).returncode == 0
    resume = cellctl("resume", "--json", *cell.args)
    assert resume.returncode == 1
    assert json.loads(resume.stdout)["reason"] == "WRONG_STATE"
    assert status(cell)["state"] == "IDLE"


def _param(cell: Cell, name: str, *, prepared: bool = False) -> object:
    out = cellctl("params", "show", "--json", *cell.args, *(["--prepared"] * prepared))
    assert out.returncode == 0, out.stderr
    return next(r["value"] for r in json.loads(out.stdout) if r["name"] == name)


def test_params_set_commits_and_a_bad_block_writes_nothing(cell: Cell) -> None:
    before = _param(cell, "fForceDesired")
    bad = cellctl("params", "set", "fForceDesired=120", *cell.args)
    assert bad.returncode == 2
    line = one_line_error(bad.stderr)
    assert "FORCE" in line and "fForceLimit = " in line and "nothing was written" in line
    assert _param(cell, "fForceDesired") == before
    assert _param(cell, "fForceDesired", prepared=True) == before  # not even stParams
    unknown = cellctl("params", "set", "fForceDesird=12", *cell.args)
    assert unknown.returncode == 2 and "fForceDesired" in one_line_error(unknown.stderr)
    ok = cellctl("params", "set", "fForceDesired=12N", "--json", *cell.args)
    assert ok.returncode == 0, ok.stderr
    assert json.loads(ok.stdout)["committed"] is True
    assert _param(cell, "fForceDesired") == 12.0
    back = cellctl("params", "set", f"fForceDesired={before}", *cell.args)
    assert back.returncode == 0, back.stderr


def test_params_load_and_diff_a_preset(cell: Cell) -> None:
    diff = cellctl("params", "diff", "e2a", "--json", *cell.args)
    assert diff.returncode == 0, diff.stderr
    changed = {c["name"]: c["to"] for c in json.loads(diff.stdout)}
    assert changed["eStrategy"] == "MODULATED_APPROACH"
    dry = cellctl("params", "load", "e2a", "--dry-run", *cell.args)
    assert dry.returncode == 0 and "nothing written" in dry.stdout
    assert _param(cell, "eStrategy") == "GUARDED"
    missing = cellctl("params", "load", "e9", *cell.args)
    assert missing.returncode == 2 and "available:" in one_line_error(missing.stderr)


def _free_port() -> int:
    with socket.socket() as sock:
        sock.bind(("127.0.0.1", 0))
        return int(sock.getsockname()[1])


def test_an_unreachable_target_is_one_clear_line() -> None:
    out = cellctl("status", "--ads", f"10.99.99.99.1.1@127.0.0.1:{_free_port()}")
    assert out.returncode == 2
    assert "check the host and TCP port" in one_line_error(out.stderr)
    bad = cellctl("status", "--ads", "not-an-address")
    assert bad.returncode == 2 and "NETID@HOST" in one_line_error(bad.stderr)
    unknown = cellctl("status", "--target", "cx9999")
    assert unknown.returncode == 2 and "no target 'cx9999'" in one_line_error(unknown.stderr)


def test_a_version_mismatch_is_refused_unless_allowed(tmp_path: Path) -> None:
    plc = tmp_path / "plc"
    shutil.copytree(REPO / "plc", plc)
    gvl = plc / "CellCtl" / "CellPlc" / "GVLs" / "GVL_Ads.TcGVL"
    text, n = re.subn(r"(sVersion : STRING\(31\) := ')[^']*'", r"\g<1>7.7.7'", gvl.read_text())
    assert n == 1
    gvl.write_text(text)
    other = serve("--project", str(plc / "CellCtl" / "CellPlc" / "CellPlc.plcproj"))
    try:
        out = cellctl("status", "--ads", other.ads)
        assert out.returncode == 2
        line = one_line_error(out.stderr)
        assert "'7.7.7'" in line and "--allow-version-mismatch" in line
        allowed = cellctl("status", "--json", "--allow-version-mismatch", "--ads", other.ads)
        assert allowed.returncode == 0, allowed.stderr
        # a bare PLC, no plant: the E-stop chain reads open, so it answers from FAULT
        assert json.loads(allowed.stdout)["state"] in ("IDLE", "FAULT")
    finally:
        other.stop()
