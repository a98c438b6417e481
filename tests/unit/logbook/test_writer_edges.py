"""The writer's refusals, its metadata and channels, a disk that fills up under it, the event
levels (``foxglove.Log.Level``) and the RDT clock's rate.

A full disk is ``/dev/full`` behind the ``.partial`` name (every write fails with ENOSPC), or,
once a log is under way, a stream that takes no more bytes: the writer must say what failed
and how to get back what was written, and leave the complete chunks recoverable.
"""

from __future__ import annotations

import errno
import json
import os
import time
from pathlib import Path
from types import SimpleNamespace
from typing import Any

import numpy as np
import pytest
from foxglove_schemas_protobuf.Log_pb2 import Log
from mcap.reader import make_reader

from cellctl.errors import LogError
from cellctl.logbook import LogWriter, read_log, recover
from cellctl.logbook import messages as m
from cellctl.logbook.wrench import WRENCH_DTYPE, WrenchClock
from cellctl.samples import empty_samples

ANCHOR_NS = 1_770_000_000_000_000_000
NAMES = {1: "ARMED"}


def rows_1khz(n: int, t0_s: float = 3.0) -> np.ndarray:
    rows = empty_samples(n)
    rows["cycle"] = 50 + np.arange(n)
    rows["t_s"] = t0_s + np.arange(n) * 0.001
    rows["state"] = 1
    return rows


@pytest.mark.parametrize("seconds", [0.0, -0.01, 0.2500001, 1.0, float("nan")])
def test_a_chunk_duration_outside_0_to_a_quarter_second_is_refused(
    tmp_path: Path, seconds: float
) -> None:
    with pytest.raises(ValueError) as err:
        LogWriter(tmp_path / "x.mcap", metadata={}, state_names={}, chunk_duration_s=seconds)
    assert str(err.value) == "chunk_duration_s must be in (0, 0.25] s"
    assert list(tmp_path.iterdir()) == []  # nothing was created


@pytest.mark.parametrize("seconds", [0.25, 1e-6])
def test_chunk_durations_at_the_bounds_are_taken(tmp_path: Path, seconds: float) -> None:
    with LogWriter(tmp_path / "x.mcap", metadata={}, state_names={}, chunk_duration_s=seconds):
        pass
    log = read_log(tmp_path / "x.mcap")
    assert log.metadata["cellctl.log"] == {
        "format": "cellctl-log 1",
        "chunk_duration_s": repr(seconds),
    }


def test_missing_folders_are_made(tmp_path: Path) -> None:
    path = tmp_path / "a" / "b" / "x.mcap"
    LogWriter(path, metadata={}, state_names={}).close()
    assert read_log(path).complete


def test_closed_is_false_until_close_and_then_true(tmp_path: Path) -> None:
    """``closed`` is a bool, like a file object's: False while open, True after ``close``."""
    w = LogWriter(tmp_path / "x.mcap", metadata={}, state_names={})
    assert w.closed is False
    w.close()
    assert w.closed is True
    w.close()  # a second close does nothing
    assert w.closed is True and read_log(tmp_path / "x.mcap").complete


def test_a_path_under_a_file_is_refused_with_the_reason(tmp_path: Path) -> None:
    (tmp_path / "file").write_text("not a folder")
    path = tmp_path / "file" / "x.mcap"
    with pytest.raises(LogError) as err:
        LogWriter(path, metadata={}, state_names={})
    partial = tmp_path / "file" / "x.mcap.partial"
    assert str(err.value) == f"cannot write the log {partial}: File exists; choose a writable path"


def test_a_full_disk_at_the_start_is_a_log_error(tmp_path: Path) -> None:
    assert Path("/dev/full").exists()  # Linux: every write to it fails with ENOSPC
    (tmp_path / "x.mcap.partial").symlink_to("/dev/full")
    with pytest.raises(LogError) as err:
        LogWriter(tmp_path / "x.mcap", metadata={}, state_names={})
    assert str(err.value) == (
        f"cannot write the log {tmp_path / 'x.mcap.partial'}: No space left on device; "
        "choose a writable path with free space"
    )


class FullDisk:
    """A stream that takes ``room`` more bytes and then fails as a full disk does."""

    def __init__(self, inner: Any, room: int) -> None:
        self.inner, self.room = inner, room

    def write(self, data: bytes) -> int:
        if len(data) > self.room:
            raise OSError(errno.ENOSPC, os.strerror(errno.ENOSPC))
        self.room -= len(data)
        return int(self.inner.write(data))

    def flush(self) -> None:
        self.inner.flush()


