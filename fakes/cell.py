"""The simulated cell: the soft PLC running the cell's program, linked to the plant by the I/O map.

One cell cycle does what a TwinCAT task cycle does on the CX5130, with the plant in place of the
EtherCAT and EtherNet/IP devices:
1. plant outputs (drive TxPDOs, F/T input assembly, E-stop chain) -> the PLC's ``%I*`` variables;
2. the PLC runs one cycle;
3. the PLC's ``%Q*`` variables (drive RxPDOs) -> the plant's inputs;
4. the plant advances one cycle (the PLC's base tick, 1 ms for the cell's program);
5. the hooks run (the ADS server samples its notifications there).

The clock (real time, accelerated, stepped) and the ADS server are built around a ``Cell`` by the
service (``python -m fakes serve``); the cell itself only steps when asked.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Mapping
from pathlib import Path
from typing import Any, Protocol

import fakes.softplc as softplc
from fakes.config import SimConfig, load_sim
from fakes.iomap import BoundIoMap, IoMap
from fakes.plant import Plant
from fakes.plant.drive import ERROR_INJECTED
from fakes.plant.ftsensor import STATUS_CORRUPT

Hook = Callable[["Cell"], None]
DEFAULT_CYCLE_S = 0.001


class CellRuntime(Protocol):
    """What the cell needs of the soft PLC runtime (``fakes.softplc.Runtime`` provides it)."""

    def run(self, cycles: int = 1) -> None: ...
    def read(self, name: str) -> Any: ...
    def write(self, name: str, value: Any) -> None: ...
    def accessor(self, name: str) -> tuple[Callable[[], Any], Callable[[Any], None]]: ...


class Cell:
    """Soft PLC + plant + I/O map, stepped one PLC base tick at a time."""

    def __init__(
        self,
        runtime: CellRuntime,
        plant: Plant,
        io_map: IoMap,
        *,
        cycle_s: float | None = None,
        config: SimConfig | None = None,
    ) -> None:
        self.runtime = runtime
        self.plant = plant
        self.config = config
        self.io_map = io_map
        self.cycle_s = cycle_s if cycle_s is not None else base_tick_s(runtime)
        self.io: BoundIoMap = io_map.bind(runtime, plant)
        self.cycle_count = 0  # cell cycles stepped (equals the runtime's base ticks from here)
        self._hooks: list[Hook] = []

    @classmethod
    def from_config(
        cls,
        source: str | Path | Mapping[str, Any],
        *,
        base_dir: Path | None = None,
        runtime: CellRuntime | None = None,
    ) -> Cell:
        """Compose a cell from ``sim.yaml`` (a path) or an equivalent mapping.

        ``runtime`` replaces loading ``plc_project`` (tests pass an already loaded runtime).
        """
        config = load_sim(source, base_dir)
        if runtime is None:
            load = getattr(softplc, "load_project", None)
            if load is None:
                raise RuntimeError("fakes.softplc.load_project is not available")
            runtime = load(config.plc_project, tasks=config.plc_tasks)
        plant = Plant(config.plant_params)
        return cls(runtime, plant, IoMap.from_file(config.io_map), config=config)

    # ---- stepping ----------------------------------------------------------------------------
    def step(self, n: int = 1) -> None:
        """Run ``n`` cell cycles (I/O in, PLC cycle, I/O out, plant step, hooks)."""
        io_in = self.io.plant_to_plc
        io_out = self.io.plc_to_plant
        run = self.runtime.run
        plant_step = self.plant.step
        dt_s = self.cycle_s
        hooks = self._hooks
        for _ in range(n):
            io_in()
            run(1)
            io_out()
            plant_step(dt_s)
            self.cycle_count += 1
            for hook in hooks:
                hook(self)

    def run_for(self, duration_s: float) -> None:
        """Run as many cycles as fit in ``duration_s`` of simulated time."""
        self.step(round(duration_s / self.cycle_s))

    @property
    def time_s(self) -> float:
        """Simulated time since the cell was composed [s]."""
        return self.cycle_count * self.cycle_s

    def add_hook(self, hook: Hook) -> None:
        """Call ``hook(cell)`` after every cycle, in the order hooks were added."""
        self._hooks.append(hook)

    def remove_hook(self, hook: Hook) -> None:
        self._hooks.remove(hook)

    def plant_state(self) -> dict[str, Any]:
        """The plant's true state (what no PLC variable shows exactly), for logs and the CLI."""
        p = self.plant
        return {
            "time_s": self.time_s,
            "position_m": list(p.position_m),
            "velocity_m_per_s": list(p.velocity_m_per_s),
            "surface_distance_m": p.surface_distance_m,
            "normal_force_n": p.normal_force_n,
            "contact_force_n": list(p.contact_force_n),
            "drive_states": [d.state.name for d in p.drives],
            "sensor_fault": p.sensor.fault.value,
            "estop_ok": p.outputs.estop_ok,
        }

    # ---- PLC passthrough ---------------------------------------------------------------------
    def read(self, name: str) -> Any:
        return self.runtime.read(name)

    def write(self, name: str, value: Any) -> None:
        self.runtime.write(name, value)

    # ---- fault injection (plant side; the ADS side belongs to the server) --------------------
    def freeze_sensor(self) -> None:
        """The F/T box stops updating: sample counter and values stand still."""
        self.plant.freeze_sensor()

    def corrupt_sensor(self, garbage: bool = False, status_word: int = STATUS_CORRUPT) -> None:
        """Status error bits (default), or random counts with a healthy status (``garbage``)."""
        self.plant.corrupt_sensor(garbage=garbage, status_word=status_word)

    def drive_fault(self, axis: int, error_code: int = ERROR_INJECTED) -> None:
        """Fault the drive of ``axis`` (1..3) until ``clear_faults`` and a PLC fault reset."""
        self.plant.drive_fault(axis, error_code)

    def shift_surface(self, offset_mm: float) -> None:
        """Move the true surface along its normal (positive: into free space)."""
        self.plant.shift_surface(offset_mm)

    def estop(self, pressed: bool = True) -> None:
        """Press (default) or release the E-stop."""
        self.plant.estop(pressed)

    def clear_faults(self) -> None:
        """Remove injected sensor and drive faults and release the E-stop (shifts stay)."""
        self.plant.clear_faults()


def base_tick_s(runtime: object) -> float:
    """The runtime's base tick: the gcd of its tasks' cycle times (1 ms without a task model)."""
    model = getattr(runtime, "model", None)
    tasks = getattr(model, "tasks", None) or []
    cycles_us = [t.cycle_time_us for t in tasks if t.cycle_time_us > 0]
    if not cycles_us:
        return DEFAULT_CYCLE_S
    return math.gcd(*cycles_us) * 1e-6
