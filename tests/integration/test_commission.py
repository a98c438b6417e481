"""Both commissioning measurements recover the simulated plant's true values (issue 8): the servo
lag within 5 % and the contact stiffness within 2 %, on the two reference plants and on plants
with other values (plant overrides merged as the sweeps do: other lags, a second-order drive, a
longer delay, a heavier tool, other stiffnesses, the Table I knee). The real PLC program runs in
the in-process cell; the supervisor's own commissioning code drives it through the contract.
"""

from __future__ import annotations

from typing import Any

import pytest
import yaml

from cellctl import commissioning
from cellctl.stream import SampleStream
from fakes.cell import Cell
from scripts.cell_driver import CONFIG_DIR, IO_MAP, PLC_PROJECT, CellDriver, take_fresh_runtime
from scripts.sweep_grid import deep_merge

pytestmark = [pytest.mark.slow, pytest.mark.timeout(600)]

TAU_REL = 0.05  # issue 8: servo lag within 5 %
K_REL = 0.02  # ... stiffness within 2 %


def _driver(plant: str, overrides: dict[str, Any], start_height_mm: float) -> CellDriver:
    base = yaml.safe_load((CONFIG_DIR / "plants" / f"{plant}.yaml").read_text())
    sim = {
        "plant": deep_merge(base, overrides),
        "scenario": {"name": "commission", "start_height_mm": start_height_mm, "seed": 5},
        "plc_project": str(PLC_PROJECT),
        "io_map": IO_MAP,
    }
    return CellDriver(Cell.from_config(sim, base_dir=CONFIG_DIR, runtime=take_fresh_runtime()))


def _true_drive(drv: CellDriver, axis: str = "z") -> tuple[float, int, str]:
    p = drv.cell.config.plant_params.drives["xyz".index(axis)]
    return p.tau_s, p.delay_cycles, p.model


LAG_CASES = {
    "paper-cell": ("paper-cell", {}),
    "fast-cell": ("fast-cell", {}),
    "tau35-second-order": (
        "fast-cell",
        {"drive": {"tau_s": 0.035, "model": "second-order", "damping_ratio": 0.6}},
    ),
    "tau90-delay3-heavy-tool": (
        "paper-cell",
        {"drive": {"tau_s": 0.09, "delay_cycles": 3}, "sensor": {"tool_mass_kg": 2.0}},
    ),
    "tau12-accel-limited": ("fast-cell", {"drive": {"tau_s": 0.012, "accel_limit_m_per_s2": 2.0}}),
    "x-axis-tau30": ("fast-cell", {"axes": {"x": {"tau_s": 0.03}}}),
}


@pytest.mark.parametrize("case", list(LAG_CASES))
def test_servo_lag_recovers_the_drive(case: str) -> None:
    plant, overrides = LAG_CASES[case]
    drv = _driver(plant, overrides, start_height_mm=50.0)
    axis = "x" if case.startswith("x-") else "z"
    tau, delay, model = _true_drive(drv, axis)
    stream = SampleStream(drv.cell, drv.types)
    report = commissioning.servo_lag(drv.client, stream, axis=axis, setup={"fStepTime": 0.3})
    fit = report.fit.best
    assert fit.tau_s == pytest.approx(tau, rel=TAU_REL), report.fit.text()
    assert fit.delay_cycles == delay, report.fit.text()
    assert fit.model == model, report.fit.text()
    assert drv.state() == "ARMED"  # back where it started, ready for the next
    assert report.measurement.lost == 0


K_CASES = {
    "paper-cell": ("paper-cell", {}),
    "fast-cell": ("fast-cell", {}),
    "soft-3000": ("fast-cell", {"surface": {"stiffness_n_per_m": 3000}}),
    "stiff-50000-second-order": (
        "fast-cell",
        {"surface": {"stiffness_n_per_m": 50000}, "drive": {"model": "second-order"}},
    ),
    "table1-knee": ("paper-cell", {"surface": {"knee_stiffness_n_per_m": 2500}}),
}


@pytest.mark.parametrize("case", list(K_CASES))
def test_stiffness_recovers_the_surface(case: str) -> None:
    plant, overrides = K_CASES[case]
    drv = _driver(plant, overrides, start_height_mm=6.0)
    surface = drv.cell.config.plant_params.surface
    # as after the servo-lag measurement: the press speed between points follows fTauHat
    drv.commit_params({"fTauHat": _true_drive(drv)[0]})
    stream = SampleStream(drv.cell, drv.types)
    report = commissioning.stiffness(drv.client, stream)
    assert report.fit.k_e_n_per_m == pytest.approx(surface.stiffness_n_per_m, rel=K_REL), (
        report.fit.text()
    )
    if surface.knee_stiffness_n_per_m is not None:
        assert report.fit.knee is not None, report.fit.text()
        assert report.fit.knee.stiffness_below_n_per_m == pytest.approx(
            surface.knee_stiffness_n_per_m, rel=0.05
        )
        assert report.range_n_per_m[0] < report.range_n_per_m[1]
    else:
        assert report.fit.knee is None, report.fit.text()
    assert drv.state() == "IDLE"  # retracted
    assert max(report.force_n) <= 20.0 + 1.0  # fForceMax, overrun by less than a step
    assert len(report.force_n) >= 8
    assert drv.cell.plant.normal_force_n == 0.0  # off the surface
