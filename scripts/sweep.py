"""Run a grid of cases on the simulated cell in parallel processes and check the grid's targets.

    python scripts/sweep.py GRID.yaml --out DIR [--json] [--jobs 2] [--only NAME]

Each case composes a fresh cell (a cold-start PLC program, the plant of the case with its
``plant_overrides`` deep-merged into the plant file, the case's scenario), commits the preset's
parameters plus the case's ``params`` through the PLC's ADS contract, arms, starts the pass and
records ``duration_s`` from START_PASS. A hook per cycle keeps what the metrics need: the PLC's
measured position, velocity and compensated force (``GVL_Ads.stStatus``), its state, and the
plant's true normal contact force. Every metric is computed on the TRUE force (``fn_true_n``).

Grid file (YAML)::

    defaults: {plant: fast-cell, preset: guarded-fast-cell, duration_s: 3.0,
               targets: {peak_force_n: 12.5, contact_time_s: 1.0, ...}}
    cases:
      - name: tau-40ms
        plant_overrides: {drive: {tau_s: 0.040}}        # deep-merged into the plant file
        scenario: {surface_offset_mm: 0, stiffness_n_per_m: 19163, seed: 3}
        params: {fToolMass: 0.8}                         # ST_Params on top of the preset
        matrix: {surface_offset_mm: [-5, 0, 5], seed: [1, 2, 3]}  # optional: one case each
        targets: {peak_force_n: 15.0}                    # on top of the defaults' targets

Targets (all optional, ``null`` drops a default; a missing metric fails the target it is needed
for): ``peak_force_n``, ``contact_time_s``, ``settle_after_contact_s`` (maxima), ``liftoffs``
(maximum count),
``no_oscillation``, ``no_fault`` (booleans), ``traverse_band_n`` (max |F_n - F_d| over the
whole TRAVERSE) and ``completes`` (the pass ends in IDLE after its retract).

Writes one CSV per case to DIR (``t_s, x_m, y_m, z_m, vx_m_per_s, vy_m_per_s, vz_m_per_s, fx_n,
fy_n, fz_n, fn_true_n, state``, t from START_PASS), prints with --json one JSON array (per case:
name, log, the metrics, fault, missed targets), on stderr the wall time, the CPU time of the
sweep and its workers and the load average (on a shared machine the wall time alone says little),
and exits 1 if a case misses a target, 2 on a bad grid file.
"""

from __future__ import annotations

import argparse
import os
import resource
import sys
import time
from collections.abc import Sequence
from pathlib import Path

REPO = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(REPO))

from scripts.sweep_grid import GridError, load_grid  # noqa: E402
from scripts.sweep_run import print_rows, run_grid  # noqa: E402


def main(argv: Sequence[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("grid", type=Path, help="grid file (YAML), e.g. config/sweeps/robust.yaml")
    ap.add_argument("--out", type=Path, required=True, help="directory for the CSV logs")
    ap.add_argument("--json", action="store_true", help="print the JSON array of cases")
    ap.add_argument("--jobs", type=int, default=2, help="worker processes (default 2)")
    ap.add_argument("--only", help="run only the cases whose name starts with this")
    args = ap.parse_args(argv)
    if args.jobs < 1:
        print(f"sweep: --jobs must be >= 1, got {args.jobs}", file=sys.stderr)
        return 2
    try:
        cases = load_grid(args.grid)
    except GridError as exc:
        print(f"sweep: {exc}", file=sys.stderr)
        return 2
    if args.only:
        cases = [c for c in cases if c.name.startswith(args.only)]
        if not cases:
            print(f"sweep: no case of {args.grid} starts with {args.only!r}", file=sys.stderr)
            return 2
    t0 = time.perf_counter()
    cpu0_s = _cpu_s()
    rows = run_grid(cases, args.out, jobs=args.jobs)
    wall_s = time.perf_counter() - t0
    cpu_s = _cpu_s() - cpu0_s
    missed = [r for r in rows if r["missed"]]
    if args.json:
        print_rows(rows)
    for r in missed:
        print(f"MISSED {r['name']}: {'; '.join(r['missed'])}", file=sys.stderr)
    load_1, load_5, _ = os.getloadavg()
    print(
        f"sweep: {len(rows)} cases, {len(missed)} missed, wall time {wall_s:.1f} s "
        f"({args.jobs} jobs), CPU time {cpu_s:.1f} s ({cpu_s / len(rows):.2f} s per case), "
        f"load average {load_1:.1f} (1 min) {load_5:.1f} (5 min) on {os.cpu_count()} CPUs",
        file=sys.stderr,
    )
    return 1 if missed else 0


def _cpu_s() -> float:
    """User + system CPU time of this process and its finished workers [s]."""
    own = resource.getrusage(resource.RUSAGE_SELF)
    workers = resource.getrusage(resource.RUSAGE_CHILDREN)
    return own.ru_utime + own.ru_stime + workers.ru_utime + workers.ru_stime


if __name__ == "__main__":
    raise SystemExit(main())
