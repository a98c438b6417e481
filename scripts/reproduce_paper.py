"""Reproduce the paper's experiments, and GUARDED over stiffness x surface offset, in simulation.

Runs the cell's real PLC program (plc/, through the soft PLC) against the reference plants
(fakes.cell.Cell), stepped as fast as the host allows. Parameters go in through the PLC's ADS
contract (GVL_Ads.stParams + nParamsCommit), mode changes through GVL_Ads.stCommand, and the
record comes out of the PLC's sample ring buffer (GVL_Ads.aSamples): the same symbols a
supervisor uses over ADS, here read and written through the Cell.

    python scripts/reproduce_paper.py --out DIR --json [--only paper|guarded] [--jobs 2]

Writes one CSV per run to DIR (t_s,z_m,vz_m_per_s,fz_n,state; t from the start of the approach,
fz_n the unfiltered normal force the PLC measured), one paper-style PNG per run plus an overlay
per GUARDED plant, and with --json prints a JSON array with one object per run (the metrics, the
CSV path, and the fault the PLC latched, if any). --check exits 1 when a target of issue 3 is
missed (the list goes to stderr).
"""

from __future__ import annotations

import argparse
import csv
import json
import sys
from collections.abc import Iterable, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

REPO = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(REPO))

from cellctl.metrics import ContactMetrics, contact_metrics  # noqa: E402
from cellctl.plots import RunTrace, plot_overlay, plot_run  # noqa: E402
from scripts.cell_driver import CellDriver, load_preset, map_isolated, new_cell  # noqa: E402

PAPER_K_E_N_PER_M = 19163.0
GUARDED_STIFFNESSES_N_PER_M = (1000.0, 3000.0, 19163.0)
GUARDED_OFFSETS_MM = (-5.0, 0.0, 5.0)
PLANTS = ("fast-cell", "paper-cell")


@dataclass(frozen=True)
class Case:
    """One simulated run: a preset on a plant with the true surface's stiffness and offset."""

    config: str  # E1a ... E3b, or GUARDED
    preset: str  # file stem under config/presets/
    plant: str  # fast-cell | paper-cell
    stiffness_n_per_m: float
    surface_offset_mm: float
    duration_s: float  # recorded from the start of the approach
    seed: int = 1
    overrides: dict[str, Any] = field(default_factory=dict)

    @property
    def run_id(self) -> str:
        seed = "" if self.seed == 1 else f"_seed{self.seed}"
        return (
            f"{self.config}_{self.plant}_k{self.stiffness_n_per_m:.0f}"
            f"_off{self.surface_offset_mm:+.0f}mm{seed}"
        )


def paper_cases() -> list[Case]:
    """The paper's six configurations on paper-cell (durations cover contact, settling, 1 s)."""
    spec = (("E1a", 6.0), ("E1b", 10.0), ("E2a", 4.0), ("E2b", 5.0), ("E3a", 5.0), ("E3b", 5.0))
    return [Case(c, c.lower(), "paper-cell", PAPER_K_E_N_PER_M, 0.0, d) for c, d in spec]


def guarded_cases(
    plants: Iterable[str] = PLANTS,
    stiffnesses: Iterable[float] = GUARDED_STIFFNESSES_N_PER_M,
    offsets_mm: Iterable[float] = GUARDED_OFFSETS_MM,
    seeds: Iterable[int] = (1,),
) -> list[Case]:
    """GUARDED over plant x stiffness x surface offset (x sensor noise seed), own preset each."""
    offs, ks, sds = tuple(offsets_mm), tuple(stiffnesses), tuple(seeds)
    cases = []
    for plant in plants:
        duration_s = 3.0 if plant == "fast-cell" else 4.0
        for k in ks:
            for off in offs:
                for seed in sds:
                    preset = f"guarded-{plant}"
                    cases.append(Case("GUARDED", preset, plant, k, off, duration_s, seed))
    return cases


