"""Run the cases of a sweep on the simulated cell, compute their metrics and check their targets.

The cases run in ``jobs`` forked workers, each case on a cold-start PLC program: a worker's first
case takes the loaded, unrun program it inherited from the parent, every further case the same
program after ``Runtime.reset()`` (a cold start in place: no reload, no new process). The
supervisor side goes through the PLC's ADS symbols (``CellDriver``); a per-cycle hook reads the
PLC's status (``GVL_Ads.stStatus``: measured position, velocity, compensated force, state) and
the plant's true normal force, which is what every metric here is computed on. Writes one CSV
per case; nothing else touches a file.
"""

from __future__ import annotations

import csv
import json
import multiprocessing
from collections.abc import Callable, Sequence
from pathlib import Path
from typing import Any

import numpy as np
import yaml

from cellctl.metrics import contact_metrics, max_deviation_n
from fakes.cell import Cell
from fakes.config import load_sim
from fakes.iomap import IoMap
from fakes.plant import Plant
from scripts.cell_driver import (
    CONFIG_DIR,
    IO_MAP,
    PLC_PROJECT,
    CellDriver,
    load_preset,
    preload_runtime,
    take_fresh_runtime,
)
from scripts.sweep_grid import SweepCase, deep_merge

COLUMNS = (
    "t_s",
    "x_m",
    "y_m",
    "z_m",
    "vx_m_per_s",
    "vy_m_per_s",
    "vz_m_per_s",
    "fx_n",
    "fy_n",
    "fz_n",
    "fn_true_n",
    "state",
)
MAXIMA = ("peak_force_n", "contact_time_s", "settle_after_contact_s", "liftoffs", "traverse_band_n")
_LAG2 = "MAIN.fbSequencer.fbControl.fLag2Estimate"
_STATUS = ("fPosX", "fPosY", "fPosZ", "fVelX", "fVelY", "fVelZ", "fFx", "fFy", "fFz")


# Files every case needs, read once in the parent before the children fork (YAML parsing
# would otherwise cost each case about as much as a second of simulated time).
_PLANT_FILES: dict[str, dict[str, Any]] = {}
_PRESETS: dict[str, dict[str, Any]] = {}
_IO_MAPS: dict[str, IoMap] = {}


def _prepare(cases: Sequence[SweepCase]) -> None:
    for case in cases:
        if case.plant not in _PLANT_FILES:
            path = CONFIG_DIR / "plants" / f"{case.plant}.yaml"
            _PLANT_FILES[case.plant] = yaml.safe_load(path.read_text())
        if case.preset not in _PRESETS:
            _PRESETS[case.preset] = load_preset(case.preset)
    if IO_MAP not in _IO_MAPS:
        _IO_MAPS[IO_MAP] = IoMap.from_file(CONFIG_DIR / IO_MAP)


_worker_runtime: Any = None  # this worker's runtime, reset before each of its cases


def _cold_runtime() -> Any:
    """This process's runtime in its cold-start state (see the module docstring)."""
    global _worker_runtime
    if _worker_runtime is None:
        _worker_runtime = take_fresh_runtime()
    else:
        _worker_runtime.reset()
    return _worker_runtime


def new_case_cell(case: SweepCase) -> Cell:
    """A fresh cell for the case: cold-start PLC, the plant file with the overrides merged in."""
    _prepare([case])
    sim = {
        "plant": deep_merge(_PLANT_FILES[case.plant], case.plant_overrides),
        "scenario": case.scenario,
        "plc_project": str(PLC_PROJECT),
        "io_map": IO_MAP,
    }
    config = load_sim(sim, base_dir=CONFIG_DIR)
    plant = Plant(config.plant_params)
    return Cell(_cold_runtime(), plant, _IO_MAPS[IO_MAP], config=config)


class _Recorder:
    """Cell hook: one row per cycle (PLC status of the cycle, the plant's true normal force)."""

    def __init__(self, cell: Cell) -> None:
        self.rows: list[tuple[Any, ...]] = []
        acc = cell.runtime.accessor
        self._get: list[Callable[[], Any]] = [
            acc(f"GVL_Ads.stStatus.{n}")[0] for n in ("fTime", "eState", *_STATUS)
        ]
        # The PLC's cycle n measured the plant as it was after step n - 1: pair it with that.
        self._fn_prev = float(cell.plant.normal_force_n)

    def __call__(self, cell: Cell) -> None:
        self.rows.append((*(g() for g in self._get), self._fn_prev))
        self._fn_prev = float(cell.plant.normal_force_n)


