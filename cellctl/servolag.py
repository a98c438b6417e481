"""The drives' servo lag from commanded and measured velocity: transport delay, lag, model.

Input is one axis of the PLC's samples during velocity steps (``cellctl commission servo-lag``):
the commanded velocity ``u`` (what the drive was sent in that cycle) and the measured one ``v``
(read at the start of that cycle). Two models of a velocity loop with a transport delay of ``D``
whole cycles are fitted, each exactly discretised for an input held over the cycle (what the
drive gets from the PLC):

- first order: ``tau v' + v = K u(t - D T)``;
- second order: ``v'' + 2 zeta w v' + w^2 v = K w^2 u(t - D T)`` with ``w = 2 zeta / tau``, so
  that ``tau`` is again the equivalent lag (a ramp is followed ``tau`` late), as the reference
  plant's drive model defines it and as the PLC's ``fTauHat`` means it.

For every delay ``D`` up to ``max_delay_cycles`` the output error is minimised by
``scipy.optimize.least_squares`` (``tau``, the gain ``K`` and ``zeta``); the delay with the least
residual wins. The uncertainty of ``tau`` is the standard error from the Jacobian and the residual
variance. The model that fits better is the one with the lower Bayesian information criterion
(the second order pays for its extra parameter). No I/O.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import numpy as np
import numpy.typing as npt
import scipy.linalg
from scipy.optimize import least_squares
from scipy.signal import lfilter

from cellctl.errors import UserError

FloatArray = npt.NDArray[np.float64]
MAX_DELAY_CYCLES = 10
_MIN_SAMPLES = 50
_TAU_BOUNDS_S = (2e-4, 2.0)
_ZETA_BOUNDS = (0.2, 5.0)  # beyond 5 the second pole is far faster than the cycle: first order


@dataclass(frozen=True)
class ModelFit:
    """One model's best fit."""

    model: str  # "first-order" or "second-order"
    tau_s: float  # (equivalent) lag [s]
    tau_std_s: float  # its standard error [s]
    delay_cycles: int  # transport delay D [cycles]
    gain: float  # K [-]
    damping_ratio: float | None  # zeta (second order only)
    rms_m_per_s: float  # RMS of the output error [m/s]
    bic: float  # Bayesian information criterion (lower is better)


@dataclass(frozen=True)
class LagFit:
    """Both models and the verdict."""

    best: ModelFit
    other: ModelFit
    cycle_s: float
    samples: int

    @property
    def delay_s(self) -> float:
        return self.best.delay_cycles * self.cycle_s

    def as_dict(self) -> dict[str, Any]:
        return {
            "tau_s": self.best.tau_s,
            "tau_std_s": self.best.tau_std_s,
            "delay_s": self.delay_s,
            "delay_cycles": self.best.delay_cycles,
            "model": self.best.model,
            "damping_ratio": self.best.damping_ratio,
            "gain": self.best.gain,
            "rms_m_per_s": self.best.rms_m_per_s,
            "samples": self.samples,
            "models": {
                m.model: {
                    "tau_s": m.tau_s,
                    "tau_std_s": m.tau_std_s,
                    "delay_cycles": m.delay_cycles,
                    "damping_ratio": m.damping_ratio,
                    "bic": m.bic,
                }
                for m in (self.best, self.other)
            },
        }

    def text(self) -> str:
        b, o = self.best, self.other
        zeta = f", damping {b.damping_ratio:.2f}" if b.damping_ratio is not None else ""
        return "\n".join(
            [
                f"tau = {b.tau_s * 1e3:.2f} ms ± {b.tau_std_s * 1e3:.3f} ms ({b.model}{zeta})",
                f"transport delay = {b.delay_cycles} cycles ({self.delay_s * 1e3:.1f} ms)",
                f"{b.model} fits better than {o.model} (BIC {b.bic:.0f} vs {o.bic:.0f}; "
                f"{o.model}: tau {o.tau_s * 1e3:.2f} ms), RMS error {b.rms_m_per_s * 1e3:.3f} mm/s",
                f"{self.samples} samples",
            ]
        )


def _first_order(tau_s: float, cycle_s: float) -> tuple[FloatArray, FloatArray]:
    a = float(np.exp(-cycle_s / tau_s))
    return np.array([0.0, 1.0 - a]), np.array([1.0, -a])


