"""Soft PLC speed: cycles per second of a representative control program on one core.

The program (tests/fixtures/st/bench_control, a TwinCAT project) has LREAL math, IF/CASE state
machines, FB calls (filters, PI controller, CiA 402 axes, safety, statistics) and ring-buffer
writes into an array of structs. Run: ``python benchmarks/bench_softplc.py [--cycles N]
[--profile] [--project PATH.plcproj]``. Target: >= 50,000 cycles/s.
"""

from __future__ import annotations

import argparse
import cProfile
import pstats
import statistics
import time
from pathlib import Path
from typing import Any

import blark.transform as tf

from fakes.softplc import load_project
from fakes.softplc.project import load_project_sources

HERE = Path(__file__).resolve().parent
DEFAULT = HERE.parent / "tests" / "fixtures" / "st" / "bench_control" / "BenchControl.plcproj"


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
    args = ap.parse_args()

    t0 = time.perf_counter()
    rt = load_project(args.project)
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
