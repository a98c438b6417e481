"""Paper-style figures of contact runs: velocity, position and force over time (PNG files).

Like the paper's Figs 3-8: three stacked panels sharing the time axis, velocity [mm/s] on top,
position [mm] in the middle, force [N] at the bottom, with the desired force and the metrics'
contact and settle instants marked. Drawing uses matplotlib's object API with the Agg canvas
(no display, no global pyplot state), so it works in CI and in worker processes. Writes only the
PNG paths it is given.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import numpy.typing as npt
from matplotlib.axes import Axes
from matplotlib.backends.backend_agg import FigureCanvasAgg
from matplotlib.figure import Figure

from cellctl.metrics import ContactMetrics

_DPI = 110
_FORCE_COLOUR = "tab:red"
_MARK_COLOUR = "0.45"


@dataclass(frozen=True)
class RunTrace:
    """One run's record in SI units, time from the start of the approach."""

    label: str
    t_s: npt.NDArray[np.float64]
    z_m: npt.NDArray[np.float64]
    vz_m_per_s: npt.NDArray[np.float64]
    fz_n: npt.NDArray[np.float64]


def _new_figure(height_in: float) -> Figure:
    fig = Figure(figsize=(7.0, height_in), dpi=_DPI, layout="constrained")
    FigureCanvasAgg(fig)  # attaching an Agg canvas lets savefig render without pyplot
    return fig


def plot_run(
    trace: RunTrace,
    path: Path,
    *,
    force_desired_n: float | None = None,
    metrics: ContactMetrics | None = None,
    surface_z_m: float | None = None,
) -> Path:
    """Draw one run as velocity / position / force panels and save it as a PNG at ``path``."""
    fig = _new_figure(6.5)
    ax_v, ax_z, ax_f = fig.subplots(3, 1, sharex=True)
    t = trace.t_s
    ax_v.plot(t, trace.vz_m_per_s * 1e3, lw=1.0)
    ax_v.set_ylabel("velocity [mm/s]")
    ax_z.plot(t, trace.z_m * 1e3, lw=1.0)
    ax_z.set_ylabel("position [mm]")
    if surface_z_m is not None:
        ax_z.axhline(surface_z_m * 1e3, color=_MARK_COLOUR, lw=0.8, ls=":", label="true surface")
        ax_z.legend(loc="upper right", fontsize=8)
    ax_f.plot(t, trace.fz_n, lw=0.8, color=_FORCE_COLOUR)
    ax_f.set_ylabel("force [N]")
    ax_f.set_xlabel("time [s]")
    if force_desired_n is not None:
        ax_f.axhline(force_desired_n, color=_MARK_COLOUR, lw=0.8, ls="--", label="F_d")
    if metrics is not None:
        _mark_metrics(ax_f, metrics)
    if force_desired_n is not None or metrics is not None:
        ax_f.legend(loc="upper right", fontsize=8)
    for ax in (ax_v, ax_z, ax_f):
        ax.grid(True, lw=0.3)
    fig.suptitle(trace.label, fontsize=10)
    path.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(str(path), dpi=_DPI)
    return path


def _mark_metrics(ax: Axes, metrics: ContactMetrics) -> None:
    """Vertical lines at contact and settle, and the peak in the legend."""
    if metrics.contact_time_s is not None:
        peak = "" if metrics.peak_force_n is None else f", peak {metrics.peak_force_n:.1f} N"
        ax.axvline(
            metrics.contact_time_s,
            color=_MARK_COLOUR,
            lw=0.8,
            label=f"contact {metrics.contact_time_s:.2f} s{peak}",
        )
    if metrics.settle_time_s is not None:
        ax.axvline(
            metrics.settle_time_s,
            color=_MARK_COLOUR,
            lw=0.8,
            ls="-.",
            label=f"settled {metrics.settle_time_s:.2f} s",
        )


def plot_overlay(
    traces: Sequence[RunTrace],
    path: Path,
    *,
    title: str,
    force_desired_n: float | None = None,
) -> Path:
    """Several runs on the same three panels (e.g. GUARDED over stiffness x offset)."""
    if not traces:
        raise ValueError("plot_overlay needs at least one trace")
    fig = _new_figure(7.0)
    ax_v, ax_z, ax_f = fig.subplots(3, 1, sharex=True)
    for tr in traces:
        ax_v.plot(tr.t_s, tr.vz_m_per_s * 1e3, lw=0.8, label=tr.label)
        ax_z.plot(tr.t_s, tr.z_m * 1e3, lw=0.8)
        ax_f.plot(tr.t_s, tr.fz_n, lw=0.6)
    if force_desired_n is not None:
        ax_f.axhline(force_desired_n, color=_MARK_COLOUR, lw=0.8, ls="--")
    ax_v.set_ylabel("velocity [mm/s]")
    ax_z.set_ylabel("position [mm]")
    ax_f.set_ylabel("force [N]")
    ax_f.set_xlabel("time [s]")
    ax_z.legend(
        ax_v.get_lines(), [tr.label for tr in traces], loc="upper right", fontsize=6, ncol=2
    )
    for ax in (ax_v, ax_z, ax_f):
        ax.grid(True, lw=0.3)
    fig.suptitle(title, fontsize=10)
    path.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(str(path), dpi=_DPI)
    return path
