"""Drive an in-process simulated cell through the PLC's ADS contract, as the supervisor does.

Shared by the paper reproduction, the pass and safety integration tests and the cell benchmark.
The contract logic (parameter commit, requests, heartbeat, the sample ring) is the supervisor's
own client, ``cellctl.contract`` and ``cellctl.stream``, here over the Cell's read/write by name
instead of ADS; enum values come from the PLC program's own declarations (``plc/``).

Parameter presets are YAML files under config/presets/: ``params`` maps ST_Params field names to
values (enum members by name), and ``extends`` names another preset whose params come first.
"""

from __future__ import annotations

import multiprocessing
from collections.abc import Callable, Iterable, Mapping
from dataclasses import dataclass
from pathlib import Path
from typing import Any, TypeVar

import numpy as np
import numpy.typing as npt
import yaml

import fakes.softplc as softplc
from cellctl.contract import CellClient, ContractError
from cellctl.declarations import load_declarations
from cellctl.samples import SAMPLE_DTYPE
from cellctl.stream import SampleStream
from drivers.ads_symbols import Location
from fakes.cell import Cell

REPO = Path(__file__).resolve().parent.parent
CONFIG_DIR = REPO / "config"
PRESETS_DIR = CONFIG_DIR / "presets"
PLC_PROJECT = REPO / "plc" / "CellCtl" / "CellPlc" / "CellPlc.plcproj"
IO_MAP = "io/cellctl.yaml"
CELL_TASKS = ("PlcTask",)  # the cell's task; the test task (PRG_Tests) does not run here
HEARTBEAT_PERIOD_CYCLES = 100  # well inside any sensible fHeartbeatTimeout (default 0.5 s)
_DRAIN_PERIOD_CYCLES = 1000  # the ring holds 2048 samples: drain at least twice per wrap


T = TypeVar("T")
R = TypeVar("R")


class CellDriveError(RuntimeError):
    """The PLC rejected a request or parameter block, or a wait timed out."""


# ---- a fresh PLC per run ---------------------------------------------------------------------
# Every run needs the PLC in its cold-start state. A process keeps one unrun copy of the loaded
# project; once that is used, the next run loads the project again (the soft PLC caches parsed
# objects, so that takes about a second). Parallel runs happen in forked children, each of which
# inherits the unrun copy and uses it once.
_fresh_runtime: Any = None
_fresh_used = False


def take_fresh_runtime() -> Any:
    """A runtime in its cold-start state: the unrun copy once, then newly loaded ones."""
    global _fresh_runtime, _fresh_used
    if _fresh_runtime is None or _fresh_used:
        _fresh_runtime = softplc.load_project(PLC_PROJECT, tasks=CELL_TASKS)
    _fresh_used = True
    return _fresh_runtime


def preload_runtime() -> None:
    """Load the unrun copy in this process now, so that forked children inherit it."""
    global _fresh_runtime, _fresh_used
    if _fresh_runtime is None or _fresh_used:
        _fresh_runtime = softplc.load_project(PLC_PROJECT, tasks=CELL_TASKS)
        _fresh_used = False


def map_isolated(fn: Callable[[T], R], items: Iterable[T], jobs: int = 2) -> list[R]:
    """``[fn(x) for x in items]``, each call in its own forked child with a cold-start PLC.

    Exceptions raised in a child (assertions included) are raised again here.
    """
    preload_runtime()
    ctx = multiprocessing.get_context("fork")
    with ctx.Pool(max(1, jobs), maxtasksperchild=1) as pool:
        return pool.map(fn, list(items), chunksize=1)


def run_isolated(fn: Callable[[], R]) -> R:
    """``fn()`` in a forked child with a cold-start PLC (see ``map_isolated``)."""
    return map_isolated(_call, [fn], jobs=1)[0]


def _call(fn: Callable[[], R]) -> R:
    return fn()


def load_preset(name: str, presets_dir: Path = PRESETS_DIR) -> dict[str, Any]:
    """The ST_Params values of a preset, with the presets it extends applied first."""
    chain: list[dict[str, Any]] = []
    seen: set[str] = set()
    current: str | None = name
    while current is not None:
        if current in seen:
            raise ValueError(f"preset {name!r}: 'extends' loops through {current!r}")
        seen.add(current)
        path = presets_dir / f"{current}.yaml"
        if not path.is_file():
            raise FileNotFoundError(f"no preset {current!r} ({path})")
        data = yaml.safe_load(path.read_text())
        if not isinstance(data, dict) or not isinstance(data.get("params", {}), dict):
            raise ValueError(f"{path}: a preset is a mapping with a 'params' mapping")
        chain.append(data)
        current = data.get("extends")
    params: dict[str, Any] = {}
    for data in reversed(chain):
        params.update(data.get("params", {}))
    return params


