"""The log commands as a user runs them: ``cellctl replay``, ``log info``, ``log recover``,
``stiffness fit``, each in a subprocess; user errors end in one line on stderr and status 2."""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

import pytest

from tests.conftest import REPO
from tests.unit.logbook.conftest import write_rows
from tests.unit.logbook.synth import two_passes

TABLE1 = REPO / "tests" / "fixtures" / "stiffness" / "table1.csv"


def cellctl(*args: str | Path) -> subprocess.CompletedProcess[str]:
    return subprocess.run(
        [sys.executable, "-m", "cellctl", *map(str, args)],
        cwd=REPO, capture_output=True, text=True, timeout=120,
    )  # fmt: skip


@pytest.fixture(scope="module")
def log(tmp_path_factory: pytest.TempPathFactory) -> Path:
    return write_rows(tmp_path_factory.mktemp("cli") / "pass.mcap", two_passes())


def test_replay_json_plot_and_csv(log: Path, tmp_path: Path) -> None:
    png, out = tmp_path / "fig.png", tmp_path / "s.csv"
    r = cellctl("replay", log, "--json", "--plot", png, "--csv", out)
    assert r.returncode == 0, r.stderr
    result = json.loads(r.stdout)
    assert result["samples"] == 9995 and result["lost_samples"] == 5
    p1, p2 = result["passes"]
    assert p1["contact_time_s"] == 0.5 and p1["peak_force_n"] == 20.0
    assert p1["settle_after_contact_s"] == 0.11 and p1["liftoffs"] == 1
    assert p1["sustained_oscillation"] is False and p2["sustained_oscillation"] is True
    assert p2["lost_samples"] == 5
    assert png.read_bytes()[:4] == b"\x89PNG"
    assert len(out.read_text().splitlines()) == 9996


def test_replay_text(log: Path) -> None:
    r = cellctl("replay", log)
    assert r.returncode == 0, r.stderr
    assert "2 pass(es)" in r.stdout and "peak_force_n = 20.0" in r.stdout


def test_log_info(log: Path) -> None:
    r = cellctl("log", "info", log, "--json")
    assert r.returncode == 0, r.stderr
    info = json.loads(r.stdout)
    assert info["complete"] is True and info["gaps"] == [{"after_cycle": 7999, "missing": 5}]
    assert info["metadata"]["params"] == {"fForceDesired": "10.0"}
    text = cellctl("log", "info", log).stdout
    assert "complete" in text and "/cell/samples: 9995 messages" in text