def test_a_disk_that_fills_mid_log_leaves_the_written_chunks(tmp_path: Path) -> None:
    path = tmp_path / "x.mcap"
    partial = tmp_path / "x.mcap.partial"
    rows = rows_1khz(40)
    w = LogWriter(path, metadata={}, state_names=NAMES, chunk_duration_s=0.01)
    w.write_samples(rows[:25], ANCHOR_NS)  # two chunks of 10 rows written, 5 rows open
    w._file.stream = FullDisk(w._file.stream, 0)
    with pytest.raises(LogError) as err:
        w.write_samples(rows[25:], ANCHOR_NS + 1)
    assert str(err.value) == (
        f"cannot write the log {partial}: No space left on device; what was written before "
        f"can be rebuilt with `cellctl log recover {partial}`"
    )
    with pytest.raises(LogError) as err:
        w.close()  # the open chunk still cannot go out
    assert str(err.value).startswith(f"cannot write the log {partial}: No space left on device")
    assert w.closed and not path.exists() and partial.exists()
    w.close()  # a second close does nothing
    report = recover(partial)
    assert report["chunks"] == 2 and report["samples"] == 20
    assert np.array_equal(read_log(path).samples, rows[:20])


def test_a_full_disk_at_close_is_a_log_error(tmp_path: Path) -> None:
    partial = tmp_path / "x.mcap.partial"
    w = LogWriter(tmp_path / "x.mcap", metadata={}, state_names=NAMES)
    w._file.stream = FullDisk(w._file.stream, 0)
    with pytest.raises(LogError) as err:
        w.close()  # nothing in the open chunk: the summary is the first write that fails
    assert str(err.value) == (
        f"cannot finish the log {partial}: No space left on device; its complete chunks can "
        f"be rebuilt with `cellctl log recover {partial}`"
    )
    assert w.closed and partial.exists() and not (tmp_path / "x.mcap").exists()


def test_a_full_disk_at_the_clock_anchor_is_a_log_error(tmp_path: Path) -> None:
    partial = tmp_path / "x.mcap.partial"
    w = LogWriter(tmp_path / "x.mcap", metadata={}, state_names=NAMES)
    w._file.stream = FullDisk(w._file.stream, 0)
    with pytest.raises(LogError) as err:
        w.write_samples(rows_1khz(3), ANCHOR_NS)  # the anchor goes out as metadata at once
    assert str(err.value) == (
        f"cannot write the log {partial}: No space left on device; what was written before "
        f"can be rebuilt with `cellctl log recover {partial}`"
    )


def test_metadata_and_state_names_are_written_as_strings(tmp_path: Path) -> None:
    path = tmp_path / "x.mcap"
    meta: Any = {"params": {"fForceDesired": 10.5, 3: True}, "plc": {}, "odd": {"a": "1", "": ""}}
    with LogWriter(path, metadata=meta, state_names={0: "IDLE", 7: "FAULT"}) as w:
        w.write_samples(rows_1khz(2), ANCHOR_NS)
        assert w.samples_written == 2
        w.write_samples(rows_1khz(3, 4.0), ANCHOR_NS)
        assert w.samples_written == 5
    with path.open("rb") as fh:
        found = [(m.name, m.metadata) for m in make_reader(fh).iter_metadata()]
    assert found == [
        ("cellctl.log", {"format": "cellctl-log 1", "chunk_duration_s": "0.25"}),
        ("cellctl.state_names", {"0": "IDLE", "7": "FAULT"}),
        ("params", {"fForceDesired": "10.5", "3": "True"}),
        ("plc", {}),
        ("odd", {"a": "1", "": ""}),  # an empty key and value last: 8 bytes of entry
        ("cellctl.clock", {"anchor_log_time_ns": str(ANCHOR_NS), "anchor_plc_time_s": "3.0"}),
    ]
    log = read_log(path)
    assert log.state_names == {0: "IDLE", 7: "FAULT"}
    assert log.metadata["odd"] == {"a": "1", "": ""} and log.metadata["plc"] == {}