def new_cell(
    plant: str,
    surface_offset_mm: float = 0.0,
    stiffness_n_per_m: float | None = None,
    *,
    seed: int = 1,
    friction_mu: float | None = None,
    start_height_mm: float = 100.0,
    surface_normal: tuple[float, float, float] | None = None,
) -> Cell:
    """A fresh simulated cell: a cold-start PLC program, the plant with this scenario."""
    scenario: dict[str, Any] = {
        "name": f"off{surface_offset_mm:+.1f}mm",
        "surface_offset_mm": surface_offset_mm,
        "start_height_mm": start_height_mm,
        "seed": seed,
    }
    if stiffness_n_per_m is not None:
        scenario["stiffness_n_per_m"] = stiffness_n_per_m
    if friction_mu is not None:
        scenario["friction_mu"] = friction_mu
    if surface_normal is not None:
        scenario["surface_normal"] = list(surface_normal)
    sim = {"plant": plant, "scenario": scenario, "plc_project": str(PLC_PROJECT), "io_map": IO_MAP}
    return Cell.from_config(sim, base_dir=CONFIG_DIR, runtime=take_fresh_runtime())


class ImageIO:
    """The cell by name (``read``/``write``) and its PLC's memory image by byte range.

    The supervisor reads the sample ring over ADS as byte ranges of the symbol's area, decoded
    with numpy from the declared layout (``cellctl.stream``). Through the soft PLC's memory image
    (what the fake ADS server serves) the in-process cell takes the same path: one serialisation
    of the ring's range, not one read by name per sample, and the declared layout (``plc/``'s
    declarations) is checked against the image's own.
    """

    def __init__(self, cell: Cell, image: Any) -> None:
        self.cell = cell
        self._image = image  # fakes.softplc.image.MemoryImage

    def read(self, name: str) -> Any:
        return self.cell.read(name)

    def write(self, name: str, value: Any) -> None:
        self.cell.write(name, value)

    def locate(self, name: str) -> Location:
        s = self._image.lookup(name)
        return Location(s.index_group, s.index_offset, s.size, s.type_name)

    def sum_read_bytes(self, requests: list[tuple[int, int, int]]) -> list[bytes]:
        return [bytes(self._image.read_bytes(g, o, n)) for g, o, n in requests]


@dataclass
class Recording:
    """Samples from the PLC's ring buffer, time from the first sample of the chosen state."""

    t_s: npt.NDArray[np.float64]
    z_m: npt.NDArray[np.float64]
    vz_m_per_s: npt.NDArray[np.float64]
    fn_n: npt.NDArray[np.float64]
    contact: npt.NDArray[np.bool_]
    stiffness_n_per_m: npt.NDArray[np.float64]
    state: list[str]
    lost_samples: int


