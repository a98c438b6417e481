"""Real-time factor of the simulated cell: the full PLC program + plant + I/O map, one core.

    python benchmarks/bench_cell.py [--seconds 3] [--plant fast-cell] [--cold] [--profile N]
                                    [--backend python|native]... [--repeat 3]

Loads the cell's PLC program into the soft PLC, composes it with a reference plant, and times
(a) idle cycles (drives disabled), (b) a GUARDED pass: approach, contact, hold, (c) the same
with every sample read out of the PLC's ring buffer as a supervisor does (byte ranges of the
memory image, decoded with the declared layout, as over ADS). The real-time
factor is simulated time / wall time (1.0 = exactly as fast as the CX5130's 1 ms task), and
also simulated time / this process's CPU time: what one core does whatever else the machine runs
(target for the pass with sample readout: >= 50x). Prints one line per phase and a JSON summary.
Runs the soft PLC's two backends (``--backend``, default both): the generated Python module and
the same compiled by Cython (fakes/softplc/native.py; the first run on a machine compiles it, a
few minutes, and prints the time), their ratio, and for each the CPU time per cycle of the
PLC program, the plant, the I/O map and the sample readout (with the driver's loop).
``--cold`` first times a cold load of plc/ in a fresh process with an empty parse cache (a temp
dir), as on a new machine or CI job: wall and CPU seconds (target: <= 10 s on 2 cores).
``--profile N`` then runs phase (c) again under cProfile and prints its N most expensive functions
(own time per cycle, calls per cycle; profiling inflates the times, the ranking is what counts).
"""

from __future__ import annotations

import argparse
import cProfile
import json
import os
import pstats
import sys
import time
from pathlib import Path
from typing import Any

REPO = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(REPO))

from scripts.cell_driver import CellDriver, load_preset, new_cell  # noqa: E402

CPU_RTF: dict[str, float] = {}  # phase -> simulated s / CPU s


def _timed(drv: CellDriver, seconds: float, phase: str) -> tuple[float, float]:
    cycles = round(seconds / drv.cell.cycle_s)
    t0, c0 = time.perf_counter(), time.process_time()
    drv.step(cycles)
    wall_s, cpu_s = time.perf_counter() - t0, time.process_time() - c0
    CPU_RTF[phase] = cycles * drv.cell.cycle_s / cpu_s
    return cycles * drv.cell.cycle_s, wall_s


def _armed_recording(plant: str) -> CellDriver:
    drv = CellDriver(new_cell(plant, 0.0, 19163.0))
    drv.commit_params({**load_preset(f"guarded-{plant}"), "fTraverseLength": 0.0})
    drv.request("ARM")
    drv.wait_for(lambda: bool(drv.read("GVL_Ads.stStatus.bReady")), 3.0, "ready")
    drv.start_recording()
    drv.request("START_PASS")
    return drv


def _split(drv: CellDriver, seconds: float) -> dict[str, float]:
    """CPU microseconds per cycle of each part of the pass + sample readout: the PLC program,
    the plant, the I/O map (both directions) and the readout (sample drain + driver), each
    part timed by a wrapper whose own cost (measured around a no-op) is taken off."""
    cell = drv.cell
    spent = {"plc": 0.0, "plant": 0.0, "io_map": 0.0, "readout": 0.0}
    clock = time.process_time

    def timed(fn: Any, part: str) -> Any:
        def wrapper(*args: Any) -> Any:
            t0 = clock()
            try:
                return fn(*args)
            finally:
                spent[part] += clock() - t0

        return wrapper

    noop = timed(lambda: None, "readout")
    t0 = clock()
    for _ in range(20000):
        noop()
    overhead_s = (clock() - t0) / 20000
    spent["readout"] = 0.0
    calls = {"plc": 0, "plant": 0, "io_map": 0, "readout": 0}
    originals = (cell.runtime.run, cell.plant.step, cell.io.plant_to_plc, cell.io.plc_to_plant)
    originals_drain = drv.drain

    def counted(fn: Any, part: str) -> Any:
        inner = timed(fn, part)

        def wrapper(*args: Any) -> Any:
            calls[part] += 1
            return inner(*args)

        return wrapper

    cell.runtime.run = counted(originals[0], "plc")  # type: ignore[method-assign]
    cell.plant.step = counted(originals[1], "plant")  # type: ignore[method-assign]
    cell.io.plant_to_plc = counted(originals[2], "io_map")
    cell.io.plc_to_plant = counted(originals[3], "io_map")
    drv.drain = counted(originals_drain, "readout")  # type: ignore[method-assign]
    cycles = round(seconds / cell.cycle_s)
    t_total = clock()
    try:
        drv.step(cycles)
    finally:
        total_s = clock() - t_total
        del cell.runtime.run, cell.plant.step, drv.drain
        cell.io.plant_to_plc, cell.io.plc_to_plant = originals[2], originals[3]
    out = {k: (v - calls[k] * overhead_s) / cycles * 1e6 for k, v in spent.items()}
    wrapped = sum(calls.values()) * overhead_s * 2  # the counting wrapper costs about as much
    rest = (total_s - sum(spent.values()) - wrapped) / cycles * 1e6
    out["readout"] += max(rest, 0.0)  # the driver's loop, heartbeat and hooks
    return out


