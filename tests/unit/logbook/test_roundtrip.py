"""LogWriter -> read_log: every row, event and metadata back; chunks, times and derived channels."""

from __future__ import annotations

import time
from pathlib import Path

import numpy as np
import pytest
from mcap.reader import make_reader

from cellctl.logbook import LogWriter, Tee, log_info, read_log
from cellctl.samples import empty_samples
from tests.unit.logbook.conftest import RECEIVE_NS, write_rows
from tests.unit.logbook.synth import STATE_NAMES


def test_rows_come_back_bit_for_bit(pass_log: Path, rows: np.ndarray) -> None:
    log = read_log(pass_log)
    assert log.complete
    assert log.samples.dtype == rows.dtype
    assert np.array_equal(log.samples, rows)
    assert log.state_names == STATE_NAMES
    assert log.metadata["plc"] == {"version": "1.2.3"}
    assert log.metadata["params"]["fForceDesired"] == "10.0"


def test_events_and_diagnostics_keep_level_name_and_plc_time(
    pass_log: Path, rows: np.ndarray
) -> None:
    log = read_log(pass_log)
    assert [(e.level, e.message, e.name) for e in log.events] == [
        ("info", "pass start", "cellctl"),
        ("warning", "pass end", "supervisor"),
    ]
    assert log.events[0].t_s == pytest.approx(rows["t_s"][0], abs=1e-9)
    assert log.events[1].t_s == pytest.approx(rows["t_s"][-1], abs=1e-9)
    assert len(log.diagnostics) == len(range(0, rows.size, 37 * 27))
    assert log.diagnostics[0]["rate_hz"] == 1000.0
    assert log.diagnostics[0]["target"] == "sim"