class CellDriver:
    """The supervisor's contract client (``cellctl``) driving an in-process ``Cell``.

    Over ADS the PLC's clock runs by itself; here the cell steps when the client waits, with the
    heartbeat kept alive and the sample ring drained on time, as a supervisor would."""

    def __init__(self, cell: Cell) -> None:
        self.cell = cell
        self.heartbeat = True  # increment stCommand.nHeartbeat while stepping
        self._cycle_s = cell.cycle_s
        self.types = load_declarations(PLC_PROJECT.parent)  # the program the cell runs
        self.client = CellClient(
            cell, self.types, wait=self._wait, clock=lambda: self.cell.time_s, ack_timeout_s=0.1
        )
        self._since_heartbeat = 0
        self._since_drain = 0
        self._stream: SampleStream | None = None
        self._batches: list[npt.NDArray[Any]] = []

    @property
    def lost_samples(self) -> int:
        return self._stream.lost if self._stream is not None else 0

    # ---- symbols -----------------------------------------------------------------------------
    def read(self, name: str) -> Any:
        return self.cell.read(name)

    def write(self, name: str, value: Any) -> None:
        self.cell.write(name, value)

    def enum_value(self, type_name: str, member: str) -> int:
        return self.client.enum_value(type_name, member)

    def enum_name(self, type_name: str, value: int) -> str:
        return self.client.enum_name(type_name, value)

    # ---- stepping ----------------------------------------------------------------------------
    def _wait(self, seconds: float) -> None:
        self.step(max(1, round(seconds / self._cycle_s)))

    def step(self, cycles: int = 1) -> None:
        """Run cycles, keeping the heartbeat alive and draining the sample ring on time."""
        left = cycles
        while left > 0:
            n = min(
                left,
                HEARTBEAT_PERIOD_CYCLES - self._since_heartbeat,
                _DRAIN_PERIOD_CYCLES - self._since_drain,
            )
            self.cell.step(n)
            left -= n
            self._since_heartbeat += n
            self._since_drain += n
            if self._since_heartbeat >= HEARTBEAT_PERIOD_CYCLES:
                self._since_heartbeat = 0
                if self.heartbeat:
                    self.client.beat()
            if self._since_drain >= _DRAIN_PERIOD_CYCLES:
                self._since_drain = 0
                self.drain()

    def run_for(self, duration_s: float) -> None:
        self.step(round(duration_s / self._cycle_s))

    def wait_for(self, predicate: Callable[[], bool], timeout_s: float, what: str) -> float:
        """Step until ``predicate()`` holds; returns the simulated time it took [s]."""
        limit = round(timeout_s / self._cycle_s)
        for n in range(limit + 1):
            if predicate():
                return n * self._cycle_s
            self.step(1)
        raise CellDriveError(
            f"timed out after {timeout_s} s waiting for {what}; "
            f"state {self.state()}, fault {self.fault()}"
        )

    # ---- status ------------------------------------------------------------------------------
    def state(self) -> str:
        return self.client.state()

    def fault(self) -> str:
        return self.client.fault()

    # ---- parameters and requests -------------------------------------------------------------
    def commit_params(self, params: Mapping[str, Any]) -> None:
        """Write a whole block (changes on top of the current stParams) and commit it."""
        try:
            self.client.commit_params(params)
        except ContractError as exc:
            raise CellDriveError(str(exc)) from None

    def request(self, name: str, *, expect: str = "NONE") -> str:
        """Submit a request; returns the reject reason name (raises unless it is ``expect``)."""
        try:
            return self.client.request(name, expect=expect)
        except ContractError as exc:
            raise CellDriveError(str(exc)) from None

    # ---- samples -----------------------------------------------------------------------------
    def start_recording(self) -> None:
        """Keep every sample written from now on."""
        image = getattr(self.cell.runtime, "image", None)
        io = ImageIO(self.cell, image) if image is not None else self.cell
        self._stream = SampleStream(io, self.types)
        self._stream.start()
        self._batches = []

    def drain(self) -> None:
        """Copy the samples written since the last drain out of the ring buffer."""
        if self._stream is not None:
            self._batches.append(self._stream.poll())

    def samples(self) -> npt.NDArray[Any]:
        """Every sample kept so far, as rows of ``cellctl.samples.SAMPLE_DTYPE``."""
        self.drain()
        return np.concatenate(self._batches) if self._batches else np.zeros(0, SAMPLE_DTYPE)

    def recording(self, from_state: str | None = None) -> Recording:
        """The samples kept so far; with ``from_state``, from its first sample on (t = 0 there)."""
        rows = self.samples()
        if from_state is not None:
            code = self.enum_value("E_CellState", from_state)
            first = np.flatnonzero(rows["state"] == code)
            if first.size == 0:
                raise CellDriveError(f"no sample in state {from_state} was recorded")
            rows = rows[first[0] :]
        if not len(rows):
            raise CellDriveError("no samples recorded")
        t = rows["t_s"].astype(np.float64)
        return Recording(
            t_s=t - t[0],
            z_m=rows["z"].astype(np.float64),
            vz_m_per_s=rows["vz"].astype(np.float64),
            fn_n=rows["fn"].astype(np.float64),
            contact=rows["contact"].astype(np.bool_),
            stiffness_n_per_m=rows["stiffness_n_per_m"].astype(np.float64),
            state=[self.enum_name("E_CellState", int(v)) for v in rows["state"]],
            lost_samples=self.lost_samples,
        )


__all__ = [
    "CONFIG_DIR",
    "PLC_PROJECT",
    "PRESETS_DIR",
    "CellDriveError",
    "CellDriver",
    "ImageIO",
    "Recording",
    "load_preset",
    "new_cell",
]