def _profile(plant: str, seconds: float, top: int) -> None:
    """Phase (c) under cProfile: the ``top`` functions by own time, per cycle."""
    drv = _armed_recording(plant)
    cycles = round(seconds / drv.cell.cycle_s)
    prof = cProfile.Profile()
    prof.runcall(drv.step, cycles)
    stats = pstats.Stats(prof)
    table = stats.stats  # type: ignore[attr-defined]
    rows = sorted(table.items(), key=lambda kv: kv[1][2], reverse=True)
    total_calls = sum(v[1] for _k, v in rows)
    print(
        f"profile of the pass + sample readout ({cycles} cycles, "
        f"{total_calls / cycles:.0f} calls per cycle), own time per cycle (profiled):"
    )
    source = getattr(drv.cell.runtime, "source", "").splitlines()
    for (file, line, fn), (_cc, ncalls, tottime, _ct, _callers) in rows[:top]:
        if file.startswith("<softplc:") and 0 < line <= len(source):
            # generated code: the class (C_<FB>, S_<struct>, ...) the function belongs to
            owner = next((t.split()[1].split("(")[0].rstrip(":") for t in source[line - 1 :: -1]
                          if t.startswith("class ")), "")  # fmt: skip
            name = f"{owner}.{fn}" if owner and source[line - 1].startswith("    ") else fn
            where = "generated"
        else:
            name, where = fn, f"{Path(file).name}:{line}"
        print(f"  {tottime / cycles * 1e6:7.2f} us  {ncalls / cycles:6.2f} calls  {name} ({where})")


