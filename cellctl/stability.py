"""Stability pre-check of a parameter block: the discrete contact loop over a stiffness range.

Pure computation (numpy/scipy), no I/O. The loop is the PLC's normal axis in contact, cycle by
cycle as ``FB_ForceControl`` runs it (docs/control.md, "One cycle"), linearised where the law
is piecewise (no saturation, the contact flag set):

- sensor and filter: ``F_e = k_e p`` (``p`` penetration), ``F̄ ← α F̄ + (1−α) F_e``,
  ``α = exp(−2π f_c T)``;
- the law of the strategy after contact:
  IMPEDANCE_ONLY / MODULATED_APPROACH: ``M_d ë + D_d ė + K_e e = F̄ − F_d`` (semi-implicit
  Euler, ``K_e`` = fStiffnessContact), command ``u = e``;
  MODULATED_THROUGHOUT: the same plus the DS reference ``v_r ← v_r + T h``, linearised on the
  branch of its equilibrium (``v_n > 0``: ``h = −2ω v_n − ω² Γ``), command ``u = v_r + e``;
  GUARDED: ``v ← v + (T/T_m)((F̄ − F_d)/B − v)``, ``B = 4 τ̂ k̂``, ``k̂`` the true stiffness
  clipped to [fStiffnessMin, fStiffnessMax], command ``u + k_ff τ̂ (u − u_prev)/T``;
- the servo: ``delay_cycles`` transport delay, then a first-order lag τ, integrated exactly over
  the cycle (zero-order hold); the contact spring ``k_e`` closes the loop.

Each cycle is an affine map ``z ← A z + b F_d`` of the loop state; its eigenvalues (scipy) are the
closed-loop poles. A pole on or outside the unit circle refuses the block (STABILITY); a damping
ratio below ``WARN_DAMPING`` warns (DAMPING); an equilibrium force outside ``F_d ± fSettleBand``
warns (SETTLING: the pass never settles, CONTACT never hands over to TRAVERSE).
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass

import numpy as np
import numpy.typing as npt
import scipy.linalg

from cellctl.config import TargetConfig
from cellctl.param_checks import CYCLE_S, ParamIssue
from cellctl.params import ParamBlock

# ζ below this: an oscillatory contact. On the paper cell (τ 60 ms, k_e 19163 N/m) the paper's
# E2b (K_e 1000, "keeps oscillating") has ζ 0.061 ringing at 2.3 Hz (docs/control.md's simulation:
# 2.3 Hz with lift-off; the soft PLC with the reference plant: 2.4 Hz), E1b (K_e 19163, slow
# but settling) 0.18, E2a (K_e 3000, "stable") 0.48; the GUARDED presets have real poles (ζ 1)
# over 1000..19163 N/m.
WARN_DAMPING = 0.1
FAST_MODE_CYCLES = 10  # modes with an envelope time constant below 10 cycles do not ring
STIFFNESS_POINTS = 24  # log-spaced samples of the stiffness range (plus its ends)

Vector = npt.NDArray[np.float64]


@dataclass(frozen=True)
class LoopPlant:
    """The physics the check assumes: servo lag, transport delay and contact stiffness range."""

    servo_lag_s: float
    stiffness_range_n_per_m: tuple[float, float]
    delay_cycles: int = 1
    cycle_s: float = CYCLE_S

    @classmethod
    def from_target(cls, target: TargetConfig) -> LoopPlant:
        """The physics ``config/cell.yaml`` gives a target (or its simulated plant)."""
        return cls(target.servo_lag_s, target.stiffness_range_n_per_m, target.delay_cycles)

    def stiffnesses(self) -> list[float]:
        lo, hi = self.stiffness_range_n_per_m
        if lo >= hi:
            return [float(lo)]
        return [float(k) for k in np.geomspace(lo, hi, STIFFNESS_POINTS + 2)]


@dataclass(frozen=True)
class LoopPoint:
    """The contact loop at one stiffness."""

    stiffness_n_per_m: float
    spectral_radius: float  # largest |pole|; >= 1 is unstable
    damping_ratio: float  # smallest ζ of the poles (1 for real, positive poles)
    frequency_hz: float  # the frequency of that least damped pole
    equilibrium_force_n: float  # where the force settles (nan when unstable)


def contact_loop(block: ParamBlock, plant: LoopPlant) -> list[LoopPoint]:
    """The linearised contact loop of ``block`` at every stiffness of the plant's range (and at
    the k_hat clip limits inside it, where GUARDED's law changes character)."""
    lo, hi = plant.stiffness_range_n_per_m
    ks = set(plant.stiffnesses())
    if str(block["eStrategy"]) == "GUARDED":
        clips = (block.number("fStiffnessMin"), block.number("fStiffnessMax"))
        ks.update(k for k in clips if lo < k < hi)
    return [_point(block, plant, k) for k in sorted(ks)]


