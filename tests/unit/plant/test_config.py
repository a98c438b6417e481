"""Plant, scenario and sim configuration: shipped files load, errors say file, key and rule."""

from __future__ import annotations

from pathlib import Path

import pytest
import yaml

from fakes.config import (
    CONFIG_DIR,
    ConfigError,
    load_plant,
    load_scenario,
    load_sim,
    plant_params,
)


def write(tmp: Path, kind: str, name: str, data: object) -> Path:
    (tmp / kind).mkdir(parents=True, exist_ok=True)
    path = tmp / kind / f"{name}.yaml"
    path.write_text(yaml.safe_dump(data), encoding="utf-8")
    return path


def test_every_shipped_plant_and_scenario_loads() -> None:
    plants = sorted(p.stem for p in (CONFIG_DIR / "plants").glob("*.yaml"))
    scenarios = sorted(p.stem for p in (CONFIG_DIR / "scenarios").glob("*.yaml"))
    assert {"paper-cell", "fast-cell"} <= set(plants)
    assert {"nominal", "surface-low-5mm", "surface-high-5mm", "traverse"} <= set(scenarios)
    for p in plants:
        for s in scenarios:
            params = plant_params(load_plant(p), load_scenario(s))
            assert params.name == f"{p}/{s}"


def test_reference_plants_have_the_control_md_numbers() -> None:
    paper = load_plant("paper-cell")
    fast = load_plant("fast-cell")
    assert paper.drive.tau_s == 0.060
    assert fast.drive.tau_s == 0.020
    for plant in (paper, fast):
        assert plant.drive.delay_cycles == 1
        assert plant.drive.substeps >= 10
        assert plant.surface.stiffness_n_per_m == 19163.0
        assert plant.sensor.noise_force_n == 0.15
        assert plant.sensor.counts_per_n == 1_000_000
        assert plant.drive.increments_per_m == 10_000_000


def test_sim_yaml_resolves_names_and_paths() -> None:
    sim = load_sim(CONFIG_DIR / "sim.yaml")
    assert sim.plant.name == "paper-cell"
    assert sim.plc_project.name == "CellPlc.plcproj"
    assert sim.plc_project.is_absolute()
    assert sim.io_map == (CONFIG_DIR / "io" / "cellctl.yaml").resolve()
    assert sim.ads["host"] == "127.0.0.1"
    assert sim.plc_tasks == ("PlcTask",)  # the cell's task; the test task stays off


def test_sim_plc_tasks_lists_the_tasks_the_cell_runs() -> None:
    assert load_sim({"plc_tasks": "PlcTask, SlowTask"}).plc_tasks == ("PlcTask", "SlowTask")
    with pytest.raises(ConfigError, match="plc_tasks: name at least one task"):
        load_sim({"plc_tasks": " , "})


def test_scenario_moves_surface_and_start_along_the_normal() -> None:
    plant = load_plant("fast-cell")
    low = plant_params(plant, load_scenario("surface-low-5mm"))
    assert low.surface.point_m == pytest.approx((0.0, 0.0, -0.005))
    assert low.start_position_m == pytest.approx((0.0, 0.0, 0.1))
    knee = plant_params(plant, load_scenario("table1-knee"))
    assert knee.surface.knee_stiffness_n_per_m == 2500.0
    traverse = plant_params(plant, load_scenario("traverse"))
    assert traverse.surface.friction_mu == 0.3
    soft = plant_params(plant, load_scenario("soft-1000"))
    assert soft.surface.stiffness_n_per_m == 1000.0


def test_scenario_drive_overrides_apply_to_every_axis() -> None:
    plant = load_plant("paper-cell")
    params = plant_params(plant, load_scenario("robust-delay2"))
    assert [d.delay_cycles for d in params.drives] == [2, 2, 2]
    assert params.drives[2].position_min_m == plant.axes["z"]["position_min_m"]
    accel = plant_params(plant, load_scenario("robust-accel10"))
    assert {d.accel_limit_m_per_s2 for d in accel.drives} == {10.0}
    with pytest.raises(ConfigError, match=r"scenario\.drive\.tau: unknown key"):
        load_sim({"scenario": {"name": "x", "drive": {"tau": 0.1}}})


def test_tilted_surface_from_a_scenario() -> None:
    sim = load_sim(
        {"plant": "paper-cell", "scenario": {"name": "tilt", "surface_normal": [0, 1, 1]}}
    )
    q = 0.5**0.5
    p = sim.plant_params
    assert p.surface.normal == pytest.approx((0.0, q, q))
    assert p.start_position_m == pytest.approx((0.0, 0.1 * q, 0.1 * q))
    with pytest.raises(ConfigError, match="must not be the zero vector"):
        load_sim({"scenario": {"name": "flat", "surface_normal": [0, 0, 0]}})


