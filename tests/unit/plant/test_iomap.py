"""I/O map: loading links, binding them against a runtime and a plant, copying both ways."""

from __future__ import annotations

from pathlib import Path

import pytest

from fakes.config import CONFIG_DIR
from fakes.iomap import IoMap, IoMapError, plant_channel
from fakes.plant import Plant, PlantParams
from tests.unit.plant.fake_runtime import FakeRuntime

CELL_MAP = CONFIG_DIR / "io" / "cellctl.yaml"


def bind(links: list[dict[str, str]]) -> tuple[FakeRuntime, Plant]:
    runtime, plant = FakeRuntime(), Plant(PlantParams())
    IoMap.from_mapping({"links": links}, "test.yaml").bind(runtime, plant)
    return runtime, plant


def test_shipped_map_links_every_process_image_variable() -> None:
    runtime, plant = FakeRuntime(), Plant(PlantParams())
    io = IoMap.from_file(CELL_MAP).bind(runtime, plant)
    assert io.link_count == 8 + 3 * 5 + 3 * 3 + 1


@pytest.mark.parametrize("direct", [True, False])
def test_round_trip_plant_to_plc_and_back(direct: bool) -> None:
    runtime, plant = FakeRuntime(), Plant(PlantParams())
    io = IoMap.from_file(CELL_MAP).bind(runtime, plant, direct=direct)
    assert io.direct_count == (io.link_count if direct else 0)
    plant.outputs.ft.fz = -1234
    plant.outputs.ft.sample_counter = 2**32 - 1
    plant.outputs.axes[2].position = 987_654
    plant.outputs.axes[0].statusword = 0x0250
    plant.estop(True)
    io.plant_to_plc()
    assert runtime.read("GVL_IO.stFtIn.nFz") == -1234
    assert runtime.read("GVL_IO.stFtIn.nSampleCounter") == 2**32 - 1
    assert runtime.read("GVL_IO.aAxisIn[3].nPosition") == 987_654
    assert runtime.read("GVL_IO.aAxisIn[1].nStatusword") == 0x0250
    assert runtime.read("GVL_IO.bEStopOk") is False
    runtime.write("GVL_IO.aAxisOut[2].nControlword", 0x0F)
    runtime.write("GVL_IO.aAxisOut[3].nTargetVelocity", -5000)
    runtime.write("GVL_IO.aAxisOut[3].nModeOfOperation", 9)
    io.plc_to_plant()
    assert plant.drives[1].command.controlword == 0x0F
    assert plant.drives[2].command.target_velocity == -5000
    assert plant.drives[2].command.mode_of_operation == 9
    # Outputs never flow back: PLC inputs written by the program are not copied to the plant.
    runtime.write("GVL_IO.aAxisIn[3].nPosition", 1)
    io.plc_to_plant()
    assert plant.outputs.axes[2].position == 987_654


@pytest.mark.parametrize(
    ("link", "message"),
    [
        ({"plant": "ft.fw", "plc": "GVL_IO.stFtIn.nFx"}, "unknown plant signal 'ft.fw'"),
        ({"plant": "axis4.position", "plc": "GVL_IO.stFtIn.nFx"}, "unknown plant signal"),
        ({"plant": "ft.fx", "plc": "GVL_Nope.nFx"}, "no GVL or PROGRAM 'GVL_Nope'"),
        ({"plant": "ft.fx", "plc": "GVL_IO.stFt.nFx"}, "GVL_IO has no variable 'stFt'"),
        ({"plant": "ft.fx", "plc": "GVL_IO.stFtIn.nFq"}, "no member 'nFq'"),
        ({"plant": "ft.fx", "plc": "GVL_IO.nNotLinked"}, "not in the process image"),
        (
            {"plant": "ft.fx", "plc": "GVL_IO.aAxisOut[1].nTargetVelocity"},
            "must be an input (AT %I*) to link ft.fx, it is AT %Q*",
        ),
        (
            {"plant": "axis1.controlword", "plc": "GVL_IO.aAxisIn[1].nStatusword"},
            "must be an output (AT %Q*)",
        ),
        (
            {"plant": "ft.status", "plc": "GVL_IO.aAxisIn[1].nStatusword"},
            "is UINT (2 bytes); ft.status is UDINT (4 bytes)",
        ),
        ({"plant": "ft.fx", "plc": "GVL_IO.stFtIn"}, "ST_FtInput"),
        ({"plant": "ft.fx", "plc": "GVL_IO.stFtIn[1].nFx"}, "indexing a non-array"),
        ({"plant": "axis1.position", "plc": "GVL_IO.aAxisIn[4].nPosition"}, "index 4 outside 1..3"),
        ({"plant": "axis1.position", "plc": "GVL_IO.aAxisIn[i].nPosition"}, "must be integers"),
        ({"plant": "axis1.position", "plc": "GVL_IO.aAxisIn[1, 1].nPosition"}, "needs 1 index"),
    ],
)
def test_bad_links_are_refused_with_the_reason(link: dict[str, str], message: str) -> None:
    with pytest.raises(IoMapError, match=r"test\.yaml: links\[0\]") as err:
        bind([link])
    assert message in str(err.value)


def test_variable_missing_at_run_time_is_reported() -> None:
    runtime, plant = FakeRuntime(), Plant(PlantParams())
    runtime.model = None  # type: ignore[assignment]
    io = IoMap.from_mapping({"links": [{"plant": "ft.fx", "plc": "GVL_IO.aAxisIn[7].nFx"}]})
    with pytest.raises(IoMapError, match="no PLC variable"):
        io.bind(runtime, plant)


def test_double_links_are_refused() -> None:
    with pytest.raises(IoMapError, match=r"already linked \(test\.yaml: links\[0\]\)"):
        bind(
            [
                {"plant": "ft.fx", "plc": "GVL_IO.stFtIn.nFx"},
                {"plant": "ft.fy", "plc": "gvl_io.stftin.nfx"},
            ]
        )
    with pytest.raises(IoMapError, match=r"axis1\.controlword is already driven"):
        bind(
            [
                {"plant": "axis1.controlword", "plc": "GVL_IO.aAxisOut[1].nControlword"},
                {"plant": "axis1.controlword", "plc": "GVL_IO.aAxisOut[2].nControlword"},
            ]
        )


def test_malformed_map_files(tmp_path: Path) -> None:
    with pytest.raises(IoMapError, match="links: expected a list"):
        IoMap.from_mapping({"links": {"a": 1}})
    with pytest.raises(IoMapError, match="lnks: unknown key"):
        IoMap.from_mapping({"lnks": []})
    with pytest.raises(IoMapError, match=r"links\[1\]: expected a mapping with exactly"):
        IoMap.from_mapping({"links": [{"plant": "ft.fx", "plc": "x"}, {"plant": "ft.fy"}]})
    path = tmp_path / "io.yaml"
    path.write_text("links:\n  - {plant: 3, plc: GVL_IO.bEStopOk}\n", encoding="utf-8")
    with pytest.raises(IoMapError, match="must be strings"):
        IoMap.from_file(path)


def test_plant_channel_directions() -> None:
    plant = Plant(PlantParams())
    assert plant_channel(plant, "axis2.target_velocity").to_plc is False
    assert plant_channel(plant, "axis2.velocity").record is plant.outputs.axes[1]
    assert plant_channel(plant, "estop_ok").iec_type == "BOOL"