def _second_order(tau_s: float, zeta: float, cycle_s: float) -> tuple[FloatArray, FloatArray]:
    """Exact zero-order-hold discretisation of ``w^2 / (s^2 + 2 zeta w s + w^2)``."""
    w = 2.0 * zeta / tau_s
    a = np.array([[0.0, 1.0], [-w * w, -2.0 * zeta * w]])
    b = np.array([[0.0], [w * w]])
    m = np.zeros((3, 3))
    m[:2, :2], m[:2, 2:] = a * cycle_s, b * cycle_s
    e = scipy.linalg.expm(m)
    ad, bd = e[:2, :2], e[:2, 2]
    # v[n] = c x[n], c = [1, 0]: the transfer function of (ad, bd, c) in z^-1
    den = np.array([1.0, -np.trace(ad), float(np.linalg.det(ad))])
    num = np.array([0.0, bd[0], ad[0, 1] * bd[1] - ad[1, 1] * bd[0]])
    return num, den


def _delayed(u: FloatArray, d: int) -> FloatArray:
    return np.concatenate([np.zeros(d), u[: u.size - d]]) if d else u


def _fit_one(u: FloatArray, v: FloatArray, d: int, cycle_s: float, second: bool) -> ModelFit:
    ud = _delayed(u, d)

    def simulate(p: FloatArray) -> FloatArray:
        tau = float(np.exp(p[0]))
        num, den = (
            _second_order(tau, float(np.exp(p[2])), cycle_s)
            if second
            else (_first_order(tau, cycle_s))
        )
        return np.asarray(p[1] * lfilter(num, den, ud))

    x0 = [np.log(0.03), 1.0] + ([np.log(0.7)] if second else [])
    lo = [np.log(_TAU_BOUNDS_S[0]), 0.2] + ([np.log(_ZETA_BOUNDS[0])] if second else [])
    hi = [np.log(_TAU_BOUNDS_S[1]), 5.0] + ([np.log(_ZETA_BOUNDS[1])] if second else [])
    res = least_squares(lambda p: simulate(p) - v, x0=x0, bounds=(lo, hi), x_scale=1.0)
    n, k = v.size, len(x0)
    rss = float(res.fun @ res.fun)
    s2 = rss / max(1, n - k)
    cov = np.linalg.pinv(res.jac.T @ res.jac) * s2
    tau = float(np.exp(res.x[0]))
    return ModelFit(
        model="second-order" if second else "first-order",
        tau_s=tau,
        tau_std_s=tau * float(np.sqrt(max(cov[0, 0], 0.0))),
        delay_cycles=d,
        gain=float(res.x[1]),
        damping_ratio=float(np.exp(res.x[2])) if second else None,
        rms_m_per_s=float(np.sqrt(rss / n)),
        bic=n * float(np.log(max(rss / n, 1e-300))) + k * float(np.log(n)),
    )


def fit_servo_lag(
    u_m_per_s: FloatArray,
    v_m_per_s: FloatArray,
    cycle_s: float,
    *,
    max_delay_cycles: int = MAX_DELAY_CYCLES,
) -> LagFit:
    """Delay, lag and model of the commanded ``u`` vs measured ``v`` velocity, one per cycle.

    The record should start at rest (both zero), as the PLC's measurement does."""
    u = np.asarray(u_m_per_s, dtype=np.float64)
    v = np.asarray(v_m_per_s, dtype=np.float64)
    if u.shape != v.shape or u.ndim != 1:
        raise UserError("commanded and measured velocity must be two series of equal length")
    if u.size < _MIN_SAMPLES or not np.all(np.isfinite(u)) or not np.all(np.isfinite(v)):
        raise UserError(
            f"{u.size} samples of velocity steps (finite values needed, at least {_MIN_SAMPLES})"
        )
    if float(np.ptp(u)) <= 0.0:
        raise UserError("the commanded velocity never changed: no step to fit a lag to")
    fits: dict[bool, ModelFit] = {}
    delays = range(min(max_delay_cycles, u.size // 4) + 1)
    for second in (False, True):
        candidates = [_fit_one(u, v, d, cycle_s, second) for d in delays]
        fits[second] = min(candidates, key=lambda m: m.rms_m_per_s)
    first, sec = fits[False], fits[True]
    best, other = (sec, first) if sec.bic < first.bic else (first, sec)
    return LagFit(best, other, cycle_s, int(u.size))
