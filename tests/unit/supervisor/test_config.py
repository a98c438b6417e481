"""cellctl.config: config/cell.yaml targets, the built-in sim target, clear errors."""

from __future__ import annotations

from pathlib import Path

import pytest

from cellctl.config import (
    ADS_TCP_PORT,
    DEFAULT_CELL_CONFIG,
    load_cell_config,
    sim_physics,
    sim_target,
)
from cellctl.errors import ConfigError

REPO = Path(__file__).resolve().parents[3]

REAL = """
targets:
  bench:
    net_id: 5.80.201.232.1.1
    host: 192.168.10.20
    local_net_id: 192.168.10.2.1.1
    servo_lag_s: 0.02
    stiffness_range_n_per_m: [1000, 100000]
  line2:
    net_id: 10.0.0.7.1.1
    host: cx-line2.local
    port: 48899
    servo_lag_s: 0.035
    stiffness_range_n_per_m: [5000, 5000]
    delay_cycles: 2
default_target: bench
"""


def write(tmp_path: Path, text: str) -> Path:
    path = tmp_path / "cell.yaml"
    path.write_text(text)
    return path


def test_the_repository_file_loads_with_sim_as_default() -> None:
    cfg = load_cell_config()
    assert cfg.path == DEFAULT_CELL_CONFIG
    sim = cfg.default_target
    assert sim.name == "sim" and sim.sim
    assert sim.net_id is None and sim.host is None
    assert sim.sim_config == REPO / "config" / "sim.yaml"
    # config/sim.yaml composes the paper cell: tau 60 ms, k_e 19163 N/m
    assert sim.servo_lag_s == pytest.approx(0.060)
    assert sim.stiffness_range_n_per_m == (19163.0, 19163.0)
    assert sim.delay_cycles == 1


def test_real_targets(tmp_path: Path) -> None:
    cfg = load_cell_config(write(tmp_path, REAL))
    bench = cfg.default_target
    assert (bench.name, bench.net_id, bench.host, bench.port) == (
        "bench", "5.80.201.232.1.1", "192.168.10.20", ADS_TCP_PORT,
    )  # fmt: skip
    assert bench.local_net_id == "192.168.10.2.1.1"
    assert bench.servo_lag_s == 0.02 and bench.stiffness_range_n_per_m == (1000.0, 100000.0)
    assert not bench.sim and bench.sim_config is None
    line2 = cfg.target("line2")
    assert (line2.port, line2.local_net_id, line2.delay_cycles) == (48899, None, 2)
    assert cfg.target("sim").sim  # built in, even when the file does not list it


def test_sim_entries_may_override_the_physics(tmp_path: Path) -> None:
    text = f"""
targets:
  sim:
    sim_config: {REPO / "config" / "sim.yaml"}
    stiffness_range_n_per_m: [1000, 19163]
  soft:
    sim: true
    servo_lag_s: 0.02
"""
    cfg = load_cell_config(write(tmp_path, text))
    assert cfg.target("sim").stiffness_range_n_per_m == (1000.0, 19163.0)
    assert cfg.target("soft").servo_lag_s == 0.02 and cfg.target("soft").sim
    assert cfg.default_target.name == "sim"


def test_sim_physics_follows_plant_and_scenario(tmp_path: Path) -> None:
    sim = tmp_path / "sim.yaml"
    sim.write_text("plant: fast-cell\nscenario: soft-1000\n")
    assert sim_physics(sim) == (0.020, 1, (1000.0, 1000.0))
    sim.write_text(
        "plant: fast-cell\n"
        "scenario: {name: k, knee_stiffness_n_per_m: 2500, drive: {delay_cycles: 2}}\n"
    )
    assert sim_physics(sim) == (0.020, 2, (2500.0, 19163.0))
    assert sim_target("x", sim).name == "x"
    sim.write_text("plant: no-such-plant\n")
    with pytest.raises(ConfigError, match=r"plant: no plants/no-such-plant\.yaml"):
        sim_physics(sim)


