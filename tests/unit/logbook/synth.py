"""Synthetic sample rows of passes whose metrics are known by construction (1 kHz)."""

from __future__ import annotations

import numpy as np

from cellctl.samples import empty_samples

STATE_NAMES = {
    0: "IDLE", 1: "ARMED", 2: "APPROACH", 3: "CONTACT",
    4: "TRAVERSE", 5: "RETRACT", 6: "HOLD", 7: "FAULT",
}  # fmt: skip
PERIOD_S = 0.001
F_D_N = 10.0


def pass_rows(t0_s: float = 0.0, cycle0: int = 0, *, oscillate: bool = False) -> np.ndarray:
    """ARMED 0.5 s, APPROACH 0.5 s, CONTACT 2 s, TRAVERSE 1 s, RETRACT 0.5 s, ARMED 0.5 s.

    From the approach start: contact at 0.500 s (20 N for 100 ms, with a 3 ms dip to 0 N at
    0.550 s that is no lift-off), a 10 ms lift-off at 0.600 s, then F_d = 10 N from 0.610 s:
    peak 20 N, settled 0.110 s after contact, 1 lift-off, no sustained oscillation (with
    ``oscillate``: +-3 N at 5 Hz over the traverse: never settles, sustained oscillation).
    """
    n = 5000
    rows = empty_samples(n)
    k = np.arange(n)
    rows["cycle"] = cycle0 + k
    rows["t_s"] = t0_s + k * PERIOD_S
    rel = k * PERIOD_S - 0.5  # time from the approach start [s]
    state = np.select(
        [rel < 0, rel < 0.5, rel < 2.5, rel < 3.5, rel < 4.0], [1, 2, 3, 4, 5], default=1
    )
    rows["state"] = state
    f = np.zeros(n)
    i = np.round(rel * 1000).astype(int)  # ms from the approach start
    f[(i >= 500) & (i < 600)] = 20.0
    f[(i >= 550) & (i < 553)] = 0.0
    f[(i >= 610) & (i < 3500)] = F_D_N
    if oscillate:
        sel = (i >= 2500) & (i < 3500)
        f[sel] += 3.0 * np.sin(2 * np.pi * 5.0 * rel[sel])
    rows["fn"] = f
    rows["fn_filtered"] = f
    rows["fz"] = -f
    rows["contact"] = f > 3.0
    rows["z"] = np.where(i < 500, 0.1 - 0.02 * np.clip(rel, 0, None), 0.09 - f / 19163.0)
    rows["vz"] = np.gradient(rows["z"], PERIOD_S)
    rows["vcmd_z"] = rows["vz"]
    rows["x"] = np.where(state == 4, 0.01 * (rel - 2.5), 0.0)
    rows["stiffness_n_per_m"] = 19163.0
    return rows


def two_passes() -> np.ndarray:
    """The nominal pass, then an oscillating one with 5 samples lost in its traverse."""
    a = pass_rows()
    b = pass_rows(t0_s=5.0, cycle0=5000, oscillate=True)
    drop = (b["cycle"] >= 5000 + 3000) & (b["cycle"] < 5000 + 3005)
    return np.concatenate([a, b[~drop]])
