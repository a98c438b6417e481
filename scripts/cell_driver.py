"""Drive a simulated cell through the PLC's ADS contract, as a supervisor would, and record it.

Shared by the paper reproduction, the pass and safety integration tests and the cell benchmark.
Everything goes through the PLC's ADS symbols (``GVL_Ads.stParams`` + ``nParamsCommit``,
``GVL_Ads.stCommand``, ``GVL_Ads.stStatus``, the ``GVL_Ads.aSamples`` ring buffer) with the
Cell's read/write, i.e. the same names an ADS client uses; enum values come from the PLC
program's own declarations (the loaded model), never from a copy kept here.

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
from fakes.cell import Cell

REPO = Path(__file__).resolve().parent.parent
CONFIG_DIR = REPO / "config"
PRESETS_DIR = CONFIG_DIR / "presets"
PLC_PROJECT = REPO / "plc" / "CellCtl" / "CellPlc" / "CellPlc.plcproj"
IO_MAP = "io/cellctl.yaml"
HEARTBEAT_PERIOD_CYCLES = 100  # well inside any sensible fHeartbeatTimeout (default 0.5 s)
_DRAIN_PERIOD_CYCLES = 1000  # the ring holds 2048 samples: drain at least twice per wrap
_UDINT = 1 << 32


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
        _fresh_runtime = softplc.load_project(PLC_PROJECT)
    _fresh_used = True
    return _fresh_runtime


def preload_runtime() -> None:
    """Load the unrun copy in this process now, so that forked children inherit it."""
    global _fresh_runtime, _fresh_used
    if _fresh_runtime is None or _fresh_used:
        _fresh_runtime = softplc.load_project(PLC_PROJECT)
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
    """Supervisor-side helper around a ``Cell``: parameters, requests, heartbeat, samples."""

    def __init__(self, cell: Cell) -> None:
        self.cell = cell
        self.heartbeat = True  # increment stCommand.nHeartbeat while stepping
        model = getattr(cell.runtime, "model", None)
        types = getattr(model, "data_types", {})
        self._enums: dict[str, dict[str, int]] = {
            n: dict(t.values) for n, t in types.items() if hasattr(t, "values")
        }
        # ST_Params fields of an enum type, so presets can name enum members.
        params_type = types.get("ST_Params")
        self._param_enums: dict[str, str] = {
            m.name: getattr(m.type, "name", "")
            for m in getattr(params_type, "members", [])
            if getattr(m.type, "name", "") in self._enums
        }
        self._since_heartbeat = 0
        self._since_drain = 0
        self._recording = False
        self._next_sample = 0
        self._samples: list[dict[str, Any]] = []
        self.lost_samples = 0
        self._cycle_s = cell.cycle_s

    # ---- symbols -----------------------------------------------------------------------------
    def read(self, name: str) -> Any:
        return self.cell.read(name)

    def write(self, name: str, value: Any) -> None:
        self.cell.write(name, value)

    def enum_value(self, type_name: str, member: str) -> int:
        try:
            return self._enums[type_name][member]
        except KeyError:
            known = sorted(self._enums.get(type_name, {}))
            raise KeyError(f"{type_name}.{member} is not declared (members: {known})") from None

    def enum_name(self, type_name: str, value: int) -> str:
        for member, v in self._enums.get(type_name, {}).items():
            if v == value:
                return member
        return str(value)

    # ---- stepping ----------------------------------------------------------------------------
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
                    beat = int(self.read("GVL_Ads.stCommand.nHeartbeat"))
                    self.write("GVL_Ads.stCommand.nHeartbeat", (beat + 1) % _UDINT)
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
        return self.enum_name("E_CellState", int(self.read("GVL_Ads.stStatus.eState")))

    def fault(self) -> str:
        return self.enum_name("E_FaultCode", int(self.read("GVL_Ads.stStatus.eFault")))

    # ---- parameters and requests -------------------------------------------------------------
    def commit_params(self, params: Mapping[str, Any]) -> None:
        """Write a whole block (changes on top of the current stParams) and commit it."""
        for key, value in params.items():
            if isinstance(value, str):
                if key not in self._param_enums:
                    raise CellDriveError(f"ST_Params.{key} is not an enum field: {value!r}")
                value = self.enum_value(self._param_enums[key], value)
            self.write(f"GVL_Ads.stParams.{key}", value)
        commit = (int(self.read("GVL_Ads.nParamsCommit")) + 1) % _UDINT
        self.write("GVL_Ads.nParamsCommit", commit)
        self.wait_for(lambda: int(self.read("GVL_Ads.nParamsAck")) == commit, 0.1, "params ack")
        reject = int(self.read("GVL_Ads.eParamsReject"))
        if reject != self.enum_value("E_ParamReject", "NONE"):
            raise CellDriveError(
                f"parameter block rejected: {self.enum_name('E_ParamReject', reject)}"
            )

    def request(self, name: str, *, expect: str = "NONE") -> str:
        """Submit a request; returns the reject reason name (raises unless it is ``expect``)."""
        self.write("GVL_Ads.stCommand.eRequest", self.enum_value("E_Request", name))
        seq = (int(self.read("GVL_Ads.stCommand.nRequestSeq")) + 1) % _UDINT
        self.write("GVL_Ads.stCommand.nRequestSeq", seq)
        self.wait_for(
            lambda: int(self.read("GVL_Ads.stStatus.nAckSeq")) == seq, 0.1, f"ack of {name}"
        )
        reason = self.enum_name("E_RejectReason", int(self.read("GVL_Ads.stStatus.eReject")))
        if reason != expect:
            raise CellDriveError(
                f"request {name}: got {reason}, expected {expect} "
                f"(state {self.state()}, fault {self.fault()})"
            )
        return reason

    # ---- samples -----------------------------------------------------------------------------
    def start_recording(self) -> None:
        """Keep every sample written from now on."""
        self._recording = True
        self._samples = []
        self.lost_samples = 0
        self._next_sample = int(self.read("GVL_Ads.nSampleCount"))

    def drain(self) -> None:
        """Copy the samples written since the last drain out of the ring buffer."""
        if not self._recording:
            return
        count = int(self.read("GVL_Ads.nSampleCount"))
        size = int(self.read("GVL_Ads.nSampleBufferSize"))
        new = (count - self._next_sample) % _UDINT
        if new > size:
            self.lost_samples += new - size
            self._next_sample = (count - size) % _UDINT
            new = size
        for k in range(new):
            idx = (self._next_sample + k) % size
            self._samples.append(self.read(f"GVL_Ads.aSamples[{idx}]"))
        self._next_sample = count

    def recording(self, from_state: str | None = None) -> Recording:
        """The samples kept so far; with ``from_state``, from its first sample on (t = 0 there)."""
        self.drain()
        rows = self._samples
        if from_state is not None:
            code = self.enum_value("E_CellState", from_state)
            first = next((i for i, s in enumerate(rows) if int(s["eState"]) == code), None)
            if first is None:
                raise CellDriveError(f"no sample in state {from_state} was recorded")
            rows = rows[first:]
        if not rows:
            raise CellDriveError("no samples recorded")
        t = np.array([float(s["fTime"]) for s in rows])
        return Recording(
            t_s=t - t[0],
            z_m=np.array([float(s["fPosZ"]) for s in rows]),
            vz_m_per_s=np.array([float(s["fVelZ"]) for s in rows]),
            fn_n=np.array([float(s["fForceNormal"]) for s in rows]),
            contact=np.array([bool(s["bContact"]) for s in rows]),
            stiffness_n_per_m=np.array([float(s["fStiffness"]) for s in rows]),
            state=[self.enum_name("E_CellState", int(s["eState"])) for s in rows],
            lost_samples=self.lost_samples,
        )


__all__ = [
    "CONFIG_DIR",
    "PLC_PROJECT",
    "PRESETS_DIR",
    "CellDriveError",
    "CellDriver",
    "Recording",
    "load_preset",
    "new_cell",
]
