"""The servo-lag fit on velocity steps simulated here with fine sub-steps (not the fit's own
discretisation): delay, lag and model recovered, with noise and quantisation as a drive reports."""

from __future__ import annotations

import numpy as np
import pytest

from cellctl.errors import UserError
from cellctl.servolag import fit_servo_lag

T = 0.001
SUB = 20  # sub-steps per cycle of the reference simulation


def steps(v_step: float = 0.01, segment_s: float = 0.25, pairs: int = 3) -> np.ndarray:
    """Rest, +v, 0, -v, 0, ... as the PLC commands them (one value per cycle)."""
    n = round(segment_s / T)
    levels = [0.0] + [v_step, 0.0, -v_step, 0.0] * pairs
    return np.repeat(levels, n)


def respond(
    u: np.ndarray, tau: float, delay: int, zeta: float | None = None, quantum: float = 1e-7
) -> np.ndarray:
    """Measured velocity: sample n is read before command n acts; a delay of ``delay`` cycles."""
    v = np.zeros(u.size)
    x, xd = 0.0, 0.0
    h = T / SUB
    for n in range(u.size - 1):
        target = u[n - delay] if n >= delay else 0.0
        for _ in range(SUB):
            if zeta is None:
                x += h * (target - x) / tau
            else:
                w = 2 * zeta / tau
                xd += h * (w * w * (target - x) - 2 * zeta * w * xd)
                x += h * xd
        v[n + 1] = np.round(x / quantum) * quantum
    return v


@pytest.mark.parametrize(
    ("tau", "delay", "zeta"),
    [(0.020, 1, None), (0.060, 1, None), (0.045, 2, None), (0.030, 1, 0.7), (0.080, 3, 0.5)],
)
def test_recovers_delay_lag_and_model(tau: float, delay: int, zeta: float | None) -> None:
    u = steps()
    fit = fit_servo_lag(u, respond(u, tau, delay, zeta), T)
    assert fit.best.model == ("first-order" if zeta is None else "second-order")
    assert fit.best.delay_cycles == delay
    assert fit.best.tau_s == pytest.approx(tau, rel=0.01)
    assert 0 < fit.best.tau_std_s < 0.01 * tau
    if zeta is not None:
        assert fit.best.damping_ratio == pytest.approx(zeta, rel=0.05)
    d = fit.as_dict()
    assert (d["tau_s"], d["delay_s"], d["model"]) == (fit.best.tau_s, delay * T, fit.best.model)
    assert "fits better than" in fit.text()


def test_noise_widens_the_uncertainty_not_the_error() -> None:
    u = steps()
    clean = respond(u, 0.02, 1)
    noisy = clean + np.random.default_rng(3).normal(0.0, 2e-4, clean.size)  # 2 % of the step
    fit = fit_servo_lag(u, noisy, T)
    assert fit.best.tau_s == pytest.approx(0.02, rel=0.05)
    assert fit.best.tau_std_s > fit_servo_lag(u, clean, T).best.tau_std_s
    assert abs(fit.best.tau_s - 0.02) < 4 * fit.best.tau_std_s + 1e-4


def test_bad_input_is_refused_in_words() -> None:
    u = steps()
    with pytest.raises(UserError, match="equal length"):
        fit_servo_lag(u, u[:-1], T)
    with pytest.raises(UserError, match="never changed"):
        fit_servo_lag(np.zeros(500), np.zeros(500), T)
    with pytest.raises(UserError, match="at least"):
        fit_servo_lag(u[:10], u[:10], T)
