"""Soft PLC speed: cycles per second of a representative control program on one core.

The program (tests/fixtures/st/bench_control, a TwinCAT project) has LREAL math, IF/CASE state
machines, FB calls (filters, PI controller, CiA 402 axes, safety, statistics) and ring-buffer
writes into an array of structs. Run: ``python benchmarks/bench_softplc.py [--cycles N]
[--profile] [--project PATH.plcproj] [--cold]``. Target: >= 50,000 cycles/s.

``--cold`` also times a cold load of the cell's program (plc/) in a fresh process with an empty
parse cache, as on a new machine or CI job (target: <= 10 s on 2 cores), wall and CPU seconds.
"""

from __future__ import annotations

import argparse
import cProfile
import os
import pstats
import resource
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path
from typing import Any

import blark.transform as tf

from fakes.softplc import load_project
from fakes.softplc.project import load_project_sources

HERE = Path(__file__).resolve().parent
DEFAULT = HERE.parent / "tests" / "fixtures" / "st" / "bench_control" / "BenchControl.plcproj"
CELL_PLC = HERE.parent / "plc" / "CellCtl" / "CellPlc" / "CellPlc.plcproj"


def cold_load(project: Path) -> tuple[float, float]:
    """(wall s, CPU s of the process and its parse workers) of loading ``project`` with an
    empty parse cache in a new interpreter."""
    with tempfile.TemporaryDirectory() as cache:
        env = {**os.environ, "SOFTPLC_CACHE_DIR": cache}
        code = f"from fakes.softplc import load_project; load_project({str(project)!r})"
        before = resource.getrusage(resource.RUSAGE_CHILDREN)
        t0 = time.perf_counter()
        subprocess.run([sys.executable, "-c", code], env=env, check=True, cwd=HERE.parent)
        wall = time.perf_counter() - t0
        after = resource.getrusage(resource.RUSAGE_CHILDREN)
    cpu = (after.ru_utime - before.ru_utime) + (after.ru_stime - before.ru_stime)
    return wall, cpu


def count_statements(node: Any) -> int:
    """ST statements in a parse tree (nested ones included)."""
    n = 0
    if isinstance(node, tf.Statement):
        n += 1
    if isinstance(node, list):
        return sum(count_statements(x) for x in node)
    if hasattr(node, "__dataclass_fields__"):
        for name in node.__dataclass_fields__:
            if name != "meta":
                n += count_statements(getattr(node, name))
    return n


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__)
    ap.add_argument("--project", type=Path, default=DEFAULT)
    ap.add_argument("--cycles", type=int, default=50_000)
    ap.add_argument("--repeat", type=int, default=5)
    ap.add_argument("--profile", action="store_true", help="print a cProfile of one run")
    ap.add_argument("--cold", action="store_true", help="also time a cold load of plc/")
    args = ap.parse_args()
    if args.cold:
        wall, cpu = cold_load(CELL_PLC)
        print(f"cold load of plc/  {wall:.1f} s wall, {cpu:.1f} s CPU on {os.cpu_count()} cores "
              f"(load average {os.getloadavg()[0]:.1f}; target: <= 10 s)")  # fmt: skip

    t0 = time.perf_counter()
    # the cell's own task only: its test task (PRG_Tests) is not part of the cell's cycle
    cell = args.project.resolve() == CELL_PLC.resolve()
    rt = load_project(args.project, tasks=["PlcTask"] if cell else None)
    load_s = time.perf_counter() - t0
    src = load_project_sources(args.project)
    n_stmts = sum(
        count_statements(u.body)
        + sum(count_statements(b) for _, b in u.methods)
        + sum(count_statements(b) for _, b, _ in u.actions)
        for u in src.units
    )
    rt.run(1000)  # warm up: every state of the program has been visited
    rates = []  # by wall clock
    cpu_rates = []  # by this process's CPU time: what one core does, whatever else runs
    for _ in range(args.repeat):
        t0, c0 = time.perf_counter(), time.process_time()
        rt.run(args.cycles)
        rates.append(args.cycles / (time.perf_counter() - t0))
        cpu_rates.append(args.cycles / (time.process_time() - c0))
    print(f"project            {args.project.name}")
    print(f"ST statements      {n_stmts}")
    print(f"generated Python   {len(rt.source.splitlines())} lines")
    print(f"load + compile     {load_s:.2f} s (parse cache warm after the first run)")
    med_cpu = statistics.median(cpu_rates)
    print(f"cycles per second  {med_cpu:,.0f} per CPU second (median of {args.repeat}), "
          f"best {max(cpu_rates):,.0f}")  # fmt: skip
    print(f"  by wall clock    median {statistics.median(rates):,.0f}, best {max(rates):,.0f}")
    print(f"real-time factor   {med_cpu * rt.tick_ns / 1e9:,.0f}x at the "
          f"{rt.tick_ns / 1e6:g} ms task (target: 50,000 cycles/s = 50x)")  # fmt: skip
    if args.profile:
        prof = cProfile.Profile()
        prof.enable()
        rt.run(args.cycles // 5)
        prof.disable()
        pstats.Stats(prof).sort_stats("tottime").print_stats(15)


if __name__ == "__main__":
    main()
