"""Edges of the fake target's public helpers that the other ads tests leave open."""

from __future__ import annotations

import math

import pytest

from fakes.ads.clock import parse_speed


@pytest.mark.parametrize(
    ("text", "speed"),
    [("RealTime", 1.0), (" real-time ", 1.0), ("rt", 1.0), ("MAX", math.inf),
     ("Stepped", None), ("0.5", 0.5), ("10X", 10.0), ("3x", 3.0)],
)  # fmt: skip
def test_every_spelling_of_a_speed(text: str, speed: float | None) -> None:
    assert parse_speed(text) == speed


@pytest.mark.parametrize("text", ["0", "-2", "0x", "-0.5x"])
def test_a_speed_that_is_not_positive_says_so(text: str) -> None:
    with pytest.raises(ValueError) as err:
        parse_speed(text)
    assert str(err.value) == f"speed must be positive, got {text!r}"
