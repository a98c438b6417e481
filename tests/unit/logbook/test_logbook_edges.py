"""Edges of the logbook's pure parts: the wrench clock's times and its refusals."""

from __future__ import annotations

import numpy as np
import pytest

from cellctl.logbook.wrench import WRENCH_DTYPE, WrenchClock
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