@pytest.mark.parametrize(
    ("text", "message"),
    [
        ("targets: [a, b]\n", r"cell.yaml: targets: must be a mapping NAME -> fields"),
        ("target: {}\n", r"cell.yaml: target: unknown key \(did you mean 'targets'\?\)"),
        ("default_target: bench\n", r"default_target: no target 'bench'.*targets: sim"),
        (
            "targets:\n  b:\n    net_id: 1.2.3.4.1.1\n    hots: x\n",
            r"targets\.b\.hots: unknown key \(did you mean 'host'\?\)",
        ),
        (
            "targets:\n  b:\n    net_id: 1.2.3.4\n    host: x\n    servo_lag_s: 0.02\n"
            "    stiffness_range_n_per_m: [1, 2]\n",
            r"targets\.b\.net_id: must be an AMS NetId \(6 numbers 0\.\.255 joined by '\.'\), "
            r"got '1\.2\.3\.4'",
        ),
        (
            "targets:\n  b:\n    net_id: 1.2.3.4.1.256\n    host: x\n    servo_lag_s: 0.02\n"
            "    stiffness_range_n_per_m: [1, 2]\n",
            r"targets\.b\.net_id: must be an AMS NetId",
        ),
        (
            "targets:\n  b:\n    net_id: 1.2.3.4.1.1\n    host: x\n",
            r"targets\.b: a real target needs servo_lag_s",
        ),
        (
            "targets:\n  b:\n    net_id: 1.2.3.4.1.1\n    host: x\n    port: 70000\n"
            "    servo_lag_s: 0.02\n    stiffness_range_n_per_m: [1, 2]\n",
            r"targets\.b\.port: must be a TCP port 1\.\.65535",
        ),
        (
            "targets:\n  b:\n    net_id: 1.2.3.4.1.1\n    host: x\n    servo_lag_s: -1\n"
            "    stiffness_range_n_per_m: [1, 2]\n",
            r"targets\.b\.servo_lag_s: must be a time in seconds",
        ),
        (
            "targets:\n  b:\n    net_id: 1.2.3.4.1.1\n    host: x\n    servo_lag_s: 0.02\n"
            "    stiffness_range_n_per_m: [2, 1]\n",
            r"targets\.b\.stiffness_range_n_per_m: must be \[min, max\] in N/m with 0 < min <= max",
        ),
        ("targets:\n  sim:\n    host: x\n", r"targets\.sim\.host: unknown key"),
        ("targets:\n  'bad name':\n    sim: true\n", r"targets\.bad name: a target name is"),
        ("targets: {a: 1\n", r"cell.yaml: not valid YAML"),
    ],
)
def test_errors_name_file_key_and_what_is_allowed(tmp_path: Path, text: str, message: str) -> None:
    with pytest.raises(ConfigError, match=message):
        load_cell_config(write(tmp_path, text))


def test_missing_file_and_unknown_target(tmp_path: Path) -> None:
    with pytest.raises(ConfigError, match="no such file"):
        load_cell_config(tmp_path / "none.yaml")
    cfg = load_cell_config(write(tmp_path, REAL))
    with pytest.raises(ConfigError, match=r"no target 'bnch'.*did you mean 'bench'"):
        cfg.target("bnch")


def test_empty_file_is_sim_only(tmp_path: Path) -> None:
    cfg = load_cell_config(write(tmp_path, "# nothing yet\n"))
    assert list(cfg.targets) == ["sim"] and cfg.default_target.sim


def test_the_presets_cell_yaml_names_exist_and_pass_the_pre_check() -> None:
    from cellctl.declarations import load_declarations
    from cellctl.param_checks import check_block
    from cellctl.presets import load_preset
    from cellctl.stability import LoopPlant

    table = load_declarations()
    for target in load_cell_config().targets.values():
        if target.preset is not None:
            result = check_block(
                load_preset(target.preset, table).block, LoopPlant.from_target(target)
            )
            assert result.ok and not result.warnings, (target.name, result)
