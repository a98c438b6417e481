"""The ADS session (real pyads over TCP on loopback) against the served double image."""

from __future__ import annotations

import socket

import pytest

from drivers.ads_session import AdsAddress, AdsSession, parse_address
from drivers.errors import AdsConnectionError, AdsError
from fakes.serve import CellService
from tests.integration.ads.conftest import DoubleTarget, next_net_id

ADS_SYMBOL_NOT_FOUND = 0x710  # Beckhoff ADS return code, "symbol not found"


@pytest.fixture
def served() -> CellService:
    service = CellService(DoubleTarget(), net_id=next_net_id(), speed=None)
    with service:
        yield service


def address_of(service: CellService) -> AdsAddress:
    host, port = service.address
    return AdsAddress(service.server.net_id_text, host, port)


def test_reads_and_writes_by_name_with_the_targets_own_types(served: CellService) -> None:
    with AdsSession(address_of(served)) as s:
        served.advance(3)
        assert s.read("GVL_Test.nCounter") == 3
        s.write("GVL_Test.fValue", 2.5)
        assert s.read("GVL_Test.fValue") == 2.5
        s.write("GVL_Test.stStatus", {"fPos": -0.125})  # one member: the others are kept
        s.write("GVL_Test.stStatus.nState", 7)
        assert s.read("GVL_Test.stStatus") == {"nState": 7, "fPos": -0.125, "bOk": False}
        s.write("GVL_Test.aValues[9]", -3)
        assert s.read("GVL_Test.aValues")[9] == -3
        assert s.read("GVL_Test.aValues[9]") == -3
        s.write("GVL_Test.sText", "tool 3")
        assert s.read("GVL_Test.sText") == "tool 3"
        assert s.types.enum("E_Mode").values == {"Idle": 0, "Run": 1, "Fault": -1}


def test_sum_read_and_write_in_one_round_trip(served: CellService) -> None:
    with AdsSession(address_of(served)) as s:
        s.write_many([("GVL_Test.fValue", 1.75), ("GVL_Test.bFlag", True)])
        served.advance(2)
        assert s.read_many(["GVL_Test.nCounter", "GVL_Test.fValue", "GVL_Test.bFlag"]) == [
            2,
            1.75,
            True,
        ]


def test_unknown_names_and_bad_values_are_clear_errors(served: CellService) -> None:
    with AdsSession(address_of(served)) as s:
        with pytest.raises(AdsError, match=r"no symbol 'GVL_Test\.nNope'.*deployed") as err:
            s.read("GVL_Test.nNope")
        assert err.value.code == ADS_SYMBOL_NOT_FOUND
        with pytest.raises(AdsError, match=r"index 10 outside 0\.\.9"):
            s.read("GVL_Test.aValues[10]")
        with pytest.raises(AdsError, match="integer"):
            s.write("GVL_Test.nCounter", "ten")
        with pytest.raises(AdsError, match="at most 80 characters"):
            s.write("GVL_Test.sText", "x" * 81)


def test_a_dropped_connection_is_reopened_and_handles_recreated(served: CellService) -> None:
    with AdsSession(address_of(served), reconnect_window_s=5.0) as s:
        served.advance(1)
        assert s.read("GVL_Test.nCounter") == 1
        s.write("GVL_Test.fValue", 4.0)
        assert served.server.drop_connections() >= 1
        served.advance(1)
        assert s.read("GVL_Test.nCounter") == 2  # the handle of the old connection is not reused
        assert s.read("GVL_Test.fValue") == 4.0
        assert s.reconnects == 1


def _free_port() -> int:
    with socket.socket() as sock:
        sock.bind(("127.0.0.1", 0))
        return int(sock.getsockname()[1])


def test_an_unreachable_target_says_what_to_check() -> None:
    address = AdsAddress(next_net_id(), "127.0.0.1", _free_port())
    expected = r"connecting at .*: ADS error 0x6 .*check the host and TCP port"
    with pytest.raises(AdsConnectionError, match=expected):
        AdsSession(address, timeout_s=0.5).open()


@pytest.mark.parametrize(
    ("text", "expected"),
    [
        ("5.1.2.3.1.1@10.0.0.5", AdsAddress("5.1.2.3.1.1", "10.0.0.5", 48898)),
        ("127.0.0.1.1.1@127.0.0.1:40001", AdsAddress("127.0.0.1.1.1", "127.0.0.1", 40001)),
    ],
)
def test_addresses_parse(text: str, expected: AdsAddress) -> None:
    assert parse_address(text) == expected


@pytest.mark.parametrize(
    ("text", "message"),
    [
        ("10.0.0.5", "expected NETID@HOST"),
        ("5.1.2.3.1@10.0.0.5", "not an AMS NetId"),
        ("5.1.2.3.1.256@h", "not an AMS NetId"),
        ("5.1.2.3.1.1@h:0", "TCP port must be"),
    ],
)
def test_bad_addresses_are_refused(text: str, message: str) -> None:
    with pytest.raises(ValueError, match=message):
        parse_address(text)
