"""``cellctl commission servo-lag | stiffness`` end to end: ``python -m fakes serve`` (fast-cell,
the tool 6 mm above the part) as a named target of a cell.yaml, over ADS; the plant's values
recovered, cell.yaml written only when confirmed, the stiffness run logged to MCAP (and the log
fitted again by ``cellctl stiffness fit``), a setup beyond the limits refused by the PLC."""

from __future__ import annotations

import json
from collections.abc import Iterator
from pathlib import Path

import pytest
import yaml

from tests.integration.supervisor.conftest import REPO, ServedCell, cellctl, serve

pytestmark = [pytest.mark.slow, pytest.mark.timeout(300)]

TAU_S = 0.020  # fast-cell
K_E_N_PER_M = 19163.0


@pytest.fixture(scope="module")
def served(tmp_path_factory: pytest.TempPathFactory) -> Iterator[ServedCell]:
    sim = tmp_path_factory.mktemp("sim") / "sim.yaml"
    sim.write_text(
        yaml.safe_dump(
            {
                "plant": "fast-cell",
                "scenario": {"name": "commission", "start_height_mm": 6.0, "seed": 4},
                "plc_project": str(REPO / "plc/CellCtl/CellPlc/CellPlc.plcproj"),
                "io_map": str(REPO / "config/io/cellctl.yaml"),
            }
        )
    )
    cell = serve(config=sim)
    try:
        yield cell
    finally:
        cell.stop()


def _configs(tmp_path: Path, served: ServedCell) -> Path:
    """A cell.yaml naming the served cell as a real target ``rig``."""
    cell = tmp_path / "cell.yaml"
    cell.write_text(
        "# the cells\ntargets:\n  rig:\n"
        f"    net_id: {served.net_id}\n    host: {served.host}\n    port: {served.port}\n"
        "    servo_lag_s: 0.06   # a guess\n    stiffness_range_n_per_m: [1000, 100000]\n"
    )
    return cell


def test_servo_lag_is_measured_and_written_with_yes(tmp_path: Path, served: ServedCell) -> None:
    cell = _configs(tmp_path, served)
    out = cellctl("commission", "servo-lag", "--axis", "z", "--pairs", "2", "--yes", "--json",
                  "--target", "rig", "--cell-config", str(cell))  # fmt: skip
    assert out.returncode == 0, out.stderr
    result = json.loads(out.stdout)
    assert result["tau_s"] == pytest.approx(TAU_S, rel=0.05)
    assert result["delay_s"] == pytest.approx(0.001)
    assert result["model"] == "first-order"
    assert result["proposed"] == {"fTauHat": round(result["tau_s"], 4)}
    assert result["cell_config"]["written"] is True
    target = yaml.safe_load(cell.read_text())["targets"]["rig"]
    assert target["servo_lag_s"] == pytest.approx(TAU_S, rel=0.05)
    assert target["delay_cycles"] == 1
    assert "# the cells\n" in cell.read_text() and "  # a guess" in cell.read_text()


def test_stiffness_is_logged_and_not_written_without_confirmation(
    tmp_path: Path, served: ServedCell
) -> None:
    cell = _configs(tmp_path, served)
    before = cell.read_text()
    log = tmp_path / "stiffness.mcap"
    out = cellctl("commission", "stiffness", "--json", "--log", str(log),
                  "--target", "rig", "--cell-config", str(cell))  # fmt: skip
    assert out.returncode == 0, out.stderr
    result = json.loads(out.stdout)
    assert result["stiffness_n_per_m"] == pytest.approx(K_E_N_PER_M, rel=0.02)
    assert len(result["points"]) >= 8
    assert result["cell_config"]["written"] is False  # no --yes, no terminal to ask
    k_min, k_max = result["cell_config"]["values"]["stiffness_range_n_per_m"]
    assert (k_min, k_max) == (
        result["proposed"]["fStiffnessMin"],
        result["proposed"]["fStiffnessMax"],
    )
    assert k_min == pytest.approx(0.5 * K_E_N_PER_M, rel=0.02)
    assert k_max == pytest.approx(1.5 * K_E_N_PER_M, rel=0.02)
    assert cell.read_text() == before
    info = cellctl("log", "info", str(log))
    assert info.returncode == 0 and "COMMISSION" in info.stdout, info.stdout
    fitted = cellctl("stiffness", "fit", str(log), "--json")
    assert fitted.returncode == 0, fitted.stderr
    assert json.loads(fitted.stdout)["k_e_n_per_m"] == pytest.approx(K_E_N_PER_M, rel=0.02)


def test_a_setup_beyond_the_limits_is_refused_by_the_plc(
    tmp_path: Path, served: ServedCell
) -> None:
    cell = _configs(tmp_path, served)
    log = str(tmp_path / "x.mcap")
    out = cellctl("commission", "stiffness", "--force-max", "100", "--log", log,
                  "--target", "rig", "--cell-config", str(cell))  # fmt: skip
    assert out.returncode == 1
    assert "COMMISSION_SETUP" in out.stderr and "Traceback" not in out.stderr, out.stderr
    bad = cellctl("commission", "servo-lag", "--step-time", "0", "--target", "sim")
    assert bad.returncode == 2 and "--step-time must be > 0" in bad.stderr
