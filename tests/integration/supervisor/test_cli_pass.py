"""``cellctl pass`` and ``record``: logs, lost samples, drops, Ctrl-C, a killed supervisor."""

from __future__ import annotations

import json
import signal
import time
from pathlib import Path
from typing import Any

import pytest

from cellctl.logbook import log_info, read_log
from drivers.ads_session import AdsSession, parse_address
from tests.integration.supervisor.conftest import (
    Cell,
    ServedCell,
    cellctl,
    serve,
    start_cellctl,
    status,
    wait_for_line,
    wait_for_state,
)

pytestmark = pytest.mark.slow
PASS_TIMEOUT_S = 90.0


def run_pass(cell: Cell, log: Path, *extra: str) -> dict[str, Any]:
    out = cellctl("pass", *cell.args, "--preset", cell.preset, "--log", str(log), "--json",
                  *extra, timeout=PASS_TIMEOUT_S)  # fmt: skip
    assert out.returncode == 0, out.stderr[-3000:]
    result: dict[str, Any] = json.loads(out.stdout)
    return result


def assert_every_sample(log: Path, result: dict[str, Any]) -> None:
    """The log holds every sample of the pass, cycle after cycle."""
    data = read_log(log)
    cycles = data.samples["cycle"].astype("int64")
    assert len(cycles) == result["samples"]
    assert (cycles[1:] - cycles[:-1] == 1).all()


def test_a_pass_in_real_time_loses_nothing_and_meets_the_targets(
    cell: Cell, tmp_path: Path
) -> None:
    log = tmp_path / "pass.mcap"
    r = run_pass(cell, log)
    # (a loaded machine may time a request out and reopen the link: that loses nothing either)
    assert (r["state"], r["fault"], r["lost"]) == ("IDLE", None, 0)
    if isinstance(cell, ServedCell):
        assert r["peak_force_n"] < 14.0  # the GUARDED target on the paper cell
        assert r["contact_time_s"] < 2.3
    assert r["liftoffs"] == 0
    assert_every_sample(log, r)
    info = log_info(log)
    assert info["complete"] is True
    assert not log.with_name(log.name + ".partial").exists()
    replay = cellctl("replay", str(log), "--json")
    assert replay.returncode == 0, replay.stderr
    (p,) = json.loads(replay.stdout)["passes"]
    assert p["peak_force_n"] == pytest.approx(r["peak_force_n"], abs=1e-3)
    assert p["contact_time_s"] == pytest.approx(r["contact_time_s"], abs=1e-3)


def test_a_pass_against_a_ten_times_faster_cell_accounts_for_every_sample(tmp_path: Path) -> None:
    # Whether the supervisor keeps up with 10 kHz depends on the machine's load: that figure is
    # benchmarks/bench_stream.py's. What must hold however loaded: the pass ends normally and
    # every cycle is either in the log or counted as lost.
    fast = serve("--speed", "10")
    try:
        log = tmp_path / "fast.mcap"
        # 0.5 s of PLC time is 50 ms here: give a loaded test machine the real-time margin
        r = run_pass(fast, log, "--set", "fHeartbeatTimeout=5")
        assert (r["state"], r["fault"]) == ("IDLE", None)
        cycles = read_log(log).samples["cycle"].astype("int64")
        assert len(cycles) == r["samples"] and (cycles[1:] > cycles[:-1]).all()
        assert int(cycles[-1] - cycles[0] + 1) == r["samples"] + r["lost"]
    finally:
        fast.stop()


def test_a_dropped_connection_mid_pass_is_reopened_and_accounted(
    cell: Cell, tmp_path: Path
) -> None:
    if not isinstance(cell, ServedCell):
        pytest.skip("injects a fault into the simulated cell's ADS server")
    log = tmp_path / "drop.mcap"
    proc = start_cellctl("pass", *cell.args, "--preset", cell.preset, "--log", str(log), "--json")
    wait_for_line(proc, r"state APPROACH -> CONTACT", 60)
    assert cell.inject("drop") >= 1  # connections closed, the supervisor's among them
    out, err = proc.communicate(timeout=PASS_TIMEOUT_S)
    assert proc.returncode == 0, err[-3000:]
    r = json.loads(out)
    assert r["state"] == "IDLE" and r["fault"] is None
    data = read_log(log)
    cycles = data.samples["cycle"].astype("int64")
    # every cycle is either in the log or counted as lost
    assert int(cycles[-1] - cycles[0] + 1) == r["samples"] + r["lost"]


