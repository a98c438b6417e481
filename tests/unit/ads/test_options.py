"""The service's ``ads:``/``clock:`` options: defaults, validation, command-line overrides."""

from __future__ import annotations

import math
from pathlib import Path

import pytest

from fakes.serve import OptionsError, ServiceOptions


def test_sections_of_the_shipped_sim_yaml() -> None:
    from fakes.config import load_sim

    sim = load_sim(Path(__file__).resolve().parents[3] / "config" / "sim.yaml")
    options = ServiceOptions.from_sections(sim.ads, sim.clock)
    assert options.host == "127.0.0.1"
    assert options.speed == 1.0


def test_overrides_win_and_are_checked() -> None:
    options = ServiceOptions.from_sections(
        {"host": "127.0.0.1", "port": 48898, "net_id": "5.1.2.3.1.1"}, {"speed": "max"}
    )
    assert (options.port, options.net_id, options.speed) == (48898, "5.1.2.3.1.1", math.inf)
    changed = options.override(port=0, speed="stepped", net_id="5.9.9.9.1.1")
    assert (changed.port, changed.speed, changed.net_id) == (0, None, "5.9.9.9.1.1")


@pytest.mark.parametrize(
    ("ads", "clock", "message"),
    [
        ({"port": 70000}, {}, "ads.port: must be 0..65535"),
        ({"port": "48898"}, {}, "ads.port"),
        ({"net_id": "1.2.3"}, {}, "ads.net_id"),
        ({"hots": "x"}, {}, "ads.hots: unknown key"),
        ({}, {"speed": "fast"}, "clock.speed"),
        ({}, {"rate": 1}, "clock.rate: unknown key"),
    ],
)
def test_errors_name_the_key(
    ads: dict[str, object], clock: dict[str, object], message: str
) -> None:
    with pytest.raises(OptionsError, match=message):
        ServiceOptions.from_sections(ads, clock, "sim.yaml")
