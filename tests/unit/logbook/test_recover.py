"""Recovering a killed writer's file: every complete chunk kept, all but the last <= 0.25 s."""

from __future__ import annotations

import os
import signal
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
from mcap.reader import make_reader

from cellctl.errors import LogError
from cellctl.logbook import log_info, read_log, recover
from tests.conftest import REPO
from tests.unit.logbook.synth import two_passes


def _killed_writer(path: Path, seconds: float) -> float:
    """Run the writer in a subprocess, SIGKILL it once it has written; its last row's time."""
    proc = subprocess.Popen(
        [sys.executable, "-m", "tests.unit.logbook.killed_writer", str(path), str(seconds)],
        cwd=REPO, stdout=subprocess.PIPE, text=True,
    )  # fmt: skip
    try:
        assert proc.stdout is not None
        last_t_s = float(proc.stdout.readline())
        assert proc.stdout.readline().strip() == "ready"
    finally:
        os.kill(proc.pid, signal.SIGKILL)
        proc.wait(timeout=30)
    assert proc.returncode == -signal.SIGKILL
    return last_t_s


@pytest.fixture(scope="module")
def partial(tmp_path_factory: pytest.TempPathFactory) -> tuple[Path, float]:
    path = tmp_path_factory.mktemp("killed") / "pass.mcap"
    last = _killed_writer(path, 3.3)
    assert not path.exists()  # never renamed: the writer did not close
    return path.with_name("pass.mcap.partial"), last


def test_killed_writer_leaves_a_partial_that_info_reads(partial: tuple[Path, float]) -> None:
    path, _last = partial
    info = log_info(path)
    assert info["complete"] is False
    assert info["samples"] > 0
    with pytest.raises(LogError, match="log recover"):
        read_log(path)


def test_recover_keeps_all_but_the_last_quarter_second(
    partial: tuple[Path, float], tmp_path: Path
) -> None:
    path, last_t_s = partial
    out = tmp_path / "recovered.mcap"
    result = recover(path, out)
    log = read_log(out)
    assert log.complete
    expected = two_passes()
    expected = expected[expected["t_s"] < 3.3]
    n = log.samples.size
    assert np.array_equal(log.samples, expected[:n])  # a prefix, nothing altered
    assert float(log.samples["t_s"][-1]) >= last_t_s - 0.25
    assert result["samples"] == n and result["output"] == str(out)
    assert log.metadata["plc"] == {"version": "1.2.3"}
    with out.open("rb") as fh:  # a valid, indexed file for mcap's own reader
        reader = make_reader(fh, validate_crcs=True)
        assert sum(1 for _ in reader.iter_messages(topics=["/cell/samples"])) == n


def test_default_output_drops_the_partial_suffix(
    partial: tuple[Path, float], tmp_path: Path
) -> None:
    path, _ = partial
    copy = tmp_path / "x.mcap.partial"
    copy.write_bytes(path.read_bytes())
    result = recover(copy)
    assert result["output"] == str(tmp_path / "x.mcap")
    with pytest.raises(LogError, match="exists"):
        recover(copy)  # nothing is overwritten


def test_the_final_name_points_at_the_partial(partial: tuple[Path, float], tmp_path: Path) -> None:
    path, _ = partial
    (tmp_path / "run.mcap.partial").write_bytes(path.read_bytes())
    with pytest.raises(LogError, match=r"never closed.*log recover .*run\.mcap\.partial"):
        read_log(tmp_path / "run.mcap")
    result = recover(tmp_path / "run.mcap")
    assert result["output"] == str(tmp_path / "run.mcap")
    assert read_log(tmp_path / "run.mcap").complete


def test_a_file_torn_inside_a_chunk(pass_log: Path, tmp_path: Path) -> None:
    data = pass_log.read_bytes()
    torn = tmp_path / "torn.mcap"
    torn.write_bytes(data[: len(data) // 2])
    result = recover(torn, tmp_path / "fixed.mcap")
    full = read_log(pass_log).samples
    got = read_log(tmp_path / "fixed.mcap").samples
    assert 0 < got.size < full.size
    assert np.array_equal(got, full[: got.size])
    assert result["dropped_bytes"] > 0


def test_a_complete_file_needs_no_recovery(pass_log: Path, tmp_path: Path) -> None:
    with pytest.raises(LogError, match="complete"):
        recover(pass_log, tmp_path / "y.mcap")
    assert not (tmp_path / "y.mcap").exists()
