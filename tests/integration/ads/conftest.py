"""Fixtures: a served double image (in-process, stepped clock) and pyads connections to it."""

from __future__ import annotations

import itertools
import os
from collections.abc import Iterator

import pyads
import pytest

from fakes.serve import CellService
from tests.unit.ads.double import DoubleImage

# AdsLib maps one NetId to one host:port per process: every server gets its own NetId.
_net_ids = (f"5.{os.getpid() % 250}.{n // 250}.{n % 250}.1.1" for n in itertools.count(1))


def next_net_id() -> str:
    return next(_net_ids)


class DoubleTarget:
    """The double image stepped like a PLC: each cycle increments GVL_Test.nCounter."""

    def __init__(self) -> None:
        self.image = DoubleImage()
        self.cycles = 0

    def step(self, cycles: int = 1) -> None:
        for _ in range(cycles):
            self.image.tick()
            self.cycles += 1


@pytest.fixture
def served() -> Iterator[CellService]:
    service = CellService(DoubleTarget(), net_id=next_net_id(), speed=None)
    with service:
        yield service


def connect(service: CellService, ams_port: int = 851) -> pyads.Connection:
    host, port = service.address
    plc = pyads.Connection(service.server.net_id_text, ams_port, f"{host}:{port}")
    plc.open()
    return plc


@pytest.fixture
def plc(served: CellService) -> Iterator[pyads.Connection]:
    conn = connect(served)
    try:
        yield conn
    finally:
        conn.close()
