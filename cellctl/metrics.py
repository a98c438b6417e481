"""Contact metrics from a recorded log, computed the same way everywhere (docs/metrics.md).

Pure functions over arrays: ``t_s`` (sample times, seconds, increasing) and ``fz_n`` (the measured
compressive normal force, newtons). Nothing here touches a device, a file or the PLC; the
reproduction script, the integration tests, replay and the CLI all call these functions on the
same kind of record, so a number means the same thing wherever it is printed.

Definitions (docs/metrics.md):
- contact time: first sample with measured normal force > 1 N, from the start of the approach;
- peak force: maximum measured normal force after contact;
- settle time: first time after which |F - F_d| <= 1 N holds to the end of the record;
- lift-off: measured force < 0.5 N for >= 5 ms after first contact;
- sustained oscillation: peak-to-peak force over the last 1 s > 2 N.
A metric that the record cannot define (no contact, never settles, less than the oscillation
window after contact) is ``None``.
"""

from __future__ import annotations

from dataclasses import asdict, dataclass
from typing import Any

import numpy as np
import numpy.typing as npt

CONTACT_FORCE_N = 1.0  # contact: first sample above this force
SETTLE_BAND_N = 1.0  # settled: |F - F_d| within this band to the end of the record
LIFTOFF_FORCE_N = 0.5  # lift-off: force below this ...
LIFTOFF_MIN_DURATION_S = 0.005  # ... for at least this long
OSCILLATION_WINDOW_S = 1.0  # sustained oscillation: over the last window ...
OSCILLATION_P2P_N = 2.0  # ... peak-to-peak force above this
# Sample times carry float rounding; a duration this close to a limit counts as reaching it.
_TIME_TOLERANCE_S = 1e-9

FloatArray = npt.NDArray[np.float64]


@dataclass(frozen=True)
class ContactMetrics:
    """The metrics of one contact record; ``None`` where the record does not define one."""

    contact_time_s: float | None  # from the start of the approach
    peak_force_n: float | None
    settle_time_s: float | None  # from the start of the approach
    settle_after_contact_s: float | None
    liftoffs: int | None
    sustained_oscillation: bool | None

    def as_dict(self) -> dict[str, Any]:
        return asdict(self)


def _arrays(t_s: npt.ArrayLike, fz_n: npt.ArrayLike) -> tuple[FloatArray, FloatArray]:
    t = np.asarray(t_s, dtype=np.float64)
    f = np.asarray(fz_n, dtype=np.float64)
    if t.ndim != 1 or f.shape != t.shape:
        raise ValueError(f"t_s and fz_n must be 1-D arrays of one length, got {t.shape}, {f.shape}")
    if t.size > 1 and bool(np.any(np.diff(t) <= 0.0)):
        raise ValueError("t_s must be strictly increasing")
    return t, f


def _sample_period_s(t: FloatArray) -> float:
    """Typical sample period (median spacing); 0 for fewer than two samples."""
    if t.size < 2:
        return 0.0
    return float(np.median(np.diff(t)))


def contact_index(
    t_s: npt.ArrayLike, fz_n: npt.ArrayLike, start_s: float | None = None
) -> int | None:
    """Index of the first sample at or after ``start_s`` with force > 1 N, or None."""
    t, f = _arrays(t_s, fz_n)
    mask = f > CONTACT_FORCE_N
    if start_s is not None:
        mask &= t >= start_s - _TIME_TOLERANCE_S
    hits = np.flatnonzero(mask)
    return int(hits[0]) if hits.size else None


def _elapsed_s(t: npt.NDArray[np.float64], i: int | None, start_s: float | None) -> float | None:
    """Time of sample ``i`` from ``start_s`` (default: the first sample) [s]; None without one."""
    if i is None:
        return None
    origin = t[0] if start_s is None else start_s
    return float(t[i] - origin)


def contact_time_s(
    t_s: npt.ArrayLike, fz_n: npt.ArrayLike, start_s: float | None = None
) -> float | None:
    """Time of first contact, measured from ``start_s`` (default: the first sample) [s]."""
    t, f = _arrays(t_s, fz_n)
    return _elapsed_s(t, contact_index(t, f, start_s), start_s)


def peak_force_n(
    t_s: npt.ArrayLike, fz_n: npt.ArrayLike, start_s: float | None = None
) -> float | None:
    """Maximum force from first contact to the end of the record [N], or None."""
    t, f = _arrays(t_s, fz_n)
    i = contact_index(t, f, start_s)
    return None if i is None else float(np.max(f[i:]))


def settle_index(fz_n: npt.ArrayLike, force_desired_n: float) -> int | None:
    """First index from which |F - F_d| <= 1 N holds to the end; None if the last sample is out."""
    f = np.asarray(fz_n, dtype=np.float64)
    if f.size == 0:
        return None
    outside = np.flatnonzero(np.abs(f - force_desired_n) > SETTLE_BAND_N)
    if outside.size == 0:
        return 0
    last_out = int(outside[-1])
    return None if last_out == f.size - 1 else last_out + 1


