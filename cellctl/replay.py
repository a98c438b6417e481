"""Replaying a logbook: its passes, their contact metrics, a paper-style figure and a CSV export.

A pass is a run of samples in the pass states (APPROACH, CONTACT, TRAVERSE, RETRACT, HOLD) that
begins in APPROACH; the state values come from the names the log carries (the PLC's
``E_CellState``). Each pass gets the metrics of :mod:`cellctl.metrics` on the unfiltered normal
force over its approach, contact and traverse (up to its first RETRACT sample: the retract's
lift-off is no lift-off), with times from the start of its approach (as
``scripts/reproduce_paper.py`` computes them), plus its start, duration and the samples lost
inside it. Reads the log; writes only the
PNG and CSV paths it is given.
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from cellctl.errors import LogError
from cellctl.logbook import LogData, sample_gaps
from cellctl.metrics import ContactMetrics, pass_metrics
from cellctl.plots import RunTrace, plot_overlay, plot_run
from cellctl.samples import SAMPLE_DTYPE

PASS_STATES = ("APPROACH", "CONTACT", "TRAVERSE", "RETRACT", "HOLD")
FORCE_DESIRED_KEY = "fForceDesired"


@dataclass(frozen=True)
class PassResult:
    number: int  # 1-based, in log order
    first: int  # index of its first sample in the log
    end: int  # one past its last sample
    start_t_s: float  # PLC time of its first (APPROACH) sample
    duration_s: float
    samples: int
    lost_samples: int
    end_state: str  # state of the sample after the pass ("" at the end of the log)
    force_desired_n: float | None
    metrics: ContactMetrics

    def row(self) -> dict[str, Any]:
        m = self.metrics

        def r(v: float | None, digits: int) -> float | None:
            return None if v is None else round(v, digits)

        return {
            "pass": self.number,
            "start_t_s": round(self.start_t_s, 6),
            "duration_s": round(self.duration_s, 6),
            "samples": self.samples,
            "lost_samples": self.lost_samples,
            "end_state": self.end_state,
            "force_desired_n": self.force_desired_n,
            "contact_time_s": r(m.contact_time_s, 6),
            "peak_force_n": r(m.peak_force_n, 4),
            "settle_after_contact_s": r(m.settle_after_contact_s, 6),
            "liftoffs": m.liftoffs,
            "sustained_oscillation": m.sustained_oscillation,
        }


def force_desired_n(log: LogData) -> float | None:
    """F_d from the log's parameter block metadata (any map with ``fForceDesired``)."""
    for entries in log.metadata.values():
        if FORCE_DESIRED_KEY in entries:
            try:
                return float(entries[FORCE_DESIRED_KEY])
            except ValueError:
                return None
    return None


def _state_values(log: LogData) -> dict[str, int]:
    if not log.state_names:
        raise LogError(
            "the log names no states (no cellctl.state_names metadata): cannot find passes"
        )
    return {name: value for value, name in log.state_names.items()}


def pass_bounds(log: LogData) -> list[tuple[int, int]]:
    """(first, end) sample indices of each pass."""
    values = _state_values(log)
    in_pass = np.isin(log.samples["state"], [values[s] for s in PASS_STATES if s in values])
    edges = np.diff(np.concatenate(([0], in_pass.astype(np.int8), [0])))
    starts, ends = np.flatnonzero(edges == 1), np.flatnonzero(edges == -1)
    approach = values.get("APPROACH")
    bounds = []
    for a, b in zip(starts, ends, strict=True):
        hit = np.flatnonzero(log.samples["state"][a:b] == approach)
        if hit.size:  # a pass begins at its approach (a HOLD or RETRACT alone is no pass)
            bounds.append((int(a + hit[0]), int(b)))
    return bounds


def passes(log: LogData, force_n: float | None = None) -> list[PassResult]:
    """Every pass of the log with its metrics; ``force_n`` overrides F_d from the metadata."""
    f_d = force_n if force_n is not None else force_desired_n(log)
    s = log.samples
    values = _state_values(log)
    out = []
    for k, (a, b) in enumerate(pass_bounds(log), start=1):
        seg = s[a:b]
        t = seg["t_s"]
        metrics = pass_metrics(
            t, seg["fn"], seg["state"], values.get("RETRACT", -1), 0.0 if f_d is None else f_d
        )
        if f_d is None:  # without F_d there is no settle band: say so rather than guess
            metrics = dataclasses.replace(metrics, settle_time_s=None, settle_after_contact_s=None)
        _gaps, lost = sample_gaps(seg["cycle"])
        end_state = (
            "" if b >= s.size else log.state_names.get(int(s["state"][b]), str(s["state"][b]))
        )
        out.append(
            PassResult(
                k,
                a,
                b,
                float(t[0]),
                float(t[-1] - t[0]),
                int(seg.size),
                lost,
                end_state,
                f_d,
                metrics,
            )
        )
    return out


def _trace(log: LogData, p: PassResult, label: str) -> RunTrace:
    seg = log.samples[p.first : p.end]
    t = seg["t_s"] - seg["t_s"][0]
    return RunTrace(label, t, seg["z"].copy(), seg["vz"].copy(), seg["fn"].copy())


def plot_passes(log: LogData, results: list[PassResult], path: Path, title: str) -> Path:
    """One pass: velocity / position / force with its metrics marked; several: overlaid."""
    if not results:
        raise LogError("the log has no pass (no APPROACH sample) to plot")
    if len(results) == 1:
        p = results[0]
        return plot_run(
            _trace(log, p, f"{title}: pass 1"), path, force_desired_n=p.force_desired_n,
            metrics=dataclasses.replace(p.metrics),
        )  # fmt: skip
    traces = [_trace(log, p, f"pass {p.number}") for p in results]
    return plot_overlay(traces, path, title=title, force_desired_n=results[0].force_desired_n)


def write_csv(log: LogData, path: Path) -> Path:
    """Every sample row, with its state's name and pass number (0 outside a pass)."""
    s = log.samples
    pass_no = np.zeros(s.size, dtype=np.int64)
    for k, (a, b) in enumerate(pass_bounds(log), start=1):
        pass_no[a:b] = k
    names = np.array(
        [log.state_names.get(int(v), str(v)) for v in range(int(s["state"].max(initial=0)) + 1)]
    )
    state_name = names[np.clip(s["state"], 0, None)] if s.size else np.zeros(0, str)
    cols = [np.char.mod("%d", s["cycle"]), np.char.mod("%.6f", s["t_s"])]
    for name in SAMPLE_DTYPE.names[2:]:  # type: ignore[index]
        fmt = "%d" if name in ("state", "contact") else "%.9g"
        cols.append(np.char.mod(fmt, s[name].astype(np.int64) if fmt == "%d" else s[name] + 0.0))
    cols += [state_name, np.char.mod("%d", pass_no)]
    path.parent.mkdir(parents=True, exist_ok=True)
    header = ",".join([*SAMPLE_DTYPE.names, "state_name", "pass"])  # type: ignore[misc]
    with path.open("w") as fh:
        fh.write(header + "\n")
        if s.size:
            fh.write("\n".join(",".join(r) for r in zip(*cols, strict=True)) + "\n")
    return path