def test_log_time_is_plc_time_anchored_once_and_publish_time_is_receive_time(
    pass_log: Path, rows: np.ndarray
) -> None:
    with pass_log.open("rb") as fh:
        reader = make_reader(fh)
        msgs = [
            (m.log_time, m.publish_time, m.sequence)
            for _s, _c, m in reader.iter_messages(topics=["/cell/samples"])
        ]
    log_ns = np.array([m[0] for m in msgs], dtype=np.int64)
    # the "pass start" event came first with the first row's PLC time: it set the anchor
    anchor_ns = int(read_log(pass_log).metadata["cellctl.clock"]["anchor_log_time_ns"])
    expected = anchor_ns + np.round((rows["t_s"] - rows["t_s"][0]) * 1e9).astype(np.int64)
    assert np.array_equal(log_ns, expected)
    publish = np.array([m[1] for m in msgs], dtype=np.int64)
    assert np.array_equal(publish, RECEIVE_NS + (np.arange(rows.size) // 37) * 1_000_000)
    assert [m[2] for m in msgs] == rows["cycle"].tolist()


def test_chunks_hold_at_most_a_quarter_second(pass_log: Path) -> None:
    with pass_log.open("rb") as fh:
        summary = make_reader(fh).get_summary()
    assert summary is not None
    spans = [c.message_end_time - c.message_start_time for c in summary.chunk_indexes]
    assert len(spans) >= 40  # 10 s of samples
    assert max(spans) < 250_000_000


def test_state_on_change_and_tool_at_50_hz(pass_log: Path, rows: np.ndarray) -> None:
    info = log_info(pass_log)
    changes = np.count_nonzero(
        (np.diff(rows["state"]) != 0) | (np.diff(rows["contact"].astype(int)) != 0)
    )
    assert info["channels"]["/cell/state"] == changes + 1
    duration_s = float(rows["t_s"][-1] - rows["t_s"][0])
    assert info["channels"]["/cell/tool"] >= 50 * duration_s


def test_info_reports_gaps_by_cycle(pass_log: Path) -> None:
    info = log_info(pass_log)
    assert info["complete"] is True
    assert info["samples"] == 9995
    assert info["gaps"] == [{"after_cycle": 7999, "missing": 5}]
    assert info["lost_samples"] == 5
    assert info["duration_s"] == pytest.approx(9.999)


def test_partial_name_while_open_final_name_after_close(tmp_path: Path) -> None:
    path = tmp_path / "sub" / "a.mcap"
    w = LogWriter(path, metadata={}, state_names=STATE_NAMES)
    rows = empty_samples(10)
    rows["t_s"] = np.arange(10) * 1e-3
    w.write_samples(rows, RECEIVE_NS)
    assert w.partial_path.exists() and not path.exists()
    w.close()
    assert path.exists() and not w.partial_path.exists()
    log = read_log(path)
    assert log.samples.size == 10
    # no timed message before the samples: the first batch's receive time is the anchor
    assert log.metadata["cellctl.clock"]["anchor_log_time_ns"] == str(RECEIVE_NS)


def test_a_failing_pass_still_closes_the_log(tmp_path: Path) -> None:
    path = tmp_path / "b.mcap"
    rows = empty_samples(5)
    rows["t_s"] = np.arange(5) * 1e-3
    with pytest.raises(RuntimeError), LogWriter(path, metadata={}, state_names={}) as w:
        w.write_samples(rows, RECEIVE_NS)
        raise RuntimeError("fault")
    assert read_log(path).samples.size == 5


def test_wrong_rows_and_levels_are_refused(tmp_path: Path) -> None:
    with LogWriter(tmp_path / "c.mcap", metadata={}, state_names={}) as w:
        with pytest.raises(ValueError, match="SAMPLE_DTYPE"):
            w.write_samples(np.zeros(3), RECEIVE_NS)
        with pytest.raises(ValueError, match="level"):
            w.write_event("loud", "x")


def test_one_big_batch_is_split_into_chunks(tmp_path: Path, rows: np.ndarray) -> None:
    path = write_rows(tmp_path / "big.mcap", rows, batch=rows.size)
    assert np.array_equal(read_log(path).samples, rows)
    assert log_info(path)["chunks"] >= 40


def test_a_tee_closes_every_sink_even_when_one_fails(tmp_path: Path) -> None:
    class Broken:
        def write_samples(self, rows: np.ndarray, receive_time_ns: int) -> None: ...
        def write_event(
            self, level: str, message: str, name: str = "", *, t_s: float | None = None
        ) -> None: ...
        def write_diagnostics(self, values: object, *, t_s: float | None = None) -> None: ...
        def close(self) -> None:
            raise OSError("gone")

    path = tmp_path / "t.mcap"
    writer = LogWriter(path, metadata={}, state_names=STATE_NAMES)
    tee = Tee(Broken(), writer)  # type: ignore[arg-type]
    rows = empty_samples(3)
    rows["t_s"] = np.arange(3) * 1e-3
    tee.write_samples(rows, RECEIVE_NS)
    tee.write_event("info", "both")
    with pytest.raises(OSError, match="gone"):
        tee.close()
    log = read_log(path)
    assert log.samples.size == 3 and log.events[0].message == "both"


def test_plc_time_that_steps_back_still_gives_short_chunks(tmp_path: Path) -> None:
    rows = empty_samples(2000)
    rows["cycle"] = np.arange(2000)
    rows["t_s"] = np.concatenate([np.arange(1000) * 1e-3 + 50.0, np.arange(1000) * 1e-3])
    path = tmp_path / "restart.mcap"
    with LogWriter(path, metadata={}, state_names=STATE_NAMES) as w:
        w.write_samples(rows, RECEIVE_NS)  # one batch across the PLC restart
    assert np.array_equal(read_log(path).samples, rows)
    with path.open("rb") as fh:
        summary = make_reader(fh).get_summary()
    assert summary is not None
    assert max(c.message_end_time - c.message_start_time for c in summary.chunk_indexes) < 250e6


def test_an_untimed_event_sits_beside_the_latest_samples_whatever_the_clock_speed(
    tmp_path: Path,
) -> None:
    # a simulated cell at 10x: 1 s of PLC time arrives within 0.1 s of wall time
    path = tmp_path / "fast.mcap"
    start_ns = time.time_ns()
    with LogWriter(path, metadata={}, state_names=STATE_NAMES) as w:
        for k in range(10):
            rows = empty_samples(100)
            rows["cycle"] = np.arange(100) + 100 * k
            rows["t_s"] = (np.arange(100) + 100 * k) * 1e-3
            w.write_samples(rows, start_ns + k * 10_000_000)
        w.write_event("info", "untimed")
    (event,) = read_log(path).events
    assert event.t_s is not None
    # at or after the last sample (0.999 s), not back at the wall time since the start (~0.1 s);
    # the upper bound only says "plus the wall time the test took"
    assert 0.999 <= event.t_s < 0.999 + 60.0