def test_the_wrench_channel_only_when_asked_for(tmp_path: Path) -> None:
    plain = tmp_path / "plain.mcap"
    with LogWriter(plain, metadata={}, state_names=NAMES) as w:
        with pytest.raises(ValueError) as err:
            w.write_wrench(np.zeros(1, WRENCH_DTYPE), np.array([ANCHOR_NS]), ANCHOR_NS)
        assert str(err.value) == (
            "this log has no /sensor/wrench channel (open it with wrench=True)"
        )
    path = tmp_path / "wrench.mcap"
    ft = np.zeros(3, WRENCH_DTYPE)
    ft["rdt_sequence"] = [2**32 - 1, 0, 5]
    ft["fz"] = [-1.0, -2.0, -3.0]
    times = np.array([ANCHOR_NS, ANCHOR_NS + 1000, ANCHOR_NS + 6000], np.int64)
    with LogWriter(path, metadata={}, state_names=NAMES, wrench=True) as w:
        w.write_wrench(ft, times, ANCHOR_NS + 9)
        assert w.wrench_written == 3
    with path.open("rb") as fh:
        reader = make_reader(fh)
        summary = reader.get_summary()
        assert summary is not None
        assert [(c.id, c.topic) for c in summary.channels.values()][-1] == (6, "/sensor/wrench")
        assert summary.schemas[6].name == "cellctl.Wrench"
        msgs = [(m.sequence, m.log_time, m.publish_time) for _s, _c, m in reader.iter_messages()]
    assert msgs == [(2**32 - 1, ANCHOR_NS, ANCHOR_NS + 9), (0, ANCHOR_NS + 1000, ANCHOR_NS + 9),
                    (5, ANCHOR_NS + 6000, ANCHOR_NS + 9)]  # fmt: skip
    assert np.array_equal(read_log(path).wrench, ft)
    with plain.open("rb") as fh:
        summary = make_reader(fh).get_summary()
    assert summary is not None and len(summary.channels) == 5


def test_an_event_level_must_be_one_of_foxglove_s() -> None:
    with pytest.raises(ValueError) as err:
        m.encode_log(0, "loud", "hello", "cellctl")
    assert str(err.value) == "event level 'loud' is not one of debug, info, warning, error, fatal"


@pytest.mark.parametrize("level", [0, 9])  # foxglove.Log.Level UNKNOWN, and no level at all
def test_a_log_level_without_a_name_reads_as_unknown(level: int) -> None:
    msg = Log(level=level, message="m", name="n")  # type: ignore[arg-type]
    msg.timestamp.FromNanoseconds(1_500_000_001)
    assert m.decode_log(msg.SerializeToString()) == (1_500_000_001, "unknown", "m", "n")


def test_an_rdt_rate_under_1_hz_is_a_rate() -> None:
    clock = WrenchClock(0.5)  # one record every 2 s
    readings = [wrench_reading(seq) for seq in (10, 11, 13)]
    assert clock.rows(readings)["t_s"].tolist() == [0.0, 2.0, 6.0]


def fanout_rows() -> np.ndarray:
    """45 rows at 1 ms from 100 s: IDLE with contact (rows 0..4), ARMED (5..19), CONTACT
    (20..44); contact again from row 30."""
    rows = rows_1khz(45, 100.0)
    k = np.arange(45)
    rows["state"] = np.select([k < 5, k < 20], [0, 1], default=3)
    rows["contact"] = (k < 5) | (k >= 30)
    rows["x"] = 0.001 * k
    return rows


@pytest.mark.parametrize("batches", [[45], [1] * 45, [6, 15, 10, 14]])
def test_state_and_tool_messages_whatever_the_batches(tmp_path: Path, batches: list[int]) -> None:
    """State: row 0 and every change of (state, contact): rows 0, 5, 20, 30. Tool: the first
    row of each 20 ms of PLC time: rows 0, 20, 40. Batches of one row, or batches that end on
    a change (rows 5 and 20), give the same messages."""
    rows = fanout_rows()
    path = tmp_path / "x.mcap"
    names = {0: "IDLE", 1: "ARMED", 3: "CONTACT"}
    with LogWriter(path, metadata={}, state_names=names) as w:
        at = 0
        for n in batches:
            w.write_samples(rows[at : at + n], ANCHOR_NS)
            at += n
    with path.open("rb") as fh:
        msgs = [(c.topic, m) for _s, c, m in make_reader(fh).iter_messages()]
    states = [(m.sequence, json.loads(m.data)) for topic, m in msgs if topic == "/cell/state"]
    changes = [(0, 0, True), (5, 1, False), (20, 3, False), (30, 3, True)]
    expected = [(i, {"cycle": 50 + i, "t_s": float(rows["t_s"][i]), "state": s,
                     "state_name": names[s], "contact": c}) for i, s, c in changes]  # fmt: skip
    assert states == [(50 + i, body) for i, body in expected]
    tools = [m.sequence for topic, m in msgs if topic == "/cell/tool"]
    assert tools == [50, 70, 90]


