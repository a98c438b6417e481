"""cellctl.declarations (blark on the plc/ sources) against the soft PLC's own memory layout.

The soft PLC lays out the loaded program as TwinCAT does and serves the result as its data-type
table (what an ADS data-type upload returns): every struct's size and every member's offset,
size, type and comment, every enum's base type and values must be the same as the table the
supervisor builds from the sources. So must the declared initial values of ST_Params (what the
PLC starts with) and the project version.
"""

from __future__ import annotations

from typing import Any

import pytest

from cellctl.declarations import load_declarations, plc_version
from cellctl.param_checks import CYCLE_S
from cellctl.params import ParamBlock
from drivers.plc_types import PlcTypeTable
from tests.conftest import PLC_PROJECT

ADS_STRUCTS = ("ST_Params", "ST_Sample", "ST_Status", "ST_Command")


@pytest.fixture(scope="module")
def runtime() -> Any:
    from fakes.softplc import load_project

    return load_project(PLC_PROJECT)


@pytest.fixture(scope="module")
def table() -> PlcTypeTable:
    return load_declarations()


def test_every_declared_struct_and_enum_is_read(table: PlcTypeTable) -> None:
    duts = {p.stem for p in (PLC_PROJECT.parent / "DUTs").glob("*.TcDUT")}
    assert set(table.structs) | set(table.enums) == duts
    for name in ADS_STRUCTS:
        assert name in table.structs


@pytest.mark.parametrize("name", sorted(p.stem for p in (PLC_PROJECT.parent / "DUTs").glob("ST_*")))
def test_struct_layout_matches_the_soft_plc(runtime: Any, table: PlcTypeTable, name: str) -> None:
    plc = runtime.image.data_type(name)
    ours = table.struct(name)
    assert ours.size == plc.size
    assert [m.name for m in ours.members] == [m.name for m in plc.members]
    for mine, theirs in zip(ours.members, plc.members, strict=True):
        assert (mine.offset, mine.size) == (theirs.offset, theirs.size), mine.name
        assert mine.type_name == theirs.type_name, mine.name
        assert mine.comment == theirs.comment, mine.name


@pytest.mark.parametrize("name", sorted(p.stem for p in (PLC_PROJECT.parent / "DUTs").glob("E_*")))
def test_enum_matches_the_soft_plc(runtime: Any, table: PlcTypeTable, name: str) -> None:
    plc = runtime.image.data_type(name)
    ours = table.enum(name)
    assert ours.base_type == plc.base_type
    assert list(ours.values.items()) == list(plc.enum_values)


def test_param_defaults_are_what_the_plc_starts_with(runtime: Any, table: PlcTypeTable) -> None:
    runtime.reset()
    assert ParamBlock.defaults(table).to_plc() == runtime.read("GVL_Ads.stParams")


def test_version_and_cycle_time(runtime: Any) -> None:
    runtime.reset()
    assert plc_version() == runtime.read("GVL_Ads.sVersion")
    assert runtime.read("GVL_Const.cCycleTime") == CYCLE_S


def test_array_of_structs_size(runtime: Any, table: PlcTypeTable) -> None:
    # the sample ring buffer: 2048 x ST_Sample, packed (what a batched read by size relies on)
    sym = runtime.image.lookup("GVL_Ads.aSamples")
    assert sym.size == 2048 * table.struct("ST_Sample").size