def stability_issues(block: ParamBlock, plant: LoopPlant) -> list[ParamIssue]:
    """Errors for an unstable loop, warnings for a poorly damped or never-settling one."""
    points = contact_loop(block, plant)
    strategy = str(block["eStrategy"])
    where = (
        f"{strategy} with servo lag {plant.servo_lag_s * 1000:g} ms on "
        f"{_range_text(plant.stiffness_range_n_per_m)}"
    )
    issues: list[ParamIssue] = []
    unstable = [p for p in points if p.spectral_radius >= 1.0]
    if unstable:
        worst = max(unstable, key=lambda p: p.spectral_radius)
        issues.append(ParamIssue(
            "error", "STABILITY", _law_fields(strategy),
            f"STABILITY: the contact loop of {where} is unstable at k_e "
            f"{_k_list(unstable)} N/m (worst: pole radius {worst.spectral_radius:.4f} > 1 at "
            f"{worst.stiffness_n_per_m:.0f} N/m, a growing oscillation at "
            f"{worst.frequency_hz:.1f} Hz)",
            {"stiffness_n_per_m": worst.stiffness_n_per_m,
             "spectral_radius": worst.spectral_radius, "frequency_hz": worst.frequency_hz},
        ))  # fmt: skip
        return issues
    least = min(points, key=lambda p: p.damping_ratio)
    if least.damping_ratio < WARN_DAMPING:
        issues.append(ParamIssue(
            "warning", "DAMPING", _law_fields(strategy),
            f"DAMPING: the contact loop of {where} is poorly damped: damping ratio "
            f"{least.damping_ratio:.3f} (< {WARN_DAMPING}) at k_e {least.stiffness_n_per_m:.0f} "
            f"N/m, ringing at {least.frequency_hz:.1f} Hz; expect force oscillation and lift-off",
            {"stiffness_n_per_m": least.stiffness_n_per_m,
             "damping_ratio": least.damping_ratio, "frequency_hz": least.frequency_hz},
        ))  # fmt: skip
    f_d, band = block.number("fForceDesired"), block.number("fSettleBand")
    off = [p for p in points if abs(p.equilibrium_force_n - f_d) > band]
    if off:
        worst = max(off, key=lambda p: abs(p.equilibrium_force_n - f_d))
        issues.append(ParamIssue(
            "warning", "SETTLING", (*_law_fields(strategy), "fSettleBand"),
            f"SETTLING: with {where} the contact force settles at "
            f"{worst.equilibrium_force_n:.2f} N at k_e {worst.stiffness_n_per_m:.0f} N/m, "
            f"outside F_d {f_d:g} ± {band:g} N: the pass never settles (CONTACT stays, no "
            "TRAVERSE)",
            {"stiffness_n_per_m": worst.stiffness_n_per_m,
             "equilibrium_force_n": worst.equilibrium_force_n},
        ))  # fmt: skip
    return issues


# ---- the loop --------------------------------------------------------------------------------
def _point(block: ParamBlock, plant: LoopPlant, k_e: float) -> LoopPoint:
    step, n = _cycle(block, plant, k_e)
    a = np.column_stack([step(np.eye(n)[j], 0.0) for j in range(n)])
    b = step(np.zeros(n), 1.0)
    poles = scipy.linalg.eigvals(a)
    radius = float(np.max(np.abs(poles)))
    zeta, freq = _least_damped(poles, plant.cycle_s)
    force = math.nan
    if radius < 1.0:
        # equilibrium z* = A z* + b F_d; the force there is k_e times the penetration
        z_eq = scipy.linalg.solve(np.eye(n) - a, b * block.number("fForceDesired"))
        force = float(-k_e * z_eq[0])
    return LoopPoint(k_e, radius, zeta, freq, force)


