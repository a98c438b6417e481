"""The wrench channel: Net F/T records into an MCAP log, read back by the logbook's reader and by
mcap's own reader with mcap-protobuf-support's decoder (CRCs checked); times by RDT sequence."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
from mcap.reader import make_reader
from mcap_protobuf.decoder import DecoderFactory

from cellctl.logbook import LogWriter, log_info, read_log
from cellctl.logbook.wrench import WRENCH_DTYPE, WrenchClock
from drivers.netft import STATUS_SATURATION, Reading, decode_status

SEQUENCES = [100, 101, 102, 105, 104, 106]  # 103 lost, 104 arrives after 105


def readings() -> list[Reading]:
    out = []
    for i, seq in enumerate(SEQUENCES):
        status = decode_status(STATUS_SATURATION if seq == 106 else 0)
        force, torque = (0.5 * i, -1.0, 9.81 + i), (0.01, 0.02, 0.03 * i)
        out.append(Reading(seq, 7000 + 7 * i, status, force, torque, 1_000_000 + i))
    return out


def write(path: Path) -> np.ndarray:
    clock = WrenchClock(1000.0)
    with LogWriter(path, metadata={"cell": {"command": "test"}}, state_names={},
                   wrench=True) as log:  # fmt: skip
        rows = clock.rows(readings())
        log.write_wrench(rows, clock.log_ns(rows, 1_700_000_000_000_000_000), 1)
        log.write_event("info", "summary")
    return rows


def test_times_follow_the_rdt_sequence() -> None:
    rows = WrenchClock(1000.0).rows(readings())
    assert rows["t_s"].tolist() == pytest.approx([0.0, 0.001, 0.002, 0.005, 0.004, 0.006])
    wrapped = WrenchClock(500.0)
    first = readings()[0]
    wrapped.first = (2**32 - 1, 0)  # the sequence wraps at 2^32
    assert wrapped.rows([first])["t_s"][0] == pytest.approx(101 * 0.002)


def test_the_logbook_reads_back_every_record(tmp_path: Path) -> None:
    path = tmp_path / "wrench.mcap"
    rows = write(path)
    log = read_log(path)
    assert log.wrench.dtype == WRENCH_DTYPE
    assert np.array_equal(np.sort(log.wrench, order="t_s"), np.sort(rows, order="t_s"))
    assert log.samples.size == 0 and [e.message for e in log.events] == ["summary"]
    info = log_info(path)
    assert info["wrench_records"] == len(SEQUENCES)
    assert info["channels"]["/sensor/wrench"] == len(SEQUENCES)


def test_mcap_reader_decodes_the_wrench_messages(tmp_path: Path) -> None:
    path = tmp_path / "wrench.mcap"
    rows = write(path)
    with path.open("rb") as fh:
        reader = make_reader(fh, decoder_factories=[DecoderFactory()], validate_crcs=True)
        summary = reader.get_summary()
        assert summary is not None and summary.statistics is not None
        topics = {c.topic: c.id for c in summary.channels.values()}
        assert summary.statistics.channel_message_counts[topics["/sensor/wrench"]] == rows.size
        got = list(reader.iter_decoded_messages(topics=["/sensor/wrench"]))
    assert {s.name for s, _c, _m, _d in got} == {"cellctl.Wrench"}
    by_seq = {d.rdt_sequence: (m, d) for _s, _c, m, d in got}
    for row in rows:
        message, d = by_seq[int(row["rdt_sequence"])]
        assert message.log_time == 1_700_000_000_000_000_000 + round(row["t_s"] * 1e9)
        assert (d.ft_sequence, d.status) == (row["ft_sequence"], row["status"])
        axes = ("fx", "fy", "fz", "tx", "ty", "tz")
        assert [getattr(d, k) for k in axes] == [row[k] for k in axes]


def test_a_log_without_the_channel_refuses_wrench_records(tmp_path: Path) -> None:
    log = LogWriter(tmp_path / "pass.mcap", metadata={}, state_names={0: "IDLE"})
    with log, pytest.raises(ValueError, match="no /sensor/wrench channel"):
        log.write_wrench(np.zeros(1, WRENCH_DTYPE), np.zeros(1, np.int64), 0)
