"""drivers.netft against the fake Net F/T over loopback UDP and HTTP.

Each stream is a bounded count of records whose datagrams all fit the client's receive buffer,
so the only loss is the injected one and the counts must match the fake's ground truth exactly.
"""

from __future__ import annotations

import time
from collections.abc import Iterator
from contextlib import contextmanager

import pytest

from drivers.netft import Command, NetFtClient, Reading, StatusKind
from fakes.netft import FixedLoad, NetFtBox, NetFtServer, PlantSensor, WireFaults
from fakes.plant import SensorParams

DRAIN_S = 0.02  # once the fake has sent everything: the socket is empty after this long
FORCE_ATOL_N = 1e-6  # counts are integers: 1e6 counts per N leave 1e-6 N of rounding


@contextmanager
def served(box: NetFtBox) -> Iterator[NetFtClient]:
    with NetFtServer(box) as server:
        host, rdt = server.rdt_address
        with NetFtClient(host, rdt, server.http_address[1]) as client:
            client.read_calibration()
            client.server = server  # type: ignore[attr-defined]
            yield client


def stream(client: NetFtClient, count: int, *, buffered: bool = False) -> list[Reading]:
    """A bounded stream, read to the end: the fake has sent all of it (on loopback a sent
    datagram is already queued at the receiver), then the socket is drained."""
    server: NetFtServer = client.server  # type: ignore[attr-defined]
    requests = len(server.box.requests)
    client.start(count, buffered=buffered)
    got: list[Reading] = []
    deadline = time.monotonic() + 10.0
    while time.monotonic() < deadline and (
        len(server.box.requests) == requests or not server.drained()
    ):
        got.extend(client.receive(0.05) or [])
    assert server.drained(), "the fake did not finish its stream within 10 s"
    while (batch := client.receive(DRAIN_S)) is not None:
        got.extend(batch)
    return got


def wait_for(predicate: object, what: str) -> None:
    deadline = time.monotonic() + 5.0
    while time.monotonic() < deadline:
        if predicate():  # type: ignore[operator]
            return
        time.sleep(0.01)
    pytest.fail(f"the fake never saw {what}")


@pytest.mark.parametrize("buffered", [False, True], ids=["realtime", "buffered"])
def test_injected_loss_reordering_and_duplication_are_counted_exactly(buffered: bool) -> None:
    faults = WireFaults(drop={3, 9, 10}, duplicate={5, 12}, reorder={7, 14})
    box = NetFtBox(FixedLoad((1.0, -2.0, 30.0)), rdt_rate_hz=20_000, buffer_size=8, faults=faults)
    count = 160 if buffered else 40
    per = 8 if buffered else 1
    with served(box) as client:
        got = stream(client, count, buffered=buffered)
        t = client.tracker
    assert (box.stats.dropped, box.stats.duplicated, box.stats.reordered) == (
        3 * per,
        2 * per,
        2 * per,
    )
    assert t.lost == 3 * per
    assert t.duplicates == 2 * per
    assert t.reordered == 2 * per
    assert len(got) == t.unique == count - 3 * per
    assert len({r.rdt_sequence for r in got}) == len(got)  # each record delivered once
    assert all(r.force_n == pytest.approx((1.0, -2.0, 30.0), abs=FORCE_ATOL_N) for r in got)


def test_random_faults_match_the_fakes_ground_truth() -> None:
    faults = WireFaults(drop_rate=0.05, duplicate_rate=0.05, reorder_rate=0.05, seed=7)
    box = NetFtBox(FixedLoad(), rdt_rate_hz=20_000, faults=faults)
    with served(box) as client:
        got = stream(client, 600)
        t = client.tracker
    s = box.stats
    assert s.dropped > 0 and s.duplicated > 0 and s.reordered > 0
    assert t.lost_against(600) == s.dropped
    assert t.duplicates == s.duplicated
    assert t.reordered == s.reordered
    assert len(got) == 600 - s.dropped


def test_gaps_across_the_sequence_wrap() -> None:
    start = (1 << 32) - 20
    box = NetFtBox(
        FixedLoad(),
        rdt_rate_hz=20_000,
        initial_rdt_sequence=start,
        faults=WireFaults(drop={19, 20, 21}, reorder={18}, duplicate={22}),
    )
    with served(box) as client:
        got = stream(client, 50)
        t = client.tracker
    seqs = [r.rdt_sequence for r in got]
    assert (1 << 32) - 2 in seqs and 2 in seqs
    assert not {(1 << 32) - 1, 0, 1} & set(seqs)
    assert (t.lost, t.reordered, t.duplicates) == (3, 1, 1)


