"""``cellctl sensor`` as a subprocess against ``python -m fakes.netft`` in another subprocess."""

from __future__ import annotations

import json
import re
import signal
import subprocess
import sys
import time
from collections.abc import Iterator
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import pytest
from mcap.reader import make_reader
from mcap_protobuf.decoder import DecoderFactory

PORTS = re.compile(r"^netft rdt (127\.0\.0\.1):(\d+) http 127\.0\.0\.1:(\d+)$")
START_TIMEOUT_S = 30.0
RUN_TIMEOUT_S = 60.0
SUMMARY = re.compile(
    r"^(\d+) records, ([\d.]+) Hz, mean Fx (-?[\d.]+) Fy (-?[\d.]+) Fz (-?[\d.]+) N, (\d+) lost"
)


@dataclass
class Fake:
    proc: subprocess.Popen[str]
    host: str
    rdt_port: int
    http_port: int

    def args(self) -> list[str]:
        return [
            "--host",
            self.host,
            "--rdt-port",
            str(self.rdt_port),
            "--http-port",
            str(self.http_port),
        ]


@pytest.fixture
def fake(request: pytest.FixtureRequest) -> Iterator[Fake]:
    extra: list[str] = getattr(request, "param", [])
    source = [] if "--plant" in extra else ["--load", "1.5", "-2", "-9.81"]
    proc = subprocess.Popen(
        [sys.executable, "-m", "fakes.netft", *source, *extra],
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
    )
    try:
        assert proc.stdout is not None
        line = proc.stdout.readline().strip()  # the fake prints its ports once it serves
        m = PORTS.match(line)
        assert m, f"unexpected first line from the fake: {line!r}"
        yield Fake(proc, m.group(1), int(m.group(2)), int(m.group(3)))
    finally:
        proc.terminate()
        proc.wait(timeout=START_TIMEOUT_S)


def cellctl(*args: str) -> subprocess.CompletedProcess[str]:
    return subprocess.run(
        [sys.executable, "-m", "cellctl", *args],
        capture_output=True,
        text=True,
        timeout=RUN_TIMEOUT_S,
        check=False,
    )


@pytest.mark.parametrize(
    "fake", [["--drop", "3,7,8", "--duplicate", "5", "--reorder", "11"]], indirect=True
)
def test_stream_summary_counts_the_injected_loss(fake: Fake) -> None:
    run = cellctl("sensor", "stream", *fake.args(), "--seconds", "1")
    assert run.returncode == 0, run.stderr
    m = SUMMARY.match(run.stdout.strip())
    assert m, run.stdout
    assert int(m.group(6)) == 3
    assert "1 reordered, 1 duplicates" in run.stdout
    assert [float(m.group(i)) for i in (3, 4, 5)] == pytest.approx([1.5, -2.0, -9.81], abs=1e-3)
    assert int(m.group(1)) > 10


@pytest.mark.parametrize("fake", [["--drop", "0,5"]], indirect=True)
def test_stream_json_in_buffered_mode(fake: Fake) -> None:
    run = cellctl("sensor", "stream", *fake.args(), "--seconds", "1.5", "--buffered", "--json")
    assert run.returncode == 0, run.stderr
    out = json.loads(run.stdout)
    assert out["records"] % 40 == 0  # whole datagrams of 40 records
    assert out["records"] >= 6 * 40  # 0.24 s of the 1.5 s stream (a generous bound)
    assert out["mean_force_n"] == pytest.approx([1.5, -2.0, -9.81], abs=1e-3)
    # datagram 0 was dropped before anything arrived: only datagram 5 is a visible gap
    assert out["lost"] == 40
    assert out["status"] == {"healthy": out["records"]}


def test_info_reads_the_calibration_and_one_reading(fake: Fake) -> None:
    run = cellctl("sensor", "info", *fake.args(), "--json")
    assert run.returncode == 0, run.stderr
    out = json.loads(run.stdout)
    assert out["counts_per_force"] == 1e6 and out["force_unit"] == "N"
    assert out["force_n"] == pytest.approx([1.5, -2.0, -9.81], abs=1e-6)
    assert out["status"] == "healthy"


def test_bias_leaves_no_residual(fake: Fake) -> None:
    run = cellctl("sensor", "bias", *fake.args())
    assert run.returncode == 0, run.stderr
    assert re.match(
        r"^bias set; residual mean over \d+ records: Fx 0\.000 Fy 0\.000 Fz 0\.000 N$",
        run.stdout.strip(),
    )