def settle_time_s(
    t_s: npt.ArrayLike,
    fz_n: npt.ArrayLike,
    force_desired_n: float,
    start_s: float | None = None,
) -> float | None:
    """Time from ``start_s`` after which the force stays within 1 N of F_d [s], or None."""
    t, f = _arrays(t_s, fz_n)
    return _elapsed_s(t, settle_index(f, force_desired_n), start_s)


def liftoff_count(
    t_s: npt.ArrayLike, fz_n: npt.ArrayLike, start_s: float | None = None
) -> int | None:
    """Number of lift-offs after first contact: runs of force < 0.5 N lasting >= 5 ms.

    A run lasts from its first sample below the threshold for as many sample periods as it has
    samples (5 samples at 1 kHz are 5 ms). None when the record has no contact.
    """
    t, f = _arrays(t_s, fz_n)
    i0 = contact_index(t, f, start_s)
    if i0 is None:
        return None
    period_s = _sample_period_s(t)
    below = f[i0:] < LIFTOFF_FORCE_N
    if not bool(np.any(below)):
        return 0
    # Starts and ends of the runs of True in `below` (ends exclusive).
    edges = np.diff(np.concatenate(([0], below.astype(np.int8), [0])))
    starts = np.flatnonzero(edges == 1)
    ends = np.flatnonzero(edges == -1)
    tt = t[i0:]
    durations = tt[ends - 1] - tt[starts] + period_s
    return int(np.count_nonzero(durations >= LIFTOFF_MIN_DURATION_S - _TIME_TOLERANCE_S))


def sustained_oscillation(
    t_s: npt.ArrayLike, fz_n: npt.ArrayLike, start_s: float | None = None
) -> bool | None:
    """Peak-to-peak force over the last 1 s of the record > 2 N.

    None when there is no contact or the last second is not entirely after first contact (the
    rise from 0 N would otherwise read as an oscillation).
    """
    t, f = _arrays(t_s, fz_n)
    i0 = contact_index(t, f, start_s)
    if i0 is None:
        return None
    window_start_s = t[-1] - OSCILLATION_WINDOW_S
    if t[i0] > window_start_s + _TIME_TOLERANCE_S:
        return None
    last = f[t >= window_start_s - _TIME_TOLERANCE_S]
    return bool(float(np.ptp(last)) > OSCILLATION_P2P_N)


def max_deviation_n(
    t_s: npt.ArrayLike,
    fz_n: npt.ArrayLike,
    force_desired_n: float,
    start_s: float,
    end_s: float,
) -> float | None:
    """Largest |F - F_d| over the samples with start_s <= t <= end_s [N], None if there are none.

    For a force band held over a segment, e.g. the traverse of a pass.
    """
    t, f = _arrays(t_s, fz_n)
    sel = (t >= start_s - _TIME_TOLERANCE_S) & (t <= end_s + _TIME_TOLERANCE_S)
    if not bool(np.any(sel)):
        return None
    return float(np.max(np.abs(f[sel] - force_desired_n)))


def contact_metrics(
    t_s: npt.ArrayLike,
    fz_n: npt.ArrayLike,
    force_desired_n: float,
    start_s: float | None = None,
) -> ContactMetrics:
    """All metrics of one contact record; times are measured from ``start_s`` (approach start)."""
    t, f = _arrays(t_s, fz_n)
    if start_s is not None:
        keep = t >= start_s - _TIME_TOLERANCE_S
        t, f = t[keep], f[keep]
    origin = start_s
    tc = contact_time_s(t, f, origin)
    if tc is None:
        return ContactMetrics(None, None, None, None, None, None)
    ts = settle_time_s(t, f, force_desired_n, origin)
    # The settle run is after contact by construction (below 1 N the force is out of the
    # band for any F_d >= 2 N); the max() only guards a pathological F_d near zero.
    after = None if ts is None else max(0.0, ts - tc)
    return ContactMetrics(
        contact_time_s=tc,
        peak_force_n=peak_force_n(t, f, origin),
        settle_time_s=ts,
        settle_after_contact_s=after,
        liftoffs=liftoff_count(t, f, origin),
        sustained_oscillation=sustained_oscillation(t, f, origin),
    )


def pass_metrics(
    t_s: npt.ArrayLike,
    fz_n: npt.ArrayLike,
    state: npt.ArrayLike,
    retract_state: int,
    force_desired_n: float,
) -> ContactMetrics:
    """The metrics of one pass, given from its first APPROACH sample on: over its approach,
    contact and traverse, up to its first RETRACT sample (the retract's lift-off is none), with
    times from the start of the approach."""
    t, f = _arrays(t_s, fz_n)
    retract = np.flatnonzero(np.asarray(state) == retract_state)
    end = int(retract[0]) if retract.size and retract[0] > 0 else t.size
    return contact_metrics(
        t[:end], f[:end], force_desired_n, start_s=float(t[0]) if t.size else None
    )