def _cycle(
    block: ParamBlock, plant: LoopPlant, k_e: float
) -> tuple[Callable[[Vector, float], Vector], int]:
    """One PLC cycle plus one plant interval as ``step(z, F_d) -> z'`` (linear in z, F_d).

    z = [x (position along q1 from the surface, < 0 in contact), v (servo velocity),
    u[k-1] .. u[k-d] (commands in the transport delay), F̄, law states...]."""
    t = plant.cycle_s
    d = plant.delay_cycles
    tau = plant.servo_lag_s
    lag = math.exp(-t / tau)
    alpha = math.exp(-2.0 * math.pi * block.number("fFilterCutoff") * t)
    strategy = str(block["eStrategy"])
    m, damp = block.number("fMassD"), block.number("fDampingD")
    k_imp = block.number("fStiffnessContact")
    omega = block.number("fOmega")
    k_hat = min(max(k_e, block.number("fStiffnessMin")), block.number("fStiffnessMax"))
    b_adm = max(k_hat, 1.0) * 4.0 * max(block.number("fTauHat"), 0.0001)  # FB_Admittance
    gain_adm = t / max(block.number("fTm"), t)
    k_ff = block.number("fLagFeedforward") * block.number("fTauHat")
    base = 3 + d  # x, v, delay line, F̄

    def step(z: Vector, f_d: float) -> Vector:
        x, v = z[0], z[1]
        delayed = list(z[2 : 2 + d])
        f_bar = alpha * z[2 + d] + (1.0 - alpha) * (-k_e * x)
        out = np.zeros_like(z)
        if strategy == "GUARDED":
            s_prev = z[base]
            s = s_prev + gain_adm * ((f_bar - f_d) / b_adm - s_prev)
            u = s + k_ff * (s - s_prev) / t
            out[base] = s
        else:
            e_dot = z[base] + t * (f_bar - f_d - damp * z[base] - k_imp * z[base + 1]) / m
            e = z[base + 1] + t * e_dot
            out[base], out[base + 1] = e_dot, e
            u = e
            if strategy == "MODULATED_THROUGHOUT":
                r = z[base + 2] + t * (-2.0 * omega * z[base + 2] - omega * omega * x)
                out[base + 2] = r
                u = r + e
        w = delayed[-1] if d else u  # the servo's target this interval
        out[0] = x + tau * (1.0 - lag) * v + (t - tau * (1.0 - lag)) * w
        out[1] = lag * v + (1.0 - lag) * w
        if d:
            out[2 : 2 + d] = [u, *delayed[:-1]]
        out[2 + d] = f_bar
        return out

    states = {"GUARDED": 1, "MODULATED_THROUGHOUT": 3}.get(strategy, 2)
    return step, base + states


def _least_damped(poles: npt.NDArray[np.complex128], t: float) -> tuple[float, float]:
    """The smallest damping ratio (and its frequency) of the modes that last.

    A transport delay of d cycles brings d poles that spread towards the unit circle near the
    Nyquist frequency; their ζ is small only because their frequency is high, while they decay
    within a few cycles. Modes whose envelope decays faster than ``FAST_MODE_CYCLES`` cycles
    are over before the force filter passes them, so they do not count as ringing.
    """
    zeta_min, freq = 1.0, 0.0
    for z in poles:
        if abs(z) < math.exp(-1.0 / FAST_MODE_CYCLES):
            continue
        s = np.log(complex(z)) / t
        zeta = -s.real / abs(s) if abs(s) > 0 else 1.0
        if zeta < zeta_min:
            zeta_min, freq = float(zeta), float(abs(s.imag)) / (2.0 * math.pi)
    return zeta_min, freq


def _law_fields(strategy: str) -> tuple[str, ...]:
    if strategy == "GUARDED":
        return ("fTauHat", "fTm", "fLagFeedforward", "fStiffnessMin", "fStiffnessMax")
    if strategy == "MODULATED_THROUGHOUT":
        return ("fMassD", "fDampingD", "fStiffnessContact", "fOmega")
    return ("fMassD", "fDampingD", "fStiffnessContact")


def _range_text(k_range: tuple[float, float]) -> str:
    lo, hi = k_range
    return f"k_e {lo:.0f} N/m" if lo >= hi else f"k_e {lo:.0f}..{hi:.0f} N/m"


def _k_list(points: list[LoopPoint]) -> str:
    ks = [p.stiffness_n_per_m for p in points]
    return f"{min(ks):.0f}" if len(ks) == 1 else f"{min(ks):.0f}..{max(ks):.0f}"


__all__ = [
    "FAST_MODE_CYCLES",
    "STIFFNESS_POINTS",
    "WARN_DAMPING",
    "LoopPlant",
    "LoopPoint",
    "contact_loop",
    "stability_issues",
]
