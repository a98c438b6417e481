"""Frames on a plain socket: routing errors, split and coalesced frames, bounds, faults."""

from __future__ import annotations

import socket
import struct
import time
from collections.abc import Callable, Iterator

import pytest

from fakes.ads.codec import (
    AmsHeader,
    ReadRequest,
    ReadWriteRequest,
    WriteRequest,
    decode_data_response,
    decode_device_info,
    decode_result,
    decode_state,
    encode_packet,
    parse_net_id,
)
from fakes.ads.constants import (
    ADSIGRP_SUMUP_READ,
    Command,
)
from fakes.ads.control import ControlClient, ControlError
from fakes.ads.server import AdsServer
from fakes.serve import CellService
from tests.integration.ads.conftest import DoubleTarget, next_net_id
from tests.integration.ads.rawclient import SOURCE_NET_ID, SOURCE_PORT, RawClient
from tests.unit.ads.double import DoubleImage
from tests.unit.ads.test_clock import SimulatedTime


@pytest.fixture
def raw(served: CellService) -> Iterator[RawClient]:
    client = RawClient(served.address, served.server.net_id_text)
    yield client
    client.close()


def test_unknown_net_id_is_refused_with_ams_error_7(raw: RawClient) -> None:
    packet = raw.request(851, Command.READ_STATE, None, target=parse_net_id("1.2.3.4.5.6"))
    assert packet.header.error_code == 0x7
    assert packet.header.state_flags == 0x0005  # ADS command | response (spec: state flags)
    assert packet.header.target_net_id == SOURCE_NET_ID
    assert packet.header.target_port == SOURCE_PORT


def test_unknown_port_is_refused_with_ams_error_6(raw: RawClient) -> None:
    assert raw.request(852, Command.READ_STATE, None).header.error_code == 0x6


def test_unknown_command_and_short_payload(raw: RawClient) -> None:
    assert raw.request(851, 42, None).header.error_code == 0x701
    raw.sock.sendall(raw.frame(851, Command.READ, None))  # read without its 12-byte payload
    packet = raw.receive()
    assert decode_data_response(packet.data) == (0x706, b"")


def test_split_frame_byte_by_byte(raw: RawClient) -> None:
    frame = raw.frame(851, Command.READ_DEVICE_INFO, None)
    for i in range(len(frame)):
        raw.sock.sendall(frame[i : i + 1])
    assert decode_device_info(raw.receive().data)[4] == "Plc30 App"


def test_coalesced_frames_are_answered_in_order(raw: RawClient) -> None:
    frames = [raw.frame(851, Command.READ_STATE, None) for _ in range(3)]
    frames.append(raw.frame(10000, Command.READ_STATE, None))
    raw.sock.sendall(b"".join(frames))
    answers = [raw.receive() for _ in range(4)]
    assert [a.header.invoke_id for a in answers] == [1, 2, 3, 4]
    assert [decode_state(a.data)[1] for a in answers] == [5, 5, 5, 5]


def test_sum_read_reports_per_item_errors(raw: RawClient) -> None:
    items = struct.pack("<III", 0x4040, 0, 4) + struct.pack("<III", 0x1234, 0, 2)
    request = ReadWriteRequest(ADSIGRP_SUMUP_READ, 2, 8 + 6, items)
    packet = raw.request(851, Command.READ_WRITE, request)
    result, data = decode_data_response(packet.data)
    assert result == 0
    assert struct.unpack_from("<II", data) == (0, 0x702)
    assert len(data) == 8 + 6


def test_write_beyond_area_refused(raw: RawClient) -> None:
    packet = raw.request(851, Command.WRITE, WriteRequest(0xF020, 14, b"\0" * 4))
    assert decode_result(packet.data) == 0x705


def test_oversized_frame_closes_only_that_connection(served: CellService) -> None:
    bad = socket.create_connection(served.address, timeout=5)
    bad.sendall(b"\x00\x00" + (1 << 30).to_bytes(4, "little"))
    assert bad.recv(10) == b""
    bad.close()
    good = RawClient(served.address, served.server.net_id_text)
    assert decode_state(good.request(851, Command.READ_STATE, None).data)[1] == 5
    good.close()
    assert served.server.transport_stats.dropped_malformed == 1


def test_ams_header_length_mismatch_closes_connection(served: CellService) -> None:
    client = RawClient(served.address, served.server.net_id_text)
    frame = bytearray(client.frame(851, Command.READ, ReadRequest(0x4040, 0, 4)))
    frame[26:30] = (3).to_bytes(4, "little")
    client.sock.sendall(bytes(frame))
    with pytest.raises(ConnectionError):
        client.receive()
    client.close()


def test_slow_client_is_dropped_and_never_stalls_the_clock() -> None:
    image = DoubleImage()
    server = AdsServer(image, net_id=next_net_id(), queue_bytes=4096)
    with server:
        client = RawClient(server.address, server.net_id_text)
        client.sock.setsockopt(socket.SOL_SOCKET, socket.SO_RCVBUF, 4096)
        note = struct.pack("<IIIIII16s", 0x4040, 0, 64, 3, 0, 0, bytes(16))
        client.sock.sendall(
            encode_packet(
                AmsHeader(server.net_id, 851, SOURCE_NET_ID, SOURCE_PORT, 6, 4, 0, 0, 1), note
            )
        )
        assert client.receive().header.command == 6  # registered; from now on it reads nothing
        cycles = 0
        # The cycles never wait for the client: its queue overflows and it is dropped, within a
        # bounded number of cycles, with every cycle completing.
        while server.transport_stats.dropped_slow == 0 and cycles < 200_000:
            with server.lock:
                image.tick()
                send = server.after_cycle(cycles * 1_000_000)
            if send is not None:
                send()
            cycles += 1
        client.close()
    assert server.transport_stats.dropped_slow == 1
    assert server.plc.notifications.stats.frames_dropped >= 1