@dataclass
class RunResult:
    case: Case
    trace: RunTrace
    state: list[str]
    metrics: ContactMetrics
    force_desired_n: float
    fault: str | None  # the PLC's latched fault at the end of the run, None when there was none

    def row(self, log: str | None) -> dict[str, Any]:
        c, m = self.case, self.metrics
        return {
            "config": c.config,
            "plant": c.plant,
            "stiffness_n_per_m": c.stiffness_n_per_m,
            "surface_offset_mm": c.surface_offset_mm,
            "contact_time_s": _rounded(m.contact_time_s, 6),
            "peak_force_n": _rounded(m.peak_force_n, 4),
            "settle_after_contact_s": _rounded(m.settle_after_contact_s, 6),
            "liftoffs": m.liftoffs,
            "sustained_oscillation": m.sustained_oscillation,
            "log": log,
            "fault": self.fault,
        }


def _rounded(value: float | None, digits: int) -> float | None:
    """Sample times are whole milliseconds: drop the float noise of differences for printing."""
    return None if value is None else round(value, digits)


def run_case(case: Case) -> RunResult:
    """Compose a fresh cell, arm, start the pass, and record ``case.duration_s`` of it."""
    cell = new_cell(case.plant, case.surface_offset_mm, case.stiffness_n_per_m, seed=case.seed)
    drv = CellDriver(cell)
    params = {**load_preset(case.preset), **case.overrides}
    drv.commit_params(params)
    drv.request("ARM")
    drv.wait_for(lambda: bool(drv.read("GVL_Ads.stStatus.bReady")), timeout_s=3.0, what="ready")
    drv.start_recording()
    drv.request("START_PASS")
    drv.run_for(case.duration_s)
    rec = drv.recording(from_state="APPROACH")
    f_d = float(params.get("fForceDesired", drv.read("GVL_Ads.stParamsActive.fForceDesired")))
    label = (
        f"{case.config} on {case.plant}: k_e {case.stiffness_n_per_m:.0f} N/m, "
        f"surface {case.surface_offset_mm:+.0f} mm"
    )
    trace = RunTrace(label, rec.t_s, rec.z_m, rec.vz_m_per_s, rec.fn_n)
    metrics = contact_metrics(trace.t_s, trace.fz_n, f_d, start_s=0.0)
    fault = drv.fault()
    return RunResult(case, trace, rec.state, metrics, f_d, None if fault == "NONE" else fault)


def write_csv(result: RunResult, path: Path) -> Path:
    tr = result.trace
    path.parent.mkdir(parents=True, exist_ok=True)
    with path.open("w", newline="") as fh:
        w = csv.writer(fh)
        w.writerow(["t_s", "z_m", "vz_m_per_s", "fz_n", "state"])
        for t, z, v, f, s in zip(tr.t_s, tr.z_m, tr.vz_m_per_s, tr.fz_n, result.state, strict=True):
            w.writerow([f"{t:.3f}", f"{z:.7f}", f"{v:.6f}", f"{f:.4f}", s])
    return path


# ---- issue 3's targets ----------------------------------------------------------------------
def check_targets(rows: Sequence[dict[str, Any]]) -> list[str]:
    """Every target of issue 3 that the rows miss, as readable lines (empty: all met)."""
    failures: list[str] = []

    def need(ok: bool, row: dict[str, Any], what: str) -> None:
        if not ok:
            failures.append(
                f"{row['config']} {row['plant']} k={row['stiffness_n_per_m']:.0f} "
                f"off={row['surface_offset_mm']:+.0f}mm: {what} ({_brief(row)})"
            )

    for r in rows:
        tc, pk, st = r["contact_time_s"], r["peak_force_n"], r["settle_after_contact_s"]
        cfg = r["config"]
        if r.get("fault"):
            need(False, r, f"the PLC faulted ({r['fault']})")
        if tc is None:
            need(False, r, "never touched the surface")
            continue
        if cfg == "E1a":
            need(pk >= 45.0, r, "peak >= 45 N")
            need(1.8 <= tc <= 2.8, r, "contact in 1.8-2.8 s")
        elif cfg == "E1b":
            need(tc >= 4.5, r, "contact >= 4.5 s")
        elif cfg == "E2a":
            need(pk < 40.0, r, "peak < 40 N")
            need(tc <= 1.2, r, "contact <= 1.2 s")
            need(st is not None, r, "settles")
            need(r["sustained_oscillation"] is False, r, "no sustained oscillation")
        elif cfg == "E2b":
            rings = r["liftoffs"] > 0 or r["sustained_oscillation"] or st is None or st > 2.0
            need(bool(rings), r, "rings (lift-off, oscillation or settling > 2 s)")
        elif cfg in ("E3a", "E3b"):
            need(st is None, r, "never settles at 10 +- 1 N")
        elif cfg == "GUARDED":
            fast = r["plant"] == "fast-cell"
            peak_max = (11.5 if r["surface_offset_mm"] == 0.0 else 12.5) if fast else 14.0
            need(pk <= peak_max, r, f"peak <= {peak_max} N")
            need(tc <= (1.0 if fast else 2.3), r, "first contact in time")
            need(st is not None and st <= (0.35 if fast else 1.0), r, "settled in time")
            if fast:
                need(r["liftoffs"] == 0, r, "no lift-off")
                need(r["sustained_oscillation"] is False, r, "no oscillation")
    return failures