@pytest.mark.parametrize("fake", [["--saturate"]], indirect=True)
def test_saturation_fails_the_stream(fake: Fake) -> None:
    run = cellctl("sensor", "stream", *fake.args(), "--seconds", "0.2")
    assert run.returncode == 1
    assert "error status, first record" in run.stdout and "saturation" in run.stdout


def test_a_wrong_port_is_one_line_and_exit_2(fake: Fake) -> None:
    run = cellctl(
        "sensor", "info", "--host", fake.host, "--rdt-port", str(fake.rdt_port), "--http-port", "1"
    )
    assert run.returncode == 2
    assert run.stderr.strip().count("\n") == 0 and "Traceback" not in run.stderr
    assert "netftapi2.xml" in run.stderr and "Connection refused" in run.stderr
    bad = cellctl("sensor", "stream", "--host", "127.0.0.1", "--seconds", "-1")
    assert bad.returncode == 2 and "must be > 0" in bad.stderr


@pytest.mark.parametrize(
    "fake", [["--plant", "--tool-mass-kg", "2", "--contact-n", "0", "5", "40"]], indirect=True
)
def test_stream_from_the_plant_sensor_model(fake: Fake) -> None:
    run = cellctl("sensor", "stream", *fake.args(), "--seconds", "0.5", "--json")
    assert run.returncode == 0, run.stderr
    out = json.loads(run.stdout)
    assert out["records"] > 200 and out["lost"] == 0  # ~500 at 1 kHz; a generous bound
    # 0.15 N of seeded white noise per axis: the mean of > 200 records is within 0.05 N
    expected = [0.0, 5.0, 40.0 - 2.0 * 9.80665]
    assert out["mean_force_n"] == pytest.approx(expected, abs=0.05)


def test_ctrl_c_ends_the_stream_with_a_stop_request() -> None:
    from fakes.netft import FixedLoad, NetFtBox, NetFtServer

    box = NetFtBox(FixedLoad((0.0, 0.0, 1.0)), rdt_rate_hz=1000.0)
    with NetFtServer(box) as server:
        host, rdt = server.rdt_address
        args = ["--host", host, "--rdt-port", str(rdt), "--http-port", str(server.http_address[1])]
        proc = subprocess.Popen(
            [sys.executable, "-m", "cellctl", "sensor", "stream", *args, "--seconds", "60"],
            stdout=subprocess.PIPE,
            stderr=subprocess.PIPE,
            text=True,
        )
        try:
            deadline = time.monotonic() + START_TIMEOUT_S
            while not box.stream.active and time.monotonic() < deadline:
                time.sleep(0.01)
            assert box.stream.active, "cellctl never started the stream"
            proc.send_signal(signal.SIGINT)
            _out, err = proc.communicate(timeout=RUN_TIMEOUT_S)
        finally:
            if proc.poll() is None:
                proc.kill()
                proc.wait()
        assert proc.returncode == 130 and "interrupted" in err
        deadline = time.monotonic() + 5.0
        while box.stream.active and time.monotonic() < deadline:
            time.sleep(0.01)
        assert box.requests[-1] == (0, 0) and not box.stream.active  # stop, then silence


@pytest.mark.parametrize("fake", [["--drop", "3,7,8", "--reorder", "11"]], indirect=True)
def test_stream_log_holds_every_record_for_the_log_tools_and_mcap(
    fake: Fake, tmp_path: Path
) -> None:
    log = tmp_path / "sensor.mcap"
    run = cellctl("sensor", "stream", *fake.args(), "--seconds", "0.5", "--log", str(log), "--json")
    assert run.returncode == 0, run.stderr
    out = json.loads(run.stdout)
    assert out["lost"] == 3 and out["log"] == str(log)
    info = cellctl("log", "info", str(log), "--json")
    assert info.returncode == 0, info.stderr
    assert json.loads(info.stdout)["channels"]["/sensor/wrench"] == out["records"]
    replay = cellctl("replay", str(log), "--json")
    assert replay.returncode == 0, replay.stderr
    assert json.loads(replay.stdout)["wrench_records"] == out["records"]
    with log.open("rb") as fh:
        reader = make_reader(fh, decoder_factories=[DecoderFactory()], validate_crcs=True)
        decoded = [d for _s, _c, _m, d in reader.iter_decoded_messages(topics=["/sensor/wrench"])]
    assert len(decoded) == out["records"]
    assert np.mean([d.fz for d in decoded]) == pytest.approx(-9.81, abs=1e-3)
    seqs = sorted(d.rdt_sequence for d in decoded)
    assert seqs[-1] - seqs[0] + 1 - len(seqs) == 3  # the three dropped records are the gap
