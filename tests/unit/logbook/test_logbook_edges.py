"""Edges of the logbook: the wrench clock's times and refusals; the derived channels (state,
tool, events, diagnostics) message by message, as mcap's own reader and decoder see them."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest
from mcap.reader import make_reader
from mcap_protobuf.decoder import DecoderFactory

from cellctl.logbook import LogWriter, log_info, read_log, recover, sample_gaps
from cellctl.logbook.wrench import WRENCH_DTYPE, WrenchClock
from cellctl.samples import empty_samples
from drivers.netft import Reading, decode_status


def reading(seq: int, received_ns: int = 0) -> Reading:
    force, torque = (1.0, 2.0, 3.0), (0.1, 0.2, 0.3)
    return Reading(seq, (7 * seq) % 2**32, decode_status(0), force, torque, received_ns)


@pytest.mark.parametrize("rate_hz", [0.0, -1000.0, float("nan")])
def test_a_rate_that_is_not_positive_is_refused(rate_hz: float) -> None:
    with pytest.raises(ValueError) as err:
        WrenchClock(rate_hz)
    assert str(err.value) == f"the RDT output rate must be > 0 Hz, got {rate_hz}"


def test_a_record_older_than_the_first_lies_before_it() -> None:
    clock = WrenchClock(1000.0)
    rows = clock.rows([reading(10, 5_000), reading(8, 6_000), reading(12, 7_000)])
    assert rows.dtype == WRENCH_DTYPE
    assert rows["t_s"].tolist() == pytest.approx([0.0, -0.002, 0.002])
    assert clock.first == (10, 5_000)  # anchored at the first record, not the oldest
    assert rows["rdt_sequence"].tolist() == [10, 8, 12]
    assert rows["ft_sequence"].tolist() == [70, 56, 84]
    assert rows[0].tolist()[4:] == (1.0, 2.0, 3.0, 0.1, 0.2, 0.3)
    # the first record of a later batch is not a new anchor
    assert clock.rows([reading(13)])["t_s"].tolist() == pytest.approx([0.003])


def test_a_record_just_past_the_wrap_follows_the_first() -> None:
    clock = WrenchClock(1000.0)
    rows = clock.rows([reading(2**32 - 2), reading(1), reading(2**32 - 3)])
    assert rows["t_s"].tolist() == pytest.approx([0.0, 0.003, -0.001])


def test_log_times_are_the_record_times_after_the_anchor_in_whole_ns() -> None:
    clock = WrenchClock(3000.0)
    rows = clock.rows([reading(0), reading(1), reading(2), reading(4)])
    got = clock.log_ns(rows, 1_000)
    assert got.dtype == np.int64
    assert got.tolist() == [1_000, 1_000 + 333_333, 1_000 + 666_667, 1_000 + 1_333_333]


# ---- the derived channels, read with mcap's own reader ----------------------------------------

T0_S = 12.5  # PLC time of the first row
RECEIVE_NS = 1_700_000_000_000_000_000  # arrival of the first batch: the log time anchor


def derived_rows() -> np.ndarray:
    """60 rows at 1 ms: ARMED, APPROACH from row 10, contact from row 25 (CONTACT from 30),
    a contact blip off at row 40..41, and state 9 (no name declared) from row 55."""
    rows = empty_samples(60)
    k = np.arange(60)
    rows["cycle"] = 1000 + k
    rows["t_s"] = T0_S + k * 0.001
    rows["state"] = np.select([k < 10, k < 30, k < 55], [1, 2, 3], default=9)
    rows["contact"] = (k >= 25) & ~((k >= 40) & (k < 42))
    rows["x"], rows["y"], rows["z"] = 0.001 * k, -0.002 * k, 0.1 - 0.0005 * k
    return rows


def write_derived(path: Path) -> np.ndarray:
    rows = derived_rows()
    names = {1: "ARMED", 2: "APPROACH", 3: "CONTACT"}
    with LogWriter(path, metadata={}, state_names=names, chunk_duration_s=0.01) as log:
        log.write_samples(rows[:27], RECEIVE_NS)  # a batch boundary inside the contact run
        log.write_event("info", "start", t_s=T0_S)  # after the anchor: at its PLC time
        log.write_samples(rows[27:], RECEIVE_NS + 50_000_000)  # late arrival: times by PLC
        log.write_diagnostics({"lost": 3, "rate_hz": 999.5}, t_s=T0_S + 0.0305)
        log.write_event("error", "stop", "operator", t_s=T0_S + 0.059)
    return rows


def log_ns(t_s: float) -> int:
    return RECEIVE_NS + round((t_s - T0_S) * 1e9)


def test_state_messages_at_every_change_of_state_or_contact(tmp_path: Path) -> None:
    path = tmp_path / "derived.mcap"
    rows = write_derived(path)
    with path.open("rb") as fh:
        msgs = list(make_reader(fh, validate_crcs=True).iter_messages(topics=["/cell/state"]))
    got = [(m.log_time, m.sequence, json.loads(m.data)) for _s, _c, m in msgs]
    expected = []
    changes = [(0, "ARMED", False), (10, "APPROACH", False), (25, "APPROACH", True),
               (30, "CONTACT", True), (40, "CONTACT", False), (42, "CONTACT", True),
               (55, "9", True)]  # fmt: skip
    for i, name, contact in changes:
        t_s = float(rows["t_s"][i])
        state = int(rows["state"][i])
        body = {"cycle": 1000 + i, "t_s": t_s, "state": state, "state_name": name,
                "contact": contact}  # fmt: skip
        expected.append((log_ns(t_s), 1000 + i, body))
    assert got == expected


def test_tool_poses_at_50_hz_of_plc_time_across_batches(tmp_path: Path) -> None:
    path = tmp_path / "derived.mcap"
    rows = write_derived(path)
    with path.open("rb") as fh:
        reader = make_reader(fh, decoder_factories=[DecoderFactory()])
        tools = [
            (m.log_time, d) for _s, _c, m, d in reader.iter_decoded_messages(topics=["/cell/tool"])
        ]
    # PLC time 12.500 .. 12.559 s: the first row, then the first row of each 20 ms of PLC time
    picks = [0, 20, 40]
    assert [t for t, _d in tools] == [log_ns(float(rows["t_s"][i])) for i in picks]
    for (t, d), i in zip(tools, picks, strict=True):
        assert d.timestamp.ToNanoseconds() == t
        assert (d.translation.x, d.translation.y, d.translation.z) == (
            float(rows["x"][i]),
            float(rows["y"][i]),
            float(rows["z"][i]),
        )
        assert (d.rotation.x, d.rotation.y, d.rotation.z, d.rotation.w) == (0.0, 0.0, 0.0, 1.0)
        assert (d.parent_frame_id, d.child_frame_id) == ("world", "tool")


def test_events_and_diagnostics_at_their_plc_times(tmp_path: Path) -> None:
    path = tmp_path / "derived.mcap"
    write_derived(path)
    with path.open("rb") as fh:
        reader = make_reader(fh, decoder_factories=[DecoderFactory()])
        decoded = reader.iter_decoded_messages(topics=["/cell/events"])
        events = [(m.log_time, m.sequence, d.timestamp.ToNanoseconds(), d.level, d.message,
                   d.name) for _s, _c, m, d in decoded]  # fmt: skip
    with path.open("rb") as fh:
        found = make_reader(fh).iter_messages(topics=["/cell/diagnostics"])
        diags = [(m.log_time, m.sequence, json.loads(m.data)) for _s, _c, m in found]
    start, stop = log_ns(T0_S), log_ns(T0_S + 0.059)
    assert events == [
        (start, 0, start, 2, "start", "cellctl"),
        (stop, 1, stop, 4, "stop", "operator"),
    ]
    at = log_ns(T0_S + 0.0305)
    assert diags == [(at, 0, {"t_s": T0_S + 0.0305, "lost": 3, "rate_hz": 999.5})]
    log = read_log(path)
    assert [(e.level, e.message, e.name, e.log_time_ns) for e in log.events] == [
        ("info", "start", "cellctl", start),
        ("error", "stop", "operator", stop),
    ]
    assert log.diagnostics == [
        {"log_time_ns": at, "t_s": T0_S + 0.0305, "lost": 3, "rate_hz": 999.5}
    ]
    assert log.channel_counts["/cell/state"] == 7 and log.channel_counts["/cell/tool"] == 3


# ---- the reader's summaries ---------------------------------------------------------------------


@pytest.mark.parametrize(
    ("cycles", "gaps"),
    [
        ([7], []),
        ([5, 6, 8, 9, 13], [(6, 1), (9, 3)]),
        ([0, 2, 4, 8], [(4, 1)]),  # every other cycle logged: the stride is 2
        ([0, 2, 5, 7, 9], []),  # 3 cycles on at a stride of 2: no sample is missing
        ([0, 1, 200, 201], [(1, 198)]),
        ([2**32 - 2, 2**32 - 1, 1, 2], [(2**32 - 1, 1)]),  # across the UDINT wrap
        ([10, 3, 4, 5], []),  # the counter went back (a new program): no loss
        # a cycle logged twice, or a step shorter than the stride, is no gap (and no
        # underflow of the UDINT step into 2^32 - 1 missing samples)
        ([5, 5, 5, 8], [(5, 2)]),
        ([0, 2, 4, 5, 7], []),
    ],
)
def test_sample_gaps(cycles: list[int], gaps: list[tuple[int, int]]) -> None:
    found, total = sample_gaps(np.array(cycles, dtype=np.uint32))
    assert found == [{"after_cycle": a, "missing": n} for a, n in gaps]
    assert total == sum(n for _a, n in gaps)


def test_log_info_of_a_known_log(tmp_path: Path) -> None:
    path = tmp_path / "derived.mcap"
    write_derived(path)
    info = log_info(path)
    assert info.pop("duration_s") == pytest.approx(0.059)
    assert info == {
        "file": str(path),
        "complete": True,
        "chunks": read_log(path).chunks,
        "corrupt_chunks": 0,
        "channels": {"/cell/samples": 60, "/cell/state": 7, "/cell/tool": 3,
                     "/cell/events": 2, "/cell/diagnostics": 1},
        "samples": 60,
        "start_t_s": T0_S,
        "lost_samples": 0,
        "gaps": [],
        "events": 2,
        "wrench_records": 0,
        "metadata": {
            "cellctl.log": {"format": "cellctl-log 1", "chunk_duration_s": "0.01"},
            "cellctl.state_names": {"1": "ARMED", "2": "APPROACH", "3": "CONTACT"},
        },
    }  # fmt: skip


def test_recover_reports_what_it_kept(tmp_path: Path) -> None:
    whole = tmp_path / "whole.mcap"
    write_derived(whole)
    data = whole.read_bytes()
    partial = tmp_path / "cut.mcap.partial"  # a writer that died two thirds through
    partial.write_bytes(data[: len(data) * 2 // 3])
    report = recover(tmp_path / "cut.mcap")  # the name the pass was given
    out = tmp_path / "cut.mcap"
    log = read_log(out)
    n = int(log.samples.size)
    assert 0 < n < 60
    assert report == {
        "source": str(partial),
        "output": str(out),
        "chunks": log.chunks,
        "corrupt_chunks": 0,
        "samples": n,
        "last_t_s": pytest.approx(T0_S + (n - 1) * 0.001),
        "dropped_bytes": report["dropped_bytes"],
    }
    assert 0 < report["dropped_bytes"] < partial.stat().st_size
    assert log.samples["cycle"].tolist() == list(range(1000, 1000 + n))