def test_saturation_is_decoded_first() -> None:
    box = NetFtBox(FixedLoad((400.0, 0.0, 0.0)), rdt_rate_hz=20_000)  # Fx range is ±330 N
    with served(box) as client:
        got = stream(client, 10)
    assert len(got) == 10
    assert all(r.status.kind is StatusKind.SATURATED and r.status.word == 0x80020000 for r in got)
    assert got[0].force_n[0] == pytest.approx(330.0)
    assert not got[0].status.ok


def test_injected_saturation_and_status_faults() -> None:
    faults = WireFaults(saturate=True)
    box = NetFtBox(FixedLoad((1.0, 0.0, 0.0)), rdt_rate_hz=20_000, faults=faults)
    with served(box) as client:
        assert {r.status.kind for r in stream(client, 5)} == {StatusKind.SATURATED}
        faults.saturate, faults.status_word = False, 0x80010000
        latched = stream(client, 5)
        faults.status_word = 0x80000004
        failed = stream(client, 5)
    assert {r.status.kind for r in latched} == {StatusKind.WARNING}
    assert all(r.status.ok for r in latched)
    assert {r.status.kind for r in failed} == {StatusKind.ERROR}


def test_the_plant_sensor_model_feeds_the_box_in_its_calibration() -> None:
    params = SensorParams(
        counts_per_n=250_000.0,
        counts_per_nm=400_000.0,
        noise_force_n=0.0,
        noise_torque_nm=0.0,
        tool_mass_kg=1.0,
        sample_rate_hz=2000.0,
    )
    box = NetFtBox(PlantSensor(params, lambda: (500.0, 0.0, 20.0)), rdt_rate_hz=2000.0)
    with served(box) as client:
        assert client.calibration is not None
        assert client.calibration.counts_per_force == 250_000.0
        got = stream(client, 20)
    assert len(got) == 20
    # 500 N lateral exceeds the ±330 N range: the model clips and flags saturation
    assert all(r.status.kind is StatusKind.SATURATED for r in got)
    assert got[0].force_n[0] == pytest.approx(330.0, abs=1e-5)
    assert got[0].force_n[2] == pytest.approx(20.0 - 9.80665, abs=1e-5)
    ft = [r.ft_sequence for r in got]
    assert ft == list(range(ft[0], ft[0] + 20))  # the model's sample counter, one per record


def test_units_and_counts_come_from_the_box_not_from_a_constant() -> None:
    src = FixedLoad(
        (44.482216152605, 0.0, -4.4482216152605), counts_per_force=123_456.0, force_unit="lbf"
    )
    box = NetFtBox(src, rdt_rate_hz=20_000)
    with served(box) as client:
        got = stream(client, 3)
    assert got[0].force_n == pytest.approx((44.482216152605, 0.0, -4.4482216152605), rel=1e-5)


def test_bias_zeroes_the_present_load() -> None:
    box = NetFtBox(FixedLoad((3.0, -4.0, 12.0)), rdt_rate_hz=20_000)
    with served(box) as client:
        before = stream(client, 3)
        client.bias()
        after = stream(client, 3)
    assert before[0].force_n == pytest.approx((3.0, -4.0, 12.0))
    assert all(r.force_n == pytest.approx((0.0, 0.0, 0.0), abs=FORCE_ATOL_N) for r in after)


def test_stop_is_sent_on_exit_even_after_an_error() -> None:
    box = NetFtBox(FixedLoad(), rdt_rate_hz=1000.0)
    with NetFtServer(box) as server:
        host, rdt = server.rdt_address
        with (
            pytest.raises(RuntimeError, match="boom"),
            NetFtClient(host, rdt, server.http_address[1]) as c,
        ):
            c.start(0)  # endless
            wait_for(lambda: box.stream.active, "the start request")
            raise RuntimeError("boom")
        wait_for(lambda: not box.stream.active, "a stop request")
    assert box.requests[0] == (Command.START_REALTIME, 0)
    assert box.requests[-1] == (Command.STOP, 0)


def test_a_malformed_request_is_ignored_by_the_fake() -> None:
    box = NetFtBox(FixedLoad(), rdt_rate_hz=20_000)
    box.handle_request(b"\x43\x21\x00\x02\x00\x00\x00\x01")
    box.handle_request(b"short")
    assert box.rejected == 2 and not box.stream.active and box.requests == []
