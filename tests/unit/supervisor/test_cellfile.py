"""Measured values go into cell.yaml in place: the target's lines change, nothing else does."""

from __future__ import annotations

from pathlib import Path

import pytest

from cellctl.cellfile import set_target_fields
from cellctl.config import DEFAULT_SIM_CONFIG, load_cell_config
from cellctl.errors import ConfigError

TEXT = f"""# The cells (a comment that must stay)
targets:
  sim:
    sim: true
    sim_config: {DEFAULT_SIM_CONFIG}   # absolute here
    preset: guarded-paper-cell

  cx5130:
    net_id: 5.80.201.232.1.1
    host: 192.168.10.20
    servo_lag_s: 0.020          # from commissioning
    stiffness_range_n_per_m: [1000, 100000]
  # old:
  #   servo_lag_s: 0.5

# default_target: cx5130
"""


def test_replaces_and_adds_lines_of_one_target_only(tmp_path: Path) -> None:
    path = tmp_path / "cell.yaml"
    path.write_text(TEXT)
    set_target_fields(path, "cx5130", {"servo_lag_s": 0.0213, "delay_cycles": 2})
    set_target_fields(path, "sim", {"stiffness_range_n_per_m": (2500.0, 19163.0)})
    new = path.read_text()
    assert "    servo_lag_s: 0.0213          # from commissioning\n" in new
    assert "    stiffness_range_n_per_m: [1000, 100000]\n    delay_cycles: 2\n" in new
    assert "    preset: guarded-paper-cell\n    stiffness_range_n_per_m: [2500.0, 19163.0]\n" in new
    assert (
        new.replace("0.0213", "0.020")
        .replace("    delay_cycles: 2\n", "")
        .replace("    stiffness_range_n_per_m: [2500.0, 19163.0]\n", "")
        == TEXT
    )  # every other line as it was
    cell = load_cell_config(path)
    assert cell.target("cx5130").servo_lag_s == 0.0213
    assert cell.target("cx5130").delay_cycles == 2
    assert cell.target("sim").stiffness_range_n_per_m == (2500.0, 19163.0)
    assert not list(tmp_path.glob(".*.tmp"))


def test_refuses_what_it_cannot_write_and_keeps_the_file(tmp_path: Path) -> None:
    path = tmp_path / "cell.yaml"
    path.write_text(TEXT)
    with pytest.raises(ConfigError, match=r"no target 'cx9000'.*add targets\.cx9000 first"):
        set_target_fields(path, "cx9000", {"servo_lag_s": 0.02})
    with pytest.raises(ConfigError, match="servo_lag_s: must be a time in seconds"):
        set_target_fields(path, "cx5130", {"servo_lag_s": 20.0})  # the checks of cellctl.config
    assert path.read_text() == TEXT
    flow = tmp_path / "flow.yaml"
    flow.write_text("targets:\n  rig: {net_id: 1.2.3.4.1.1, host: h}\n")
    with pytest.raises(ConfigError, match="one line"):
        set_target_fields(flow, "rig", {"servo_lag_s": 0.02})
    with pytest.raises(ConfigError, match="cannot read"):
        set_target_fields(tmp_path / "missing.yaml", "sim", {"servo_lag_s": 0.02})