def _brief(row: dict[str, Any]) -> str:
    return ", ".join(
        f"{k}={row[k]}"
        for k in (
            "contact_time_s",
            "peak_force_n",
            "settle_after_contact_s",
            "liftoffs",
            "sustained_oscillation",
        )
    )


# ---- CLI ------------------------------------------------------------------------------------
def run_cases(cases: Sequence[Case], jobs: int = 2) -> list[RunResult]:
    """Every case on its own cold-start PLC, ``jobs`` at a time."""
    return map_isolated(run_case, cases, jobs)


def main(argv: Sequence[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--out", type=Path, required=True, help="directory for CSV logs and PNGs")
    ap.add_argument("--json", action="store_true", help="print the JSON array of runs")
    ap.add_argument("--only", choices=("paper", "guarded"), help="run one group only")
    ap.add_argument("--jobs", type=int, default=2, help="worker processes (default 2)")
    ap.add_argument(
        "--seeds", type=int, default=1, help="GUARDED: repeat the grid with N noise seeds"
    )
    ap.add_argument("--no-figures", action="store_true", help="skip the PNG figures")
    ap.add_argument("--check", action="store_true", help="exit 1 if a target of issue 3 is missed")
    args = ap.parse_args(argv)
    cases: list[Case] = []
    if args.only in (None, "paper"):
        cases += paper_cases()
    if args.only in (None, "guarded"):
        cases += guarded_cases(seeds=range(1, args.seeds + 1))
    results = run_cases(cases, args.jobs)
    out: Path = args.out
    rows = []
    for res in results:
        log = write_csv(res, out / f"{res.case.run_id}.csv")
        rows.append(res.row(str(log)))
        if not args.no_figures:
            surface_z_m = res.case.surface_offset_mm * 1e-3
            plot_run(
                res.trace,
                out / f"{res.case.run_id}.png",
                force_desired_n=res.force_desired_n,
                metrics=res.metrics,
                surface_z_m=surface_z_m,
            )
    if not args.no_figures:
        for plant in PLANTS:
            group = [
                RunTrace(
                    f"k_e {r.case.stiffness_n_per_m:.0f}, {r.case.surface_offset_mm:+.0f} mm",
                    r.trace.t_s,
                    r.trace.z_m,
                    r.trace.vz_m_per_s,
                    r.trace.fz_n,
                )
                for r in results
                if r.case.config == "GUARDED" and r.case.plant == plant and r.case.seed == 1
            ]
            if group:
                plot_overlay(
                    group,
                    out / f"GUARDED_{plant}_overlay.png",
                    title=f"GUARDED on {plant}: k_e x surface offset",
                    force_desired_n=10.0,
                )
    if args.json:
        print(json.dumps(rows, indent=2))
    failures = check_targets(rows)
    for line in failures:
        print("MISSED", line, file=sys.stderr)
    return 1 if (args.check and failures) else 0


if __name__ == "__main__":
    raise SystemExit(main())
