"""pyads against the real soft PLC: the fixture ST project loaded, compiled and served."""

from __future__ import annotations

from collections.abc import Iterator
from pathlib import Path

import pyads
import pytest

from fakes.ads import entries
from fakes.ads.constants import ADSIGRP_SYM_DT_INFOBYNAMEEX
from fakes.serve import CellService, RuntimeTarget
from fakes.softplc.runtime import load_project
from tests.integration.ads.conftest import next_net_id

FIXTURE = Path(__file__).parent / "plc_fixture" / "AdsFixture.plcproj"
POSE = (
    ("nCycle", pyads.PLCTYPE_UDINT, 1),
    ("fX", pyads.PLCTYPE_LREAL, 1),
    ("fZ", pyads.PLCTYPE_LREAL, 1),
    ("bValid", pyads.PLCTYPE_BOOL, 1),
    ("nMode", pyads.PLCTYPE_INT, 1),
)


@pytest.fixture
def cell() -> Iterator[CellService]:
    service = CellService(RuntimeTarget(load_project(FIXTURE)), net_id=next_net_id(), speed=None)
    with service:
        yield service


@pytest.fixture
def plc(cell: CellService) -> Iterator[pyads.Connection]:
    host, port = cell.address
    conn = pyads.Connection(cell.server.net_id_text, 851, f"{host}:{port}")
    conn.open()
    yield conn
    conn.close()


def test_program_runs_between_ads_requests(cell: CellService, plc: pyads.Connection) -> None:
    cell.advance(3)
    assert plc.read_by_name("GVL_Fx.nCounter") == 3
    plc.write_by_name("GVL_Fx.fInput", 1.25)
    cell.advance(1)
    assert plc.read_by_name("GVL_Fx.fOutput") == 2.5
    assert plc.read_by_name("GVL_Fx.sName") == "fixture"
    assert plc.read_by_name("GVL_Fx.aHistory")[:4] == [1, 2, 3, 4]


def test_struct_with_pack_mode_1(cell: CellService, plc: pyads.Connection) -> None:
    plc.write_by_name("GVL_Fx.stPose.fZ", -0.5)
    plc.write_by_name("GVL_Fx.stPose.nMode", 7)
    cell.advance(2)
    assert plc.read_structure_by_name("GVL_Fx.stPose", POSE) == {
        "nCycle": 2, "fX": 0.0, "fZ": -0.5, "bValid": True, "nMode": 7,
    }  # fmt: skip


def test_process_image_by_group_and_offset(cell: CellService, plc: pyads.Connection) -> None:
    symbol = cell.target.image.lookup("GVL_Fx.nSensor")
    plc.write(symbol.index_group, symbol.index_offset, 21, pyads.PLCTYPE_DINT)
    cell.advance(1)
    drive = cell.target.image.lookup("GVL_Fx.nDrive")
    assert plc.read(drive.index_group, drive.index_offset, pyads.PLCTYPE_DINT) == 42


def test_symbol_upload_and_data_types(cell: CellService, plc: pyads.Connection) -> None:
    names = [s.name for s in plc.get_all_symbols()]
    assert names == [s.name for s in cell.target.image.symbols()]
    assert "GVL_Fx.stPose" in names
    raw = plc.read_write(
        ADSIGRP_SYM_DT_INFOBYNAMEEX, 0, pyads.PLCTYPE_BYTE * 4096, "ST_Pose", pyads.PLCTYPE_STRING,
        check_length=False,
    )  # fmt: skip
    entry, _ = entries.decode_datatype_entry(bytes(raw))
    assert [(m.name, m.offset) for m in entry.sub_items] == [
        ("nCycle", 0), ("fX", 4), ("fZ", 12), ("bValid", 20), ("nMode", 21),
    ]  # fmt: skip


def test_sum_read_write_on_the_runtime(cell: CellService, plc: pyads.Connection) -> None:
    plc.write_list_by_name({"GVL_Fx.fInput": 4.0, "GVL_Fx.fGain": 0.5})
    cell.advance(1)
    got = plc.read_list_by_name(["GVL_Fx.fOutput", "GVL_Fx.nCounter", "GVL_Fx.stPose.nCycle"])
    assert got == {"GVL_Fx.fOutput": 2.0, "GVL_Fx.nCounter": 1, "GVL_Fx.stPose.nCycle": 1}
