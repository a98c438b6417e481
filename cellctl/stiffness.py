"""The environment stiffness k_e from force/penetration data: least squares, its spread, a knee.

Input is either a CSV like the paper's Table I (a header naming ``force_n`` and ``x_mm`` or
``penetration_m``; ``#`` lines are comments) or a contact log (MCAP), whose penetration is
measured from the tool position at first contact along z. The fit is ``F = k_e x + b`` by
``scipy.optimize.least_squares``; the spread is the standard error from the Jacobian and the
residual variance. A knee (a softer first part of the contact, as in Table I) is reported two
ways: inside dense data, by a continuous two-slope fit that explains the data much better than
one line (k_e is then the slope above the knee); or, for data that starts beyond zero
displacement, when the line meets zero force at a positive displacement short of the first point
(the data then says only the mean stiffness below its first point). Reads only the given file.
"""

from __future__ import annotations

import csv
from dataclasses import asdict, dataclass
from pathlib import Path
from typing import Any

import numpy as np
import numpy.typing as npt
import scipy.linalg
from scipy.optimize import least_squares

from cellctl.errors import UserError
from cellctl.logbook.mcapio import MAGIC

FloatArray = npt.NDArray[np.float64]
_MIN_POINTS = 3
_HINGE_MIN_POINTS = 8  # a knee inside the data needs this many points, 3 on each side
_HINGE_GAIN = 4.0  # ... and must cut the residual sum of squares by this factor
_INTERCEPT_SIGMAS = 3.0  # an intercept this many standard errors below zero marks a knee
_CONTACT_FORCE_N = 1.0


@dataclass(frozen=True)
class Knee:
    x_m: float  # displacement of the knee (from zero displacement, or first contact for a log)
    stiffness_below_n_per_m: float
    kind: str  # "in data" or "before the first point"


@dataclass(frozen=True)
class StiffnessFit:
    k_e_n_per_m: float
    k_e_std_n_per_m: float
    intercept_n: float
    intercept_std_n: float
    points: int
    source: str
    knee: Knee | None

    def as_dict(self) -> dict[str, Any]:
        return asdict(self)

    def text(self) -> str:
        lines = [
            f"k_e = {self.k_e_n_per_m:.0f} N/m ± {self.k_e_std_n_per_m:.0f} N/m "
            f"({100 * self.k_e_std_n_per_m / abs(self.k_e_n_per_m):.1f} %)",
            f"intercept = {self.intercept_n:.2f} N ± {self.intercept_std_n:.2f} N "
            f"(F = {self.k_e_n_per_m:.0f} x {self.intercept_n:+.2f} N, x in m)",
        ]
        if self.knee is not None:
            k = self.knee
            lines.append(
                f"knee at {k.x_m * 1e3:.2f} mm ({k.kind}): "
                f"{k.stiffness_below_n_per_m:.0f} N/m below it"
            )
        lines.append(f"{self.points} points from {self.source}")
        return "\n".join(lines)


def read_csv(path: Path) -> tuple[FloatArray, FloatArray]:
    """(penetration [m], force [N]) of a CSV with ``force_n`` and ``x_mm`` or ``penetration_m``."""
    with path.open(newline="") as fh:
        rows = [r for r in csv.reader(fh) if r and not r[0].lstrip().startswith("#")]
    if not rows:
        raise UserError(
            f"{path} is empty; expected a header x_mm,force_n (or penetration_m,force_n)"
        )
    header = [h.strip().lower() for h in rows[0]]
    scale = {"x_mm": 1e-3, "penetration_m": 1.0}
    x_col = next((h for h in header if h in scale), None)
    if x_col is None or "force_n" not in header:
        raise UserError(
            f"{path}: the header must name force_n and x_mm or penetration_m "
            f"(found {','.join(header)})"
        )
    ix, jf = header.index(x_col), header.index("force_n")
    x, f = [], []
    for line, row in enumerate(rows[1:], start=2):
        try:
            x.append(float(row[ix]) * scale[x_col])
            f.append(float(row[jf]))
        except (ValueError, IndexError):
            raise UserError(
                f"{path}: data row {line} is not two numbers: {','.join(row)}"
            ) from None
    return np.array(x), np.array(f)


def contact_points(samples: np.ndarray) -> tuple[FloatArray, FloatArray]:
    """(penetration [m], normal force [N]) of the samples from the first contact on."""
    fn = samples["fn"].astype(np.float64)
    hits = np.flatnonzero(fn > _CONTACT_FORCE_N)
    if hits.size == 0:
        raise UserError("the log has no contact (no normal force above 1 N) to fit a stiffness to")
    i0 = int(hits[0])
    z = samples["z"][i0:].astype(np.float64)
    # into the surface is the way the tool moved on its approach (before first contact)
    before = samples["z"][max(0, i0 - 50) : i0 + 1]
    into = -1.0 if before.size > 1 and float(before[-1] - before[0]) < 0.0 else 1.0
    depth = (z - z[0]) * into
    keep = fn[i0:] > _CONTACT_FORCE_N
    return depth[keep], fn[i0:][keep]