def run_case(case: SweepCase, out_dir: Path) -> dict[str, Any]:
    """Compose, arm, run the pass for ``duration_s`` from START_PASS; the case's row."""
    cell = new_case_cell(case)
    drv = CellDriver(cell)
    params = {**_PRESETS[case.preset], **case.params}
    drv.commit_params(params)
    drv.request("ARM")
    drv.wait_for(lambda: bool(drv.read("GVL_Ads.stStatus.bReady")), timeout_s=3.0, what="ready")
    rec = _Recorder(cell)
    cell.add_hook(rec)
    drv.request("START_PASS")
    drv.run_for(case.duration_s)
    cell.remove_hook(rec)
    state_names = {v: drv.enum_name("E_CellState", v) for v in {int(r[1]) for r in rec.rows}}
    approach = drv.enum_value("E_CellState", "APPROACH")
    first = next(i for i, r in enumerate(rec.rows) if int(r[1]) == approach)
    rows = rec.rows[first:]
    t = np.array([float(r[0]) for r in rows])
    t -= t[0]
    fn = np.array([float(r[-1]) for r in rows])
    states = [state_names[int(r[1])] for r in rows]
    f_d = float(drv.read("GVL_Ads.stParamsActive.fForceDesired"))
    # a pass ends with its retract, where the force goes to zero by design: the contact
    # metrics cover the pass up to the retract
    end = next((i for i, s in enumerate(states) if s in ("RETRACT", "IDLE", "FAULT")), len(t))
    metrics = contact_metrics(t[:end], fn[:end], f_d, start_s=0.0)
    traverse = [i for i, s in enumerate(states) if s == "TRAVERSE"]
    band = (
        max_deviation_n(t, fn, f_d, float(t[traverse[0]]), float(t[traverse[-1]]))
        if traverse
        else None
    )
    fault = drv.fault()
    log = out_dir / f"{case.file_stem}.csv"
    _write_csv(log, t, rows, states)
    row: dict[str, Any] = {
        "name": case.name,
        "log": str(log),
        "contact_time_s": _rounded(metrics.contact_time_s, 6),
        "peak_force_n": _rounded(metrics.peak_force_n, 4),
        "settle_after_contact_s": _rounded(metrics.settle_after_contact_s, 6),
        "liftoffs": metrics.liftoffs,
        "sustained_oscillation": metrics.sustained_oscillation,
        "fault": None if fault == "NONE" else fault,
        "traverse_band_n": _rounded(band, 4),
        "completed": bool(traverse) and states[-1] == "IDLE" and fault == "NONE",
        "lag_estimate_s": _rounded(float(drv.read("GVL_Ads.stStatus.fTauEstimate")), 5),
        # the second-order term of the identified loop, 1/w^2 (0: first order)
        "lag2_estimate_s2": _rounded(float(cell.runtime.read(_LAG2)), 9),
    }
    row["missed"] = check_targets(row, case.targets)
    return row


def _rounded(value: float | None, digits: int) -> float | None:
    return None if value is None else round(value, digits)


def _write_csv(path: Path, t: Any, rows: Sequence[tuple[Any, ...]], states: list[str]) -> None:
    path.parent.mkdir(parents=True, exist_ok=True)
    with path.open("w", newline="") as fh:
        w = csv.writer(fh)
        w.writerow(COLUMNS)
        for ti, r, s in zip(t, rows, states, strict=True):
            x, y, z, vx, vy, vz, fx, fy, fz = (float(v) for v in r[2:11])
            w.writerow(
                [
                    f"{ti:.3f}",
                    f"{x:.7f}",
                    f"{y:.7f}",
                    f"{z:.7f}",
                    f"{vx:.6f}",
                    f"{vy:.6f}",
                    f"{vz:.6f}",
                    f"{fx:.4f}",
                    f"{fy:.4f}",
                    f"{fz:.4f}",
                    f"{float(r[-1]):.4f}",
                    s,
                ]
            )


def check_targets(row: dict[str, Any], targets: dict[str, Any]) -> list[str]:
    """The targets a case's row misses, as readable phrases (empty: all met)."""
    missed: list[str] = []

    def at_most(key: str, limit: float) -> None:
        value = row[key]
        if value is None or value > limit:
            missed.append(f"{key} {value} > {limit}")

    for key, limit in targets.items():
        if key in MAXIMA:
            at_most(key, float(limit))
        elif key == "no_oscillation" and limit and row["sustained_oscillation"] is not False:
            missed.append(f"sustained_oscillation {row['sustained_oscillation']}")
        elif key == "no_fault" and limit and row["fault"] is not None:
            missed.append(f"fault {row['fault']}")
        elif key == "completes" and limit and not row["completed"]:
            missed.append("the pass did not complete")
    return missed


def _run_one(job: tuple[SweepCase, Path]) -> dict[str, Any]:
    return run_case(*job)


def run_grid(cases: Sequence[SweepCase], out_dir: Path, jobs: int = 2) -> list[dict[str, Any]]:
    """Every case on a cold-start PLC, ``jobs`` at a time, rows in case order.

    Exceptions raised in a worker (assertions included) are raised again here.
    """
    out_dir.mkdir(parents=True, exist_ok=True)
    _prepare(cases)
    preload_runtime()
    ctx = multiprocessing.get_context("fork")
    with ctx.Pool(max(1, jobs)) as pool:
        return pool.map(_run_one, [(c, out_dir) for c in cases], chunksize=1)


def print_rows(rows: Sequence[dict[str, Any]]) -> None:
    print(json.dumps(list(rows), indent=2))