@pytest.mark.parametrize("contact", [True, False])
def test_a_first_row_of_any_state_gets_its_state_message(tmp_path: Path, contact: bool) -> None:
    rows = rows_1khz(3)
    rows["state"], rows["contact"] = -1, contact  # a value no name is declared for
    path = tmp_path / "x.mcap"
    with LogWriter(path, metadata={}, state_names=NAMES) as w:
        w.write_samples(rows, ANCHOR_NS)
    with path.open("rb") as fh:
        msgs = list(make_reader(fh).iter_messages(topics=["/cell/state"]))
    assert [json.loads(m.data) for _s, _c, m in msgs] == [
        {"cycle": 50, "t_s": 3.0, "state": -1, "state_name": "-1", "contact": contact}
    ]


def test_an_untimed_event_after_rows_from_a_clock_ahead_sits_on_the_last_row(
    tmp_path: Path,
) -> None:
    ahead_ns = time.time_ns() + 3_600_000_000_000  # rows stamped an hour in the future
    path = tmp_path / "x.mcap"
    with LogWriter(path, metadata={}, state_names=NAMES) as w:
        w.write_samples(rows_1khz(10), ahead_ns)
        w.write_event("info", "now")
    (event,) = read_log(path).events
    assert event.log_time_ns == ahead_ns + 9_000_000  # the last row's log time, not before


def test_an_untimed_event_after_rows_from_the_past_sits_that_much_later(tmp_path: Path) -> None:
    received_ns = time.time_ns() - 10_000_000_000  # rows that arrived 10 s ago
    path = tmp_path / "x.mcap"
    with LogWriter(path, metadata={}, state_names=NAMES) as w:
        w.write_samples(rows_1khz(10), received_ns)
        w.write_diagnostics({"lost": 0})
    (diag,) = read_log(path).diagnostics
    late_ns = diag["log_time_ns"] - (received_ns + 9_000_000)
    assert 10_000_000_000 <= late_ns < 3_600_000_000_000
    assert diag["t_s"] is None


def test_wrench_records_and_their_times_must_pair_up(tmp_path: Path) -> None:
    ft = np.zeros(3, WRENCH_DTYPE)
    with LogWriter(tmp_path / "x.mcap", metadata={}, state_names=NAMES, wrench=True) as w:
        with pytest.raises(ValueError, match="shorter"):
            w.write_wrench(ft, np.array([ANCHOR_NS, ANCHOR_NS + 1]), ANCHOR_NS)
        w.write_wrench(ft[:2], np.array([ANCHOR_NS, ANCHOR_NS + 1]), ANCHOR_NS)
        w.write_wrench(ft, np.array([ANCHOR_NS + 2, ANCHOR_NS + 3, ANCHOR_NS + 4]), ANCHOR_NS)
        assert w.wrench_written == 5


def wrench_reading(seq: int) -> SimpleNamespace:
    healthy = SimpleNamespace(word=0)
    force, torque = (0.0, 0.0, 1.0), (0.0, 0.0, 0.0)
    return SimpleNamespace(rdt_sequence=seq, ft_sequence=seq, status=healthy,
                           force_n=force, torque_nm=torque, received_ns=0)  # fmt: skip


def test_an_rdt_record_half_the_counter_away_lies_before_the_first() -> None:
    """Sequence steps of 2^31 or more from the first record count as older (reordered)."""
    clock = WrenchClock(1000.0)
    seqs = [7, 7 + 2**31, 7 + 2**31 - 1, 7 + 2**32 // 3]
    got = clock.rows([wrench_reading(s) for s in seqs])["t_s"].tolist()
    assert got == [0.0, -(2**31) * 0.001, (2**31 - 1) * 0.001, (2**32 // 3) * 0.001]


def test_wrench_log_times_are_whole_ns_after_the_anchor_over_seconds() -> None:
    clock = WrenchClock(1000.0)
    rows = clock.rows([wrench_reading(s) for s in (0, 5000, 20000)])  # 0, 5 and 20 s on
    assert clock.log_ns(rows, ANCHOR_NS).tolist() == [
        ANCHOR_NS,
        ANCHOR_NS + 5_000_000_000,
        ANCHOR_NS + 20_000_000_000,
    ]


def test_a_log_of_one_row_has_its_state_and_tool_message(tmp_path: Path) -> None:
    path = tmp_path / "x.mcap"
    rows = rows_1khz(1, 0.019)  # late in its 20 ms of PLC time
    with LogWriter(path, metadata={}, state_names=NAMES) as w:
        w.write_samples(rows, ANCHOR_NS)
    with path.open("rb") as fh:
        topics = [c.topic for _s, c, _m in make_reader(fh).iter_messages()]
    assert sorted(topics) == ["/cell/samples", "/cell/state", "/cell/tool"]
