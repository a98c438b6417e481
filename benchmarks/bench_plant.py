"""Plant speed: steps per second of the reference plant, of its parts, and of the I/O map copy.

Prints one line per case (``case: N steps/s, M us/step, K x real time``) and, with ``--json``,
one JSON object. Cases: the plant at rest, falling at 20 mm/s, in contact while traversing with
friction; a single drive; the I/O map's copy of the cell's 33 links against a stand-in runtime;
the cell's own overhead per cycle (I/O map + plant + hooks loop, with a PLC program that does
nothing); the fixture ST project on the soft PLC as a whole cell (when the soft PLC can load
it); and the substep kernel written with plain floats and with numpy 3-vectors (why the plant
uses floats). One core, no I/O.

    python benchmarks/bench_plant.py [--plant paper-cell] [--seconds 1.0] [--json]
"""

from __future__ import annotations

import argparse
import json
import math
import sys
import time
from collections.abc import Callable
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent.parent))

import fakes.softplc
from fakes.cell import Cell
from fakes.config import CONFIG_DIR, load_plant, load_scenario, plant_params
from fakes.iomap import IoMap
from fakes.plant import Drive, DriveParams, Plant
from fakes.plant.drive import MODE_CSV
from tests.unit.plant.fake_runtime import FakeRuntime

CYCLE_S = 0.001
INC_PER_M = 10_000_000
FIXTURE_SIM = Path(__file__).resolve().parent.parent / "tests" / "fixtures" / "cell" / "sim.yaml"


class IdleRuntime(FakeRuntime):
    """The stand-in runtime with an empty program: what remains is the cell's own cost."""

    def run(self, cycles: int = 1) -> None:
        self.cycle_count += cycles


def rate(fn: Callable[[], None], seconds: float) -> float:
    """Calls per second of ``fn``, timed in batches for at least ``seconds``."""
    batch = 1000
    calls = 0
    start = time.perf_counter()
    while True:
        for _ in range(batch):
            fn()
        calls += batch
        elapsed = time.perf_counter() - start
        if elapsed >= seconds:
            return calls / elapsed


def enabled_plant(plant_name: str, scenario: str) -> Plant:
    plant = Plant(plant_params(load_plant(plant_name), load_scenario(scenario)))
    for cmd in plant.inputs.axes:
        cmd.mode_of_operation = MODE_CSV
    for cw in (0x06, 0x06, 0x07, 0x0F):
        for cmd in plant.inputs.axes:
            cmd.controlword = cw
        plant.step(CYCLE_S)
    return plant


def kernel_floats(n: int) -> None:
    """The substep loop on three axes with plain floats (what the drives do)."""
    decay = math.exp(-0.0001 / 0.06)
    xs = [0.0, 0.0, 0.1]
    vs = [0.0, 0.0, -0.01]
    us = [0.0, 0.0, -0.02]
    for _ in range(n):
        for i in range(3):
            x, v, u = xs[i], vs[i], us[i]
            for _ in range(10):
                v_next = u + (v - u) * decay
                x += u * 0.0001 + (v - v_next) * 0.06
                v = v_next
            xs[i], vs[i] = x, v


def kernel_numpy(n: int) -> None:
    """The same substep loop with numpy 3-vectors."""
    decay = math.exp(-0.0001 / 0.06)
    x = np.array([0.0, 0.0, 0.1])
    v = np.array([0.0, 0.0, -0.01])
    u = np.array([0.0, 0.0, -0.02])
    for _ in range(n):
        for _ in range(10):
            v_next = u + (v - u) * decay
            x += u * 0.0001 + (v - v_next) * 0.06
            v = v_next


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--plant", default="paper-cell")
    parser.add_argument("--seconds", type=float, default=1.0, help="timing per case [s]")
    parser.add_argument("--json", action="store_true")
    args = parser.parse_args()
    results: dict[str, float] = {}

    rest = enabled_plant(args.plant, "nominal")
    results["plant at rest"] = rate(lambda: rest.step(CYCLE_S), args.seconds)

    falling = enabled_plant(args.plant, "nominal")
    falling.inputs.axes[2].target_velocity = int(-0.02 * INC_PER_M)
    for _ in range(100):
        falling.step(CYCLE_S)
    results["plant falling (z lag active)"] = rate(lambda: falling.step(CYCLE_S), args.seconds)

    traverse = enabled_plant(args.plant, "traverse")
    traverse.drives[2].position_m = -0.0005  # in contact, 9.6 N at k_e 19163 N/m
    # Alternate the x direction so the axis keeps accelerating (no steady-state shortcut).
    flip = [0]

    def traverse_step() -> None:
        flip[0] += 1
        cmd = traverse.inputs.axes[0]
        cmd.target_velocity = 200_000 if (flip[0] // 200) % 2 == 0 else -200_000
        traverse.step(CYCLE_S)

    results["plant traverse in contact with friction"] = rate(traverse_step, args.seconds)

    drive = Drive(DriveParams())
    drive.command.mode_of_operation = MODE_CSV
    for cw in (0x06, 0x06, 0x07, 0x0F):
        drive.command.controlword = cw
        drive.step(CYCLE_S)
    flip_d = [0]

    def drive_step() -> None:
        flip_d[0] += 1
        drive.command.target_velocity = 100_000 if (flip_d[0] // 100) % 2 == 0 else -100_000
        drive.step(CYCLE_S)

    results["one drive, moving"] = rate(drive_step, args.seconds)

    io = IoMap.from_file(CONFIG_DIR / "io" / "cellctl.yaml").bind(FakeRuntime(), rest)

    def io_cycle() -> None:
        io.plant_to_plc()
        io.plc_to_plant()

    results["I/O map copy, both directions (33 links)"] = rate(io_cycle, args.seconds)
    idle = Cell.from_config(FIXTURE_SIM, runtime=IdleRuntime())
    results["cell overhead: I/O map + plant + loop (empty program)"] = rate(
        lambda: idle.step(1), args.seconds
    )
    if getattr(fakes.softplc, "load_project", None) is not None:
        fixture = Cell.from_config(FIXTURE_SIM)
        results["cell: fixture ST project on the soft PLC + plant"] = rate(
            lambda: fixture.step(1), args.seconds
        )
    else:
        print("(soft PLC loader not available: the fixture cell case is skipped)")
    results["substep kernel, floats"] = rate(lambda: kernel_floats(1), args.seconds)
    results["substep kernel, numpy 3-vectors"] = rate(lambda: kernel_numpy(1), args.seconds)

    if args.json:
        print(json.dumps({k: round(v) for k, v in results.items()}))
        return
    print(f"plant {args.plant}, cycle {CYCLE_S * 1e3:g} ms, one core")
    for name, per_s in results.items():
        print(
            f"{name}: {per_s:,.0f} steps/s, {1e6 / per_s:.2f} us/step, "
            f"{per_s * CYCLE_S:,.0f}x real time"
        )


if __name__ == "__main__":
    main()
