"""Replay on synthetic passes whose metrics are known by construction (see synth.py)."""

from __future__ import annotations

import csv
from pathlib import Path

import numpy as np
import pytest

from cellctl import replay
from cellctl.errors import LogError
from cellctl.logbook import read_log
from tests.unit.logbook.conftest import write_rows


def test_two_passes_with_their_metrics(pass_log: Path) -> None:
    p1, p2 = replay.passes(read_log(pass_log))
    r1, r2 = p1.row(), p2.row()
    assert r1["contact_time_s"] == pytest.approx(0.5)
    assert r1["peak_force_n"] == 20.0
    assert r1["settle_after_contact_s"] == pytest.approx(0.11)
    assert r1["liftoffs"] == 1  # the 10 ms lift-off, not the 3 ms dip nor the retract
    assert r1["sustained_oscillation"] is False
    assert (r1["start_t_s"], r1["duration_s"], r1["samples"]) == (0.5, 3.999, 4000)
    assert r1["lost_samples"] == 0 and r1["end_state"] == "ARMED"
    assert r1["force_desired_n"] == 10.0
    assert r2["start_t_s"] == 5.5 and r2["lost_samples"] == 5 and r2["samples"] == 3995
    assert r2["sustained_oscillation"] is True
    keys = {"contact_time_s", "peak_force_n", "settle_after_contact_s", "liftoffs",
            "sustained_oscillation"}  # fmt: skip
    assert keys <= r1.keys()


def test_without_f_d_there_is_no_settle_time_unless_given(tmp_path: Path, rows: np.ndarray) -> None:
    log = read_log(write_rows(tmp_path / "nofd.mcap", rows[:5000], plc={"version": "1"}))
    (p,) = replay.passes(log)
    assert p.metrics.settle_after_contact_s is None and p.metrics.peak_force_n == 20.0
    (q,) = replay.passes(log, force_n=10.0)
    assert q.metrics.settle_after_contact_s == pytest.approx(0.11)


def test_csv_export_has_every_sample_with_state_and_pass(pass_log: Path, tmp_path: Path) -> None:
    log = read_log(pass_log)
    out = replay.write_csv(log, tmp_path / "out" / "s.csv")
    with out.open() as fh:
        table = list(csv.DictReader(fh))
    assert len(table) == log.samples.size
    assert table[0]["state_name"] == "ARMED" and table[0]["pass"] == "0"
    assert table[600]["state_name"] == "APPROACH" and table[600]["pass"] == "1"
    assert float(table[1600]["fn"]) == log.samples["fn"][1600]


def test_figure_is_written(pass_log: Path, tmp_path: Path) -> None:
    log = read_log(pass_log)
    one = replay.plot_passes(log, replay.passes(log)[:1], tmp_path / "one.png", "t")
    both = replay.plot_passes(log, replay.passes(log), tmp_path / "both.png", "t")
    for path in (one, both):
        assert path.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"


def test_a_log_without_state_names_cannot_be_split(pass_log: Path) -> None:
    log = read_log(pass_log)
    log.state_names.clear()
    with pytest.raises(LogError, match="names no states"):
        replay.passes(log)