def _affine(x: FloatArray, f: FloatArray) -> tuple[FloatArray, FloatArray]:
    """(k, b) of F = k x + b by least squares, and their standard errors."""
    scale = float(np.max(np.abs(x))) or 1.0  # fit in scaled units: a well-conditioned Jacobian
    xs = x / scale
    slope0 = float(np.polyfit(xs, f, 1)[0]) if x.size > 1 else 0.0
    res = least_squares(lambda p: p[0] * xs + p[1] - f, x0=[slope0, 0.0], method="lm")
    dof = max(1, x.size - 2)
    s2 = float(res.fun @ res.fun) / dof
    cov = np.linalg.pinv(res.jac.T @ res.jac) * s2
    std = np.sqrt(np.diag(cov))
    return np.array([res.x[0] / scale, res.x[1]]), np.array([std[0] / scale, std[1]])


def _hinge(x: FloatArray, f: FloatArray) -> tuple[float, float, float, float, float] | None:
    """Best continuous two-slope fit, None with too few points.

    Returns (knee x, x of zero force on the softer slope, slope below, slope above, SSR).
    """
    if x.size < _HINGE_MIN_POINTS:
        return None
    xs = np.sort(x)
    candidates = np.unique(np.quantile(xs[3:-3], np.linspace(0.0, 1.0, 101)))
    best: tuple[float, float, Any] | None = None
    for xk in candidates:
        a = np.column_stack([np.ones_like(x), x, np.maximum(0.0, x - xk)])
        coef, *_ = scipy.linalg.lstsq(a, f)
        r = a @ coef - f
        ssr = float(r @ r)
        if best is None or ssr < best[0]:
            best = (ssr, float(xk), coef)
    assert best is not None
    _ssr, xk0, (b0, k1, dk) = best
    # refine knee and slopes together around the grid's best (the grid is 1 % of the range)
    scale = float(np.max(np.abs(x))) or 1.0
    xs = x / scale

    def residual(p: FloatArray) -> FloatArray:
        return np.asarray(p[0] + p[1] * xs + p[2] * np.maximum(0.0, xs - p[3]) - f)

    res = least_squares(residual, x0=[b0, k1 * scale, dk * scale, xk0 / scale])
    b, k1s, dks, xks = res.x
    k_below = float(k1s / scale)
    return (
        float(xks * scale),
        float(-b / k_below) if k_below else float(np.min(x)),
        k_below,
        float((k1s + dks) / scale),
        float(res.fun @ res.fun),
    )


def fit(
    x_m: FloatArray, f_n: FloatArray, source: str, *, from_contact: bool = False
) -> StiffnessFit:
    """k_e, its spread, the intercept and a knee of force ``f_n`` over penetration ``x_m``."""
    if x_m.size < _MIN_POINTS:
        raise UserError(
            f"{source}: {x_m.size} points; a stiffness fit needs at least {_MIN_POINTS}"
        )
    if float(np.ptp(x_m)) <= 0.0:
        raise UserError(
            f"{source}: every point has the same penetration; nothing to fit a slope to"
        )
    (k, b), (k_std, b_std) = _affine(x_m, f_n)
    knee: Knee | None = None
    line_ssr = float(np.sum((k * x_m + b - f_n) ** 2))
    hinge = _hinge(x_m, f_n)
    if hinge is not None and hinge[4] * _HINGE_GAIN < line_ssr and 0 < hinge[2] < hinge[3]:
        x_knee, x_zero, k_below, _k_above, _ssr = hinge
        above = x_m >= x_knee
        (k, b), (k_std, b_std) = _affine(x_m[above], f_n[above])
        # its depth from where the softer part meets zero force: the surface, for a contact log
        knee = Knee(x_knee - x_zero, k_below, "in data")
    elif not from_contact and b < -_INTERCEPT_SIGMAS * b_std:
        x_first = float(np.min(x_m))
        if 0.0 < -b / k < x_first:  # zero force short of the first point: softer before it
            f_first = float(f_n[int(np.argmin(x_m))])
            knee = Knee(x_first, f_first / x_first, "before the first point")
    return StiffnessFit(float(k), float(k_std), float(b), float(b_std), int(x_m.size), source, knee)


def fit_file(path: str | Path) -> StiffnessFit:
    """Fit a Table-I-like CSV or a contact log (MCAP, recognised by its magic)."""
    p = Path(path)
    if not p.is_file():
        raise UserError(f"no such file: {p}; give a CSV (x_mm,force_n) or an MCAP contact log")
    with p.open("rb") as fh:
        is_mcap = fh.read(len(MAGIC)) == MAGIC
    if is_mcap:
        from cellctl.logbook import read_log

        x, f = contact_points(read_log(p).samples)
        return fit(x, f, f"{p} (contact samples)", from_contact=True)
    x, f = read_csv(p)
    return fit(x, f, str(p))
