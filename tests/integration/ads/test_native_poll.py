"""The native front end's polling for a client's next request (``fakes.ads.native``, POLL_NS).

A link polls its socket after an answer only while its client sent the request before within
the window; a request that comes later, or never, ends the poll in a wait (recv), and every
request is answered all the same. The windows here are long (milliseconds) against the gaps
they are tested with, so that nothing depends on the machine's speed.
"""

from __future__ import annotations

import struct
import time
from collections.abc import Iterator

import pytest

from fakes.ads import native
from fakes.ads.codec import ReadRequest, ReadWriteRequest, decode_data_response
from fakes.ads.constants import ADSIGRP_SYM_HNDBYNAME, ADSIGRP_SYM_VALBYHND, Command
from fakes.serve import CellService
from tests.integration.ads.conftest import DoubleTarget, next_net_id
from tests.integration.ads.rawclient import RawClient


def _service(monkeypatch: pytest.MonkeyPatch, window_us: int) -> CellService:
    monkeypatch.setenv(native.ENV_POLL, str(window_us))
    return CellService(DoubleTarget(), net_id=next_net_id(), speed=None)


@pytest.fixture
def client_of() -> Iterator[list[RawClient]]:
    clients: list[RawClient] = []
    yield clients
    for client in clients:
        client.close()


def _counter_reader(service: CellService, clients: list[RawClient]) -> tuple[RawClient, bytes]:
    """A raw client of ``service`` and the frame that reads GVL_Test.nCounter by handle."""
    client = RawClient(service.address, service.server.net_id_text)
    clients.append(client)
    request = ReadWriteRequest(ADSIGRP_SYM_HNDBYNAME, 0, 4, b"GVL_Test.nCounter\0")
    code, data = decode_data_response(client.request(851, Command.READ_WRITE, request).data)
    assert code == 0
    handle = struct.unpack("<I", data)[0]
    return client, client.frame(851, Command.READ, ReadRequest(ADSIGRP_SYM_VALBYHND, handle, 4))


def _read(client: RawClient, frame: bytes) -> int:
    client.sock.sendall(frame)
    code, data = decode_data_response(client.receive().data)
    assert code == 0
    return int(struct.unpack("<I", data)[0])


def _reads(client: RawClient, frame: bytes, count: int) -> list[int]:
    """``count`` reads back to back."""
    return [_read(client, frame) for _ in range(count)]


def _polls(service: CellService) -> tuple[int, int]:
    return service.server.native_polls


def test_a_client_reading_back_to_back_is_polled_for(
    monkeypatch: pytest.MonkeyPatch, client_of: list[RawClient]
) -> None:
    with _service(monkeypatch, 10_000) as service:
        client, frame = _counter_reader(service, client_of)
        service.advance(5)
        values = _reads(client, frame, 200)
        polls, hits = _polls(service)
        assert values == [5] * 200
        assert service.server.native_requests >= 200
        # The first answers set the link's gap; from then on each request came while polling.
        assert hits >= 150 and polls >= hits
        assert service.stats()["native_polls"] == [polls, hits]


def test_a_client_that_pauses_is_not_polled_for(
    monkeypatch: pytest.MonkeyPatch, client_of: list[RawClient]
) -> None:
    with _service(monkeypatch, 2_000) as service:
        client, frame = _counter_reader(service, client_of)
        for k in range(8):
            service.advance(1)
            assert _read(client, frame) == k + 1
            time.sleep(0.02)  # ten windows
        assert _polls(service) == (0, 0)


def test_a_poll_that_runs_out_ends_in_a_wait_and_the_request_is_answered(
    monkeypatch: pytest.MonkeyPatch, client_of: list[RawClient]
) -> None:
    with _service(monkeypatch, 5_000) as service:
        client, frame = _counter_reader(service, client_of)
        _reads(client, frame, 5)
        time.sleep(0.1)  # the link polls 5 ms after the last answer, then waits in recv
        polls, hits = _polls(service)
        assert hits >= 3 and polls >= hits + 1  # the last poll ran out
        service.advance(7)
        assert _read(client, frame) == 7
        # Answered from the wait; the long gap stopped polling after it.
        assert _polls(service) == (polls, hits)
        _reads(client, frame, 5)  # back to back: polling again
        assert _polls(service)[1] >= hits + 3


def test_without_a_window_no_link_polls(
    monkeypatch: pytest.MonkeyPatch, client_of: list[RawClient]
) -> None:
    with _service(monkeypatch, 0) as service:
        assert service.server.front is not None and service.server.front.poll_ns == 0
        client, frame = _counter_reader(service, client_of)
        assert _reads(client, frame, 50) == [0] * 50
        assert _polls(service) == (0, 0)


def test_a_client_that_closes_while_polled_for_is_let_go(
    monkeypatch: pytest.MonkeyPatch, client_of: list[RawClient]
) -> None:
    with _service(monkeypatch, 10_000) as service:
        client, frame = _counter_reader(service, client_of)
        _reads(client, frame, 20)
        client.close()  # in the middle of a poll
        deadline = time.monotonic() + 5.0
        while service.server.connection_count() and time.monotonic() < deadline:
            time.sleep(0.01)
        assert service.server.connection_count() == 0
        # A new client is served as before.
        other, other_frame = _counter_reader(service, client_of)
        assert _read(other, other_frame) == 0


def test_two_clients_back_to_back_are_both_answered_in_order(
    monkeypatch: pytest.MonkeyPatch, client_of: list[RawClient]
) -> None:
    # One link polls at a time: the other waits in recv, and neither loses a request.
    with _service(monkeypatch, 10_000) as service:
        first, first_frame = _counter_reader(service, client_of)
        second, second_frame = _counter_reader(service, client_of)
        for k in range(100):
            if k % 10 == 0:
                service.advance(1)
            assert _read(first, first_frame) == _read(second, second_frame) == 1 + k // 10
        assert _polls(service)[1] > 0


def test_the_window_is_bounded(monkeypatch: pytest.MonkeyPatch) -> None:
    front = native.front_end(b"\x05\x01\x02\x03\x01\x01")
    assert front is not None and front.poll_ns == native.POLL_NS
    for bad in (-1, 10_000_001):
        with pytest.raises(ValueError, match="0 to 10 ms"):
            front.set_poll(bad)
    monkeypatch.setenv(native.ENV_POLL, "250")
    assert native.poll_window_ns() == 250_000
    monkeypatch.setenv(native.ENV_POLL, " 0 ")
    assert native.poll_window_ns() == 0
    monkeypatch.setenv(native.ENV_POLL, "")
    assert native.poll_window_ns() == native.POLL_NS
    monkeypatch.setenv(native.ENV_POLL, "10001")
    with pytest.raises(ValueError, match="CELLCTL_ADS_POLL_US"):
        native.poll_window_ns()