def test_truncated_log_recover_and_replay(log: Path, tmp_path: Path) -> None:
    cut = tmp_path / "cut.mcap"
    data = log.read_bytes()
    cut.write_bytes(data[: len(data) * 2 // 3])
    r = cellctl("replay", cut)
    assert r.returncode == 2 and "log recover" in r.stderr
    assert len(r.stderr.strip().splitlines()) == 1 and "Traceback" not in r.stderr
    assert cellctl("replay", cut, "--recover").returncode == 0
    assert "PARTIAL" in cellctl("log", "info", cut).stdout
    fixed = tmp_path / "fixed.mcap"
    r = cellctl("log", "recover", cut, "-o", fixed)
    assert r.returncode == 0, r.stderr
    assert "recovered" in r.stdout
    assert json.loads(cellctl("log", "info", fixed, "--json").stdout)["complete"] is True


def test_stiffness_fit_on_table1() -> None:
    r = cellctl("stiffness", "fit", TABLE1)
    assert r.returncode == 0, r.stderr
    assert r.stdout.startswith("k_e = 19163 N/m ± 156 N/m")
    assert "knee at 3.20 mm" in r.stdout
    fit = json.loads(cellctl("stiffness", "fit", TABLE1, "--json").stdout)
    assert abs(fit["k_e_n_per_m"] - 19163) < 0.01 * 19163


@pytest.mark.parametrize(
    ("args", "match"),
    [
        (("replay", "missing.mcap"), "no such log"),
        (("replay", TABLE1), "not an MCAP file"),
        (("log", "info", "missing.mcap"), "no such log"),
        (("log", "recover", TABLE1), "not an MCAP file"),
        (("stiffness", "fit", "missing.csv"), "no such file"),
    ],
)
def test_user_errors_are_one_line_and_status_2(args: tuple[str | Path, ...], match: str) -> None:
    r = cellctl(*args)
    assert r.returncode == 2
    assert r.stderr.count("\n") == 1 and match in r.stderr and "Traceback" not in r.stderr


def test_bad_csv_header(tmp_path: Path) -> None:
    bad = tmp_path / "bad.csv"
    bad.write_text("depth,newton\n1,2\n")
    r = cellctl("stiffness", "fit", bad)
    assert r.returncode == 2 and "x_mm or penetration_m" in r.stderr


def test_recover_of_a_complete_log_is_refused(log: Path, tmp_path: Path) -> None:
    r = cellctl("log", "recover", log, "-o", tmp_path / "x.mcap")
    assert r.returncode == 2 and "needs no recovery" in r.stderr


@pytest.mark.slow
def test_a_simulated_pass_on_the_table1_knee_logged_replayed_and_fitted(tmp_path: Path) -> None:
    """The PLC program on the soft PLC, the fast cell with the Table I knee, F_d = 30 N: its
    samples logged, then replayed and fitted by the CLI like any contact log."""
    import numpy as np

    from cellctl.logbook import LogWriter
    from cellctl.metrics import contact_metrics
    from fakes.cell import Cell
    from scripts import cell_driver as cd

    scenario = {"name": "knee", "surface_offset_mm": 0.0, "start_height_mm": 100.0, "seed": 3,
                "knee": True, "stiffness_n_per_m": 19163.0}  # fmt: skip
    sim = {"plant": "fast-cell", "scenario": scenario, "plc_project": str(cd.PLC_PROJECT),
           "io_map": cd.IO_MAP}  # fmt: skip
    drv = cd.CellDriver(
        Cell.from_config(sim, base_dir=cd.CONFIG_DIR, runtime=cd.take_fresh_runtime())
    )
    params = {**cd.load_preset("guarded-fast-cell"), "fForceDesired": 30.0}
    drv.commit_params(params)
    drv.request("ARM")
    drv.wait_for(lambda: bool(drv.read("GVL_Ads.stStatus.bReady")), 3.0, "ready")
    drv.start_recording()
    drv.request("START_PASS")
    drv.run_for(4.0)
    rows = drv.samples()  # rows of SAMPLE_DTYPE, read from the PLC's ring by the stream
    # the state names as the PLC declares them (what the supervisor passes as state_names)
    names = {v: k for k, v in drv.types.enum("E_CellState").values.items()}
    path = tmp_path / "knee.mcap"
    meta = {"params": {k: str(v) for k, v in params.items()}, "plant": {"name": "fast-cell"}}
    with LogWriter(path, metadata=meta, state_names=names) as w:
        for i in range(0, rows.size, 50):
            w.write_samples(rows[i : i + 50], 1_800_000_000_000_000_000 + i * 1_000_000)

    fit = json.loads(cellctl("stiffness", "fit", path, "--json").stdout)
    assert abs(fit["k_e_n_per_m"] - 19163) < 0.01 * 19163
    assert fit["knee"]["kind"] == "in data"
    assert abs(fit["knee"]["x_m"] - 0.0032) < 0.0002  # the plant's knee depth
    assert abs(fit["knee"]["stiffness_below_n_per_m"] - 2500) < 250

    r = cellctl("replay", path, "--json")
    assert r.returncode == 0, r.stderr
    (p,) = json.loads(r.stdout)["passes"]
    approach = {v: k for k, v in names.items()}["APPROACH"]
    seg = rows[np.flatnonzero(rows["state"] == approach)[0] :]
    want = contact_metrics(seg["t_s"], seg["fn"], 30.0, start_s=float(seg["t_s"][0]))
    assert p["contact_time_s"] == round(want.contact_time_s or -1, 6)
    assert p["peak_force_n"] == round(want.peak_force_n or -1, 4)
    assert p["lost_samples"] == 0 and p["samples"] == seg.size


def test_replay_live_serves_the_log_to_a_foxglove_client(log: Path) -> None:
    """``cellctl replay --live``: waits for a subscriber, then plays the log at 5x; the client
    (``websockets``, nobody here wrote it) receives every sample of the log."""
    import re
    import struct

    from websockets.exceptions import ConnectionClosed
    from websockets.sync.client import connect

    proc = subprocess.Popen(
        [sys.executable, "-m", "cellctl", "replay", str(log), "--live", "--port", "0",
         "--wait", "60", "--speed", "5"],
        cwd=REPO, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True,
    )  # fmt: skip
    try:
        assert proc.stderr is not None
        url = None
        for _ in range(50):
            line = proc.stderr.readline()
            if m := re.search(r"url=(ws://127\.0\.0\.1:\d+)", line):
                url = m.group(1)
                break
        assert url is not None, "no live view URL on stderr"
        samples = 0
        with connect(url, subprotocols=["foxglove.sdk.v1"], open_timeout=30) as ws:
            channel = None
            while channel is None:
                msg = json.loads(ws.recv(timeout=30))
                if msg["op"] == "advertise":
                    channel = next(
                        (c for c in msg["channels"] if c["topic"] == "/cell/samples"), None
                    )
            subscription = {"id": 7, "channelId": channel["id"]}
            ws.send(json.dumps({"op": "subscribe", "subscriptions": [subscription]}))
            try:
                while samples < 9995:
                    data = ws.recv(timeout=30)
                    if isinstance(data, bytes) and data[0] == 0x01:
                        assert struct.unpack_from("<I", data, 1)[0] == 7
                        samples += 1
            except ConnectionClosed:  # the server closes when the replay ends
                pass
        assert proc.wait(timeout=120) == 0
        assert samples == 9995
    finally:
        if proc.poll() is None:
            proc.kill()
            proc.wait(timeout=30)