def test_control_port_commands(served: CellService) -> None:
    host, port = served.address
    with ControlClient(host, port, served.server.net_id_text) as control:
        assert control.call("step", cycles=25) == 25
        assert served.target.cycles == 25  # type: ignore[attr-defined]
        assert control.call("delay", ms=0) == 0
        assert control.call("state")["system"] == "RUN"
        assert control.call("stats")["service_cycles"] == 25
        assert control.call("overruns") == []  # a stepped clock is never late
        served.clock.overrun_log.append((1_000_000, 1_100_000, 2_600_000))
        assert control.call("overruns") == [[1_000_000, 1_100_000, 2_600_000]]
        with pytest.raises(ControlError, match="unknown command"):
            control.call("explode")
        with pytest.raises(ControlError, match=r"unknown command"):
            control.call("estop")


def test_inject_cli_drop(served: CellService, capsys: pytest.CaptureFixture[str]) -> None:
    from fakes.__main__ import main

    _, port = served.address
    victim = RawClient(served.address, served.server.net_id_text)
    assert victim.request(851, Command.READ_STATE, None).header.error_code == 0
    assert main(["inject", "--port", str(port), "--net-id", served.server.net_id_text, "drop"]) == 0
    assert capsys.readouterr().out.strip() == "2"  # the victim and the inject client itself
    time.sleep(0.3)  # the drop happens just after its answer went out
    with pytest.raises((ConnectionError, OSError)):
        victim.request(851, Command.READ_STATE, None)
    victim.close()


class PacedTarget(DoubleTarget):
    """The double target, noting the time on the service clock's own time base at each cycle."""

    def __init__(self, now_ns: Callable[[], int]) -> None:
        super().__init__()
        self._now_ns = now_ns
        self.started_ns: list[int] = []

    def step(self, cycles: int = 1) -> None:
        self.started_ns.append(self._now_ns())
        super().step(cycles)


def test_stepped_target_service_runs_in_realtime() -> None:
    # The real-time service paces its target by its clock's time base. That base is simulated
    # here (it moves only when the clock sleeps), so what the test sees does not depend on the
    # machine's load: cycle k starts at k ms of it, never earlier (ahead of real time) and at
    # most one sleep's grain later, and a client reads the target's counter meanwhile.
    sim = SimulatedTime()
    target = PacedTarget(sim.monotonic_ns)
    service = CellService(target, net_id=next_net_id(), speed=1.0)
    service.clock._now_ns, service.clock._sleep = sim.monotonic_ns, sim.sleep
    service.clock.backup = False  # (its sleeps would move the simulated base as well)
    with service:
        client = RawClient(service.address, service.server.net_id_text)
        try:
            deadline = time.monotonic() + 60.0  # only against a hang: 200 cycles take no wait
            while len(target.started_ns) < 200 and time.monotonic() < deadline:
                time.sleep(0.001)
            packet = client.request(851, Command.READ, ReadRequest(0x4040, 0, 4))
        finally:
            client.close()
        started = target.started_ns[:200]
    assert len(started) == 200
    assert all(0 <= t - k * 1_000_000 <= 20_000 for k, t in enumerate(started)), started[:5]
    assert service.clock.stats.overruns == 0 and service.clock.stats.skipped_resyncs == 0
    error, data = decode_data_response(packet.data)
    assert error == 0 and struct.unpack("<I", data)[0] >= 200  # GVL_Test.nCounter: one a cycle


class FaultyTarget(DoubleTarget):
    """A target with the cell's fault methods, recording how the service called them."""

    def __init__(self) -> None:
        super().__init__()
        self.calls: list[tuple[str, object]] = []

    def freeze_sensor(self) -> None:
        self.calls.append(("freeze_sensor", None))

    def drive_fault(self, axis: int) -> None:
        self.calls.append(("drive_fault", axis))

    def shift_surface(self, offset_mm: float) -> None:
        self.calls.append(("shift_surface", offset_mm))

    def estop(self) -> None:
        self.calls.append(("estop", None))


def test_plant_faults_reach_the_cell_methods() -> None:
    target = FaultyTarget()
    with CellService(target, net_id=next_net_id(), speed=None) as service:
        host, port = service.address
        with ControlClient(host, port, service.server.net_id_text) as control:
            control.call("freeze-sensor")
            control.call("drive-fault", axis=2)
            control.call("shift-surface", mm=1.5)
            control.call("estop")
            with pytest.raises(ControlError, match="unknown command"):
                control.call("corrupt-sensor")  # this target has no such method
            with pytest.raises(ControlError):
                control.call("drive-fault")  # the axis is missing
    assert target.calls == [
        ("freeze_sensor", None), ("drive_fault", 2), ("shift_surface", 1.5), ("estop", None),
    ]  # fmt: skip
