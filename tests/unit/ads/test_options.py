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


def test_the_file_service_directory_is_relative_to_the_sim_yaml(tmp_path: Path) -> None:
    source = str(tmp_path / "sim.yaml")
    assert ServiceOptions.from_sections({}, {}, source).files is None  # a temp dir per run
    relative = ServiceOptions.from_sections({"files": "target"}, {}, source)
    assert relative.files == tmp_path / "target"
    absolute = ServiceOptions.from_sections({"files": "/srv/cell"}, {}, source)
    assert absolute.files == Path("/srv/cell")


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
        ({"files": ""}, {}, "ads.files: must be a directory path"),
    ],
)
def test_errors_name_the_key(
    ads: dict[str, object], clock: dict[str, object], message: str
) -> None:
    with pytest.raises(OptionsError, match=message):
        ServiceOptions.from_sections(ads, clock, "sim.yaml")


def test_routes_udp_port_and_remote_binding() -> None:
    options = ServiceOptions.from_sections(
        {
            "port": 48898,
            "routes": [{"name": "eng", "net_id": "192.168.1.20.1.1", "host": "192.168.1.20"}],
        },
        {},
    )
    assert [r.describe() for r in options.routes] == [
        {"name": "eng", "net_id": "192.168.1.20.1.1", "host": "192.168.1.20"}
    ]
    assert options.effective_udp_port == 48899  # TwinCAT's UDP port by default
    # --port 0 (tests, the supervisor's child) takes a free UDP port too, unless one is given.
    assert options.override(port=0).effective_udp_port == 0
    assert options.override(port=0, udp_port="48899").effective_udp_port == 48899
    assert options.override(udp_port="off").effective_udp_port is None
    more = options.override(routes=["pc2=10.1.2.3.1.1@127.0.0.1"])
    assert [r.name for r in more.routes] == ["eng", "pc2"]
    options.override(host="127.0.0.2").check_bind()  # all of 127/8 is loopback
    with pytest.raises(OptionsError, match="--allow-remote"):
        options.override(host="0.0.0.0").check_bind()
    options.override(host="0.0.0.0", allow_remote=True).check_bind()


@pytest.mark.parametrize(
    ("routes", "message"),
    [
        ("eng", "ads.routes: must be a list"),
        ([{"name": "eng", "net_id": "1.2.3.4.1.1"}], r"ads.routes\[0\]: needs exactly the keys"),
        ([{"name": "eng", "net_id": "1.2.3", "host": "127.0.0.1"}], r"ads.routes\[0\]: route"),
    ],
)
def test_route_errors_name_the_entry(routes: object, message: str) -> None:
    with pytest.raises(OptionsError, match=message):
        ServiceOptions.from_sections({"routes": routes}, {}, "sim.yaml")