def test_inline_plant_and_scenario_in_a_mapping() -> None:
    sim = load_sim(
        {
            "plant": "fast-cell",
            "scenario": {
                "name": "tilted-grid",
                "surface_offset_mm": 5.0,
                "start_height_mm": 50.0,
                "stiffness_n_per_m": 3000,
                "seed": 42,
                "friction_mu": 0.3,
            },
        }
    )
    p = sim.plant_params
    assert p.surface.point_m == pytest.approx((0.0, 0.0, 0.005))
    assert p.start_position_m == pytest.approx((0.0, 0.0, 0.05))
    assert p.surface.stiffness_n_per_m == 3000.0
    assert p.sensor.seed == 42
    assert p.surface.friction_mu == 0.3


def test_unknown_key_names_file_key_and_suggests(tmp_path: Path) -> None:
    path = write(tmp_path, "plants", "p", {"name": "p", "surface": {"stifness_n_per_m": 1.0}})
    with pytest.raises(ConfigError) as err:
        load_plant("p", tmp_path)
    msg = str(err.value)
    assert str(path) in msg
    assert "surface.stifness_n_per_m: unknown key" in msg
    assert "did you mean 'stiffness_n_per_m'" in msg
    assert "allowed:" in msg


@pytest.mark.parametrize(
    ("data", "expected"),
    [
        ({"drive": {"tau_s": "fast"}}, "drive.tau_s: expected a number, got str 'fast'"),
        ({"drive": {"tau_s": -0.02}}, "drive.tau_s: must be > 0.0, got -0.02"),
        ({"drive": {"substeps": 5}}, "drive.substeps: must be >= 10, got 5"),
        ({"drive": {"delay_cycles": 1.5}}, "drive.delay_cycles: expected an integer"),
        ({"surface": {"normal": [0, 1]}}, "surface.normal: expected 3 values, got 2"),
        ({"surface": {"friction_mu": 3}}, "surface.friction_mu: must be <= 2.0, got 3.0"),
        ({"sensor": {"bias_n": 1.0}}, "sensor.bias_n: expected a list of 3 numbers"),
        ({"sensor": "ati"}, "sensor: expected a mapping, got str 'ati'"),
        ({"axes": {"w": {}}}, "axes.w: unknown axis; allowed: x, y, z"),
        ({"axes": {"z": {"tau": 1}}}, "axes.z.tau: unknown key"),
        ({"estop_sto_delay_s": True}, "estop_sto_delay_s: expected a number, got bool True"),
    ],
)
def test_wrong_values_are_reported_with_the_rule(
    tmp_path: Path, data: dict[str, object], expected: str
) -> None:
    write(tmp_path, "plants", "p", {"name": "p", **data})
    with pytest.raises(ConfigError, match=r"p\.yaml: ") as err:
        load_plant("p", tmp_path)
    assert expected in str(err.value)


def test_position_limits_must_be_ordered(tmp_path: Path) -> None:
    write(
        tmp_path,
        "plants",
        "p",
        {"name": "p", "axes": {"z": {"position_min_m": 0.2, "position_max_m": 0.1}}},
    )
    write(tmp_path, "scenarios", "s", {"name": "s"})
    with pytest.raises(ConfigError, match=r"axes\.z: position_min_m"):
        plant_params(load_plant("p", tmp_path), load_scenario("s", tmp_path), "p.yaml")


def test_missing_name_unknown_reference_bad_yaml(tmp_path: Path) -> None:
    write(tmp_path, "scenarios", "s", {"surface_offset_mm": 1.0})
    with pytest.raises(ConfigError, match="missing required key"):
        load_scenario("s", tmp_path)
    with pytest.raises(ConfigError, match=r"no plant named 'nope'.*known: \['fast-cell'"):
        load_plant("nope", tmp_path)
    bad = tmp_path / "bad.yaml"
    bad.write_text("name: [unclosed\n", encoding="utf-8")
    with pytest.raises(ConfigError, match="not valid YAML"):
        load_plant(bad)
    listed = tmp_path / "list.yaml"
    listed.write_text("- 1\n", encoding="utf-8")
    with pytest.raises(ConfigError, match="top level must be a mapping"):
        load_plant(listed)
    with pytest.raises(ConfigError, match="cannot read"):
        load_plant(tmp_path / "absent.yaml")


def test_sim_unknown_key_and_inline_errors() -> None:
    with pytest.raises(ConfigError, match="<sim config>: plnat: unknown key; did you mean 'plant'"):
        load_sim({"plnat": "fast-cell"})
    with pytest.raises(ConfigError, match=r"<sim config>: scenario\.surface_offset_mm: expected"):
        load_sim({"scenario": {"name": "x", "surface_offset_mm": "5mm"}})
