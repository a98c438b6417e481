"""cellctl.stability: the contact-loop pre-check against the paper, docs/control.md and physics.

The presets run on the reference plants they are tuned for (config/plants/): paper-cell
(tau 60 ms, k_e 19163 N/m) and fast-cell (tau 20 ms, k_e 1000..19163 N/m).
"""

from __future__ import annotations

import itertools
import math

import numpy as np
import pytest

from cellctl.config import load_cell_config
from cellctl.declarations import load_declarations
from cellctl.presets import load_preset
from cellctl.stability import WARN_DAMPING, LoopPlant, contact_loop, stability_issues

TABLE = load_declarations()
PAPER_CELL = LoopPlant(0.060, (19163.0, 19163.0))
FAST_CELL = LoopPlant(0.020, (1000.0, 19163.0))
PLANTS = {"paper-cell": PAPER_CELL, "fast-cell": FAST_CELL}


def issues(preset: str) -> list[tuple[str, str]]:
    p = load_preset(preset, TABLE)
    assert p.plant is not None
    return [(i.severity, i.reason) for i in stability_issues(p.block, PLANTS[p.plant])]


@pytest.mark.parametrize(
    "preset",
    ["e1a", "e1b", "e2a", "guarded-fast-cell", "guarded-fast-cell-pass", "guarded-paper-cell"],
)
def test_presets_that_settle_pass(preset: str) -> None:
    assert issues(preset) == []


def test_e2b_warns_poorly_damped_at_the_papers_frequency() -> None:
    assert issues("e2b") == [("warning", "DAMPING")]
    [issue] = stability_issues(load_preset("e2b", TABLE).block, PAPER_CELL)
    assert issue.figures["damping_ratio"] < WARN_DAMPING
    # docs/control.md: "modulated approach, 1000: rings at ~2.3 Hz, lift-off"
    assert issue.figures["frequency_hz"] == pytest.approx(2.3, abs=0.1)
    assert "damping ratio 0.06" in issue.message and "2.3 Hz" in issue.message


@pytest.mark.parametrize(("preset", "stall_n"), [("e3a", 5.6), ("e3b", 1.7)])
def test_e3_warns_that_the_force_never_settles(preset: str, stall_n: float) -> None:
    assert issues(preset) == [("warning", "SETTLING")]
    block = load_preset(preset, TABLE).block
    [point] = contact_loop(block, PAPER_CELL)
    # docs/control.md: the force stalls at F = F_d / (1 + K omega / (2 k_e))
    k, omega = block.number("fStiffnessContact"), block.number("fOmega")
    expected = 10.0 / (1.0 + k * omega / (2.0 * 19163.0))
    assert point.equilibrium_force_n == pytest.approx(expected, rel=1e-9)
    assert point.equilibrium_force_n == pytest.approx(stall_n, abs=0.05)


def test_an_unstable_block_is_refused() -> None:
    block = load_preset("e2a", TABLE).block.with_values({"fStiffnessContact": 300.0})
    [issue] = stability_issues(block, PAPER_CELL)
    assert (issue.severity, issue.reason) == ("error", "STABILITY")
    assert issue.figures["spectral_radius"] > 1.0
    assert "unstable at k_e 19163 N/m" in issue.message
    assert "fStiffnessContact" in issue.fields


def test_the_dominant_mode_matches_the_continuous_loop() -> None:
    # impedance + servo lag + contact spring, continuous and without delay or filter:
    # (M s^2 + D s + K)(tau s + 1) s + k_e = 0. The discrete loop adds ~1.5 ms of delay,
    # which moves a 2.3 Hz mode by well under 5 %.
    block = load_preset("e2b", TABLE).block
    m, d, k = 1.0, 50.0, 1000.0
    tau, k_e = 0.060, 19163.0
    poly = np.polymul(np.polymul([m, d, k], [tau, 1.0]), [1.0, 0.0])
    poly[-1] += k_e
    roots = np.roots(poly)
    slow = min((r for r in roots if r.imag > 0), key=lambda r: -r.real / abs(r))
    [point] = contact_loop(block, PAPER_CELL)
    assert point.frequency_hz == pytest.approx(slow.imag / (2 * math.pi), rel=0.05)
    assert point.damping_ratio == pytest.approx(-slow.real / abs(slow), abs=0.03)


def test_guarded_force_decays_with_omega_f() -> None:
    # k_hat = k_e and the lag inverted: the force error decays as exp(-t / (4 tau_hat))
    block = load_preset("guarded-fast-cell", TABLE).block
    for point in contact_loop(block, FAST_CELL):
        time_constant_s = -0.001 / math.log(point.spectral_radius)
        assert time_constant_s == pytest.approx(4 * 0.020, rel=0.15)
        assert point.equilibrium_force_n == pytest.approx(10.0)


def test_long_delays_ring_then_go_unstable() -> None:
    block = load_preset("e2a", TABLE).block
    zetas = [
        contact_loop(block, LoopPlant(0.060, (19163.0, 19163.0), delay_cycles=d))[0].damping_ratio
        for d in (1, 40, 80, 120)
    ]
    assert zetas == sorted(zetas, reverse=True)
    assert zetas[0] > 0.45 and zetas[-1] < 0.2
    # the delay's own fast poles do not count as ringing
    assert stability_issues(block, LoopPlant(0.060, (19163.0, 19163.0), delay_cycles=40)) == []
    found = stability_issues(block, LoopPlant(0.060, (19163.0, 19163.0), delay_cycles=200))
    assert [(i.severity, i.reason) for i in found] == [("error", "STABILITY")]


def test_a_lag_estimate_far_too_small_for_the_servo_is_flagged() -> None:
    block = load_preset("guarded-fast-cell", TABLE).block.with_values(
        {"fTauHat": 0.0005, "fLagFeedforward": 0.0}
    )
    found = stability_issues(block, LoopPlant(0.060, (1000.0, 50000.0)))
    assert found and found[0].reason in ("STABILITY", "DAMPING")


def test_stiffness_samples() -> None:
    ks = FAST_CELL.stiffnesses()
    assert ks[0] == pytest.approx(1000.0) and ks[-1] == pytest.approx(19163.0)
    assert all(b > a for a, b in itertools.pairwise(ks))
    assert PAPER_CELL.stiffnesses() == [19163.0]


def test_plant_from_a_target() -> None:
    plant = LoopPlant.from_target(load_cell_config().target("sim"))
    assert plant == LoopPlant(0.060, (19163.0, 19163.0), delay_cycles=1)


def test_guarded_is_also_checked_at_the_k_hat_clip_limits() -> None:
    block = load_preset("guarded-fast-cell", TABLE).block  # k_hat clipped to [500, 50000] N/m
    ks = [p.stiffness_n_per_m for p in contact_loop(block, LoopPlant(0.020, (1000.0, 1e6)))]
    assert 50000.0 in ks and 500.0 not in ks
    # steel on steel far above the clip: k_hat 200x too small, the admittance too fast
    found = stability_issues(block, LoopPlant(0.020, (1000.0, 1e7)))
    assert [(i.severity, i.reason) for i in found] == [("error", "STABILITY")]