def test_a_stalled_link_ends_the_pass_safely_with_the_gap_counted(tmp_path: Path) -> None:
    own = serve("--speed", "realtime")  # this test leaves the cell in FAULT
    try:
        log = tmp_path / "stall.mcap"
        proc = start_cellctl("pass", *own.args, "--preset", own.preset, "--log", str(log),
                             "--json", "--dwell", "20")  # fmt: skip  # in contact until it stalls
        wait_for_line(proc, r"state APPROACH -> CONTACT", 60)
        before = own.inject("stats")["service_cycles"]
        own.inject("delay", "2500")  # every answer 2.5 s late: the supervisor's requests time out
        # the stall lasts 3 s of PLC time (longer than the ring and the heartbeat timeout),
        # counted in the target's cycles, however slowly a loaded machine runs them
        while own.inject("stats")["service_cycles"] - before < 3000:
            pass  # each answer takes 2.5 s
        own.inject("delay", "0")
        out, err = proc.communicate(timeout=PASS_TIMEOUT_S)
        assert proc.returncode == 1, err[-3000:]
        r = json.loads(out) if out else {}
        assert r, err[-3000:]
        # no heartbeat for longer than its timeout: the PLC retracted by itself
        assert (r["state"], r["fault"]) == ("FAULT", "HEARTBEAT_LOST")
        assert r["lost"] > 0  # the ring (2.048 s) overran while the link stalled
        data = read_log(log)
        cycles = data.samples["cycle"].astype("int64")
        assert int(cycles[-1] - cycles[0] + 1) == r["samples"] + r["lost"]
        assert any("samples lost" in e.message for e in data.events)
    finally:
        own.stop()


def test_ctrl_c_retracts_and_closes_the_log(cell: Cell, tmp_path: Path) -> None:
    log = tmp_path / "ctrlc.mcap"
    proc = start_cellctl("pass", *cell.args, "--preset", cell.preset, "--log", str(log), "--json",
                         "--dwell", "20")  # fmt: skip  # in contact until the signal, however late
    wait_for_line(proc, r"state APPROACH -> CONTACT", 60)
    proc.send_signal(signal.SIGINT)
    out, err = proc.communicate(timeout=PASS_TIMEOUT_S)
    assert proc.returncode == 130, err[-3000:]
    r = json.loads(out)
    assert r["interrupted"] is True and r["state"] == "IDLE" and r["fault"] is None
    assert log_info(log)["complete"] is True
    events = [e.message for e in read_log(log).events]
    assert any("interrupted: RETRACT requested" in m for m in events)
    assert status(cell)["z_m"] > 0.04  # back at the retract height (50 mm above the surface)


def test_a_killed_supervisor_leaves_a_safe_cell_and_a_recoverable_log(
    tmp_path: Path,
) -> None:
    own = serve("--speed", "realtime")  # this test leaves the cell in FAULT
    try:
        log = tmp_path / "killed.mcap"
        partial = log.with_name(log.name + ".partial")
        proc = start_cellctl("pass", *own.args, "--preset", own.preset, "--log", str(log))
        wait_for_line(proc, r"state APPROACH -> CONTACT", 60)
        time.sleep(0.6)
        with AdsSession(parse_address(own.ads)) as plc:
            proc.kill()
            killed_at_s = float(plc.read("GVL_Ads.stStatus.fTime"))  # PLC time of the kill
        proc.wait()
        # the PLC notices the stalled heartbeat and retracts by itself
        s = wait_for_state(own, ("FAULT",), 30)
        assert (s["state"], s["fault"]) == ("FAULT", "HEARTBEAT_LOST")
        assert s["z_m"] > 0.04
        assert partial.exists() and not log.exists()
        out = cellctl("log", "recover", str(partial), "-o", str(log))
        assert out.returncode == 0, out.stderr
        data = read_log(log)
        assert len(data.samples) > 500
        last = float(data.samples["t_s"][-1])
        # all but the last <= 0.25 s chunk (and the read that was in flight) survive
        assert killed_at_s - last < 0.25 + 0.5
    finally:
        own.stop()


def test_record_logs_the_stream_without_a_pass(cell: Cell, tmp_path: Path) -> None:
    log = tmp_path / "rec.mcap"
    out = cellctl("record", "--seconds", "1.5", "--log", str(log), "--json", *cell.args)
    assert out.returncode == 0, out.stderr
    r = json.loads(out.stdout)
    assert r["lost"] == 0 and r["samples"] >= 1000
    assert len(read_log(log).samples) == r["samples"]