def _run_backend(plant: str, seconds: float, backend: str, repeat: int) -> dict[str, Any]:
    """The three phases and the per-cycle split on one soft PLC backend."""
    os.environ["SOFTPLC_BACKEND"] = backend  # the cell driver loads the PLC through it
    CPU_RTF.clear()
    t0 = time.perf_counter()
    drv = CellDriver(new_cell(plant, 0.0, 19163.0))
    load_s = time.perf_counter() - t0
    running = getattr(drv.cell.runtime, "backend", "python")
    print(f"[{backend}] load + compile of plc/ and plant: {load_s:.2f} s"
          + (f" (running the {running} backend)" if running != backend else ""))  # fmt: skip
    results = {}
    sim_s, wall_s = _timed(drv, seconds, "idle")
    results["idle"] = sim_s / wall_s
    print(f"[{backend}] idle (drives off): {sim_s:.1f} s simulated in {wall_s:.2f} s, "
          f"RTF {sim_s / wall_s:.2f} (per CPU second {CPU_RTF['idle']:.1f})")  # fmt: skip

    drv.commit_params({**load_preset(f"guarded-{plant}"), "fTraverseLength": 0.0})
    drv.request("ARM")
    drv.wait_for(lambda: bool(drv.read("GVL_Ads.stStatus.bReady")), 3.0, "ready")
    drv.request("START_PASS")
    sim_s, wall_s = _timed(drv, seconds, "pass")
    results["pass"] = sim_s / wall_s
    print(
        f"[{backend}] GUARDED pass: {sim_s:.1f} s simulated in {wall_s:.2f} s, RTF "
        f"{sim_s / wall_s:.2f} (per CPU second {CPU_RTF['pass']:.1f}; ended in {drv.state()})"
    )

    # the target phase, best of ``repeat`` fresh runs: other processes on the machine only
    # ever slow a run down (cache and memory contention show in the CPU time too)
    runs = []
    for _ in range(repeat):
        drv2 = _armed_recording(plant)
        sim_s, wall_s = _timed(drv2, seconds, "pass_with_samples")
        runs.append((CPU_RTF["pass_with_samples"], sim_s / wall_s, len(drv2.recording().t_s)))
    best = max(runs)
    CPU_RTF["pass_with_samples"] = best[0]
    results["pass_with_samples"] = best[1]
    print(
        f"[{backend}] pass + sample readout: {sim_s:.1f} s simulated, RTF {best[1]:.2f} "
        f"(per CPU second {best[0]:.1f}, best of {repeat}: "
        f"{', '.join(f'{r[0]:.1f}' for r in runs)}; {best[2]} samples; target >= 50)"
    )
    split = min((_split(_armed_recording(plant), seconds) for _ in range(repeat)),
                key=lambda parts: sum(parts.values()))  # fmt: skip
    print(f"[{backend}] per cycle of the pass + sample readout (CPU): "
          + ", ".join(f"{k} {v:.1f} us" for k, v in split.items())
          + f"; sum {sum(split.values()):.1f} us (best of {repeat}; 50x: <= 20 us)")  # fmt: skip
    return {
        "backend": running,
        "load_s": round(load_s, 3),
        "real_time_factor": {k: round(v, 3) for k, v in results.items()},
        "per_cpu_s": {k: round(v, 3) for k, v in CPU_RTF.items()},
        "per_cycle_us": {k: round(v, 2) for k, v in split.items()},
    }


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--seconds", type=float, default=3.0, help="simulated seconds per phase")
    ap.add_argument("--plant", default="fast-cell")
    ap.add_argument("--cold", action="store_true", help="also time a cold load of plc/")
    ap.add_argument("--profile", type=int, default=0, metavar="N",
                    help="then profile the pass + sample readout: the N top functions")  # fmt: skip
    ap.add_argument("--backend", choices=("python", "native"), action="append",
                    help="soft PLC backend (repeatable; default: both, python first)")  # fmt: skip
    ap.add_argument("--repeat", type=int, default=3, help="runs of the pass + sample readout "
                    "phase, the best counts (default 3)")  # fmt: skip
    args = ap.parse_args()
    args.backend = args.backend or ["python", "native"]

    cold: dict[str, float] = {}
    if args.cold:
        from benchmarks.bench_softplc import CELL_PLC, cold_load

        load_before = os.getloadavg()[0]
        cold["wall_s"], cold["cpu_s"] = cold_load(CELL_PLC)
        cold["load_average"] = max(load_before, os.getloadavg()[0])  # the wall time depends on it
        print(f"cold load of plc/ (empty parse cache): {cold['wall_s']:.1f} s wall, "
              f"{cold['cpu_s']:.1f} s CPU on {os.cpu_count()} cores, load average up to "
              f"{cold['load_average']:.1f} (target: <= 10 s)")  # fmt: skip

    per_backend = {b: _run_backend(args.plant, args.seconds, b, args.repeat) for b in args.backend}
    for b, r in per_backend.items():
        if r["backend"] != b:
            print(f"the {b} backend is not available here (see the log line above)")
    if len(per_backend) == 2 and all(r["backend"] == b for b, r in per_backend.items()):
        py, nat = per_backend["python"], per_backend["native"]
        ratio = nat["per_cpu_s"]["pass_with_samples"] / py["per_cpu_s"]["pass_with_samples"]
        print(f"native / python, pass + sample readout per CPU second: {ratio:.2f}x")
    print(
        json.dumps(
            {
                "plant": args.plant,
                **({"cold_load_s": {k: round(v, 2) for k, v in cold.items()}} if cold else {}),
                "backends": per_backend,
                "load_average": round(os.getloadavg()[0], 2),
            }
        )
    )
    if args.profile > 0:
        _profile(args.plant, args.seconds, args.profile)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
