"""Configuration of the simulated cell: plants, scenarios, the I/O map and the service (YAML).

Files (under ``config/`` of the repository unless a path says otherwise):
- ``plants/<name>.yaml``: a reference plant (drive parameters, surface, F/T sensor);
- ``scenarios/<name>.yaml``: one experiment's circumstances (true surface offset from where the
  controller expects it, start height, stiffness or friction overrides, noise seed);
- ``io/<name>.yaml``: the I/O map (plant signal -> PLC variable links), read by ``fakes.iomap``;
- ``sim.yaml``: what ``python -m fakes serve`` composes (plant, scenario, PLC project, I/O map,
  and the ``ads``/``clock`` sections, which belong to the service and are passed through).

Every error names the file, the key path and what is allowed, e.g.
``config/plants/fast-cell.yaml: drive.tau_s: must be > 0, got -0.02``.
Reading files is the only I/O here; the plant itself never sees YAML.
"""

from __future__ import annotations

import dataclasses
import difflib
import types
import typing
from collections.abc import Mapping
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, TypeVar

import yaml

from fakes.plant import DriveParams, PlantParams, SensorParams, SurfaceParams

CONFIG_DIR = Path(__file__).resolve().parent.parent / "config"
AXES = ("x", "y", "z")
KNEE_TABLE1_N_PER_M = 2500.0  # the paper's Table I: soft first 3.2 mm of contact

T = TypeVar("T")


class ConfigError(ValueError):
    """A configuration file (or mapping) is invalid; the message says where and why."""


# (minimum, maximum, minimum exclusive) per "Class.field"; None = unbounded.
_LIMITS: dict[str, tuple[float | None, float | None, bool]] = {
    "DriveParams.tau_s": (0.0, 10.0, True),
    "DriveParams.delay_cycles": (0, 100, False),
    "DriveParams.substeps": (10, 10_000, False),  # the reference plants need >= 10 per cycle
    "DriveParams.increments_per_m": (0.0, 1e12, True),
    "DriveParams.velocity_limit_m_per_s": (0.0, 100.0, True),
    "DriveParams.accel_limit_m_per_s2": (0.0, 1e4, True),
    "DriveParams.position_min_m": (-100.0, 100.0, False),
    "DriveParams.position_max_m": (-100.0, 100.0, False),
    "DriveParams.quick_stop_decel_m_per_s2": (0.0, 1e4, True),
    "DriveParams.startup_cycles": (0, 100_000, False),
    "SurfaceParams.stiffness_n_per_m": (0.0, 1e9, True),
    "SurfaceParams.knee_stiffness_n_per_m": (0.0, 1e9, True),
    "SurfaceParams.knee_depth_m": (0.0, 0.1, False),
    "SurfaceParams.friction_mu": (0.0, 2.0, False),
    "SurfaceParams.friction_velocity_m_per_s": (0.0, 1.0, True),
    "SensorParams.counts_per_n": (0.0, 1e9, True),
    "SensorParams.counts_per_nm": (0.0, 1e9, True),
    "SensorParams.noise_force_n": (0.0, 100.0, False),
    "SensorParams.noise_torque_nm": (0.0, 10.0, False),
    "SensorParams.tool_mass_kg": (0.0, 100.0, False),
    "SensorParams.tool_length_m": (-2.0, 2.0, False),
    "SensorParams.range_force_n": (0.0, 1e5, True),
    "SensorParams.range_torque_nm": (0.0, 1e4, True),
    "SensorParams.sample_rate_hz": (0.0, 1e6, True),
    "SensorParams.initial_counter": (0, 2**32 - 1, False),
    "SensorParams.seed": (0, 2**63 - 1, False),
    "PlantFile.estop_sto_delay_s": (0.0, 60.0, False),
    "ScenarioFile.surface_offset_mm": (-1000.0, 1000.0, False),
    "ScenarioFile.start_height_mm": (-100.0, 10_000.0, False),
    "ScenarioFile.stiffness_n_per_m": (0.0, 1e9, True),
    "ScenarioFile.friction_mu": (0.0, 2.0, False),
    "ScenarioFile.seed": (0, 2**63 - 1, False),
    "ScenarioFile.tool_mass_kg": (0.0, 100.0, False),
}


@dataclass(frozen=True)
class PlantFile:
    """``config/plants/<name>.yaml``."""

    name: str
    description: str = ""
    drive: DriveParams = field(default_factory=DriveParams)
    axes: dict[str, dict[str, Any]] = field(default_factory=dict)  # per-axis drive overrides
    surface: SurfaceParams = field(default_factory=SurfaceParams)
    sensor: SensorParams = field(default_factory=SensorParams)
    estop_sto_delay_s: float | None = None


@dataclass(frozen=True)
class ScenarioFile:
    """``config/scenarios/<name>.yaml``: one run's circumstances on a plant."""

    name: str
    description: str = ""
    surface_offset_mm: float = 0.0  # true surface minus expected surface, along the normal
    start_height_mm: float = 100.0  # tool tip start above the expected surface
    stiffness_n_per_m: float | None = None  # None: the plant's k_e
    surface_normal: tuple[float, float, float] | None = None  # None: the plant's (a tilted part)
    knee: bool | None = None  # None: as the plant; True: Table I knee; False: linear
    friction_mu: float | None = None
    seed: int | None = None  # noise seed
    tool_mass_kg: float | None = None
    drive: dict[str, Any] = field(default_factory=dict)  # drive overrides for every axis


@dataclass(frozen=True)
class SimFile:
    """``config/sim.yaml``: the simulated cell the service composes."""

    # A name under plants/ (scenarios/), a path to a file, or (in a mapping) the inline content.
    plant: str = "paper-cell"
    scenario: str = "nominal"
    plc_project: str = "../plc/CellCtl/CellPlc/CellPlc.plcproj"  # relative to the file
    # The tasks of the project the cell runs (comma-separated): not the test task (PRG_Tests).
    plc_tasks: str = "PlcTask"
    io_map: str = "io/cellctl.yaml"
    ads: dict[str, Any] = field(default_factory=dict)  # the ADS server's section (its own schema)
    clock: dict[str, Any] = field(default_factory=dict)  # the service clock's section


@dataclass(frozen=True)
class SimConfig:
    """A resolved ``sim.yaml``: files loaded, paths absolute."""

    source: str
    plant: PlantFile
    scenario: ScenarioFile
    plant_params: PlantParams
    plc_project: Path
    io_map: Path
    ads: dict[str, Any]
    clock: dict[str, Any]
    plc_tasks: tuple[str, ...] = ("PlcTask",)


# ---- generic loading ---------------------------------------------------------------------------


def read_yaml(path: Path) -> dict[str, Any]:
    """Parse a YAML file that must hold a mapping."""
    try:
        text = path.read_text(encoding="utf-8")
    except OSError as exc:
        raise ConfigError(f"{path}: cannot read: {exc.strerror or exc}") from exc
    try:
        data = yaml.safe_load(text)
    except yaml.YAMLError as exc:
        raise ConfigError(f"{path}: not valid YAML: {exc}") from exc
    if data is None:
        data = {}
    if not isinstance(data, dict):
        raise ConfigError(f"{path}: the top level must be a mapping, got {type(data).__name__}")
    return data


def load_dataclass(
    cls: type[T], data: object, source: str, key: str = "", base: T | None = None
) -> T:
    """Build ``cls`` from a mapping, checking keys, types and ranges; ``base`` gives defaults."""
    where = f"{source}: {key}" if key else f"{source}"
    if not isinstance(data, Mapping):
        raise ConfigError(f"{where}: expected a mapping, got {_kind(data)}")
    fields = {f.name: f for f in dataclasses.fields(cls)}  # type: ignore[arg-type]
    hints = typing.get_type_hints(cls)
    values: dict[str, Any] = {}
    for name, raw in data.items():
        if name not in fields:
            where_key = _at(source, key, str(name))
            raise ConfigError(f"{where_key}: unknown key; {_allowed(name, fields)}")
        path = f"{key}.{name}" if key else str(name)
        values[name] = _convert(hints[name], raw, source, path, f"{cls.__name__}.{name}")
    missing = [
        n
        for n, f in fields.items()
        if n not in values
        and base is None
        and f.default is dataclasses.MISSING
        and f.default_factory is dataclasses.MISSING
    ]
    if missing:
        raise ConfigError(f"{where}: missing required key(s): {', '.join(missing)}")
    if base is not None:
        return dataclasses.replace(base, **values)  # type: ignore[type-var]
    return cls(**values)


def _at(source: str, key: str, name: str) -> str:
    return f"{source}: {key}.{name}" if key else f"{source}: {name}"


def _allowed(name: object, fields: Mapping[str, object]) -> str:
    hint = difflib.get_close_matches(str(name), list(fields), n=1)
    allowed = f"allowed: {', '.join(sorted(fields))}"
    return f"did you mean {hint[0]!r}? {allowed}" if hint else allowed


def _kind(value: object) -> str:
    return "null" if value is None else f"{type(value).__name__} {value!r}"


def _convert(tp: Any, raw: object, source: str, path: str, limit_key: str) -> Any:
    where = f"{source}: {path}"
    origin = typing.get_origin(tp)
    args = typing.get_args(tp)
    if origin in (typing.Union, types.UnionType):
        inner = [a for a in args if a is not type(None)]
        if raw is None and type(None) in args:
            return None
        if len(inner) == 1:
            return _convert(inner[0], raw, source, path, limit_key)
        raise ConfigError(f"{where}: unsupported type {tp}")  # pragma: no cover - schema bug
    if dataclasses.is_dataclass(tp):
        return load_dataclass(tp, raw, source, path)  # type: ignore[arg-type]
    if origin is tuple:
        if not isinstance(raw, list | tuple):
            raise ConfigError(f"{where}: expected a list of {len(args)} numbers, got {_kind(raw)}")
        if len(raw) != len(args):
            raise ConfigError(f"{where}: expected {len(args)} values, got {len(raw)}")
        return tuple(
            _convert(a, v, source, f"{path}[{i}]", limit_key)
            for i, (a, v) in enumerate(zip(args, raw, strict=True))
        )
    if origin is dict:
        if raw is None:
            return {}
        if not isinstance(raw, Mapping):
            raise ConfigError(f"{where}: expected a mapping, got {_kind(raw)}")
        return dict(raw)
    if tp is bool:
        if not isinstance(raw, bool):
            raise ConfigError(f"{where}: expected true or false, got {_kind(raw)}")
        return raw
    if tp is int:
        if isinstance(raw, bool) or not isinstance(raw, int):
            raise ConfigError(f"{where}: expected an integer, got {_kind(raw)}")
        _check_range(raw, where, limit_key)
        return raw
    if tp is float:
        if isinstance(raw, bool) or not isinstance(raw, int | float):
            raise ConfigError(f"{where}: expected a number, got {_kind(raw)}")
        _check_range(float(raw), where, limit_key)
        return float(raw)
    if tp is str:
        if not isinstance(raw, str):
            raise ConfigError(f"{where}: expected a string, got {_kind(raw)}")
        return raw
    raise ConfigError(f"{where}: unsupported type {tp}")  # pragma: no cover - schema bug


def _check_range(value: float, where: str, limit_key: str) -> None:
    limits = _LIMITS.get(limit_key)
    if limits is None:
        return
    lo, hi, lo_exclusive = limits
    if lo is not None and (value <= lo if lo_exclusive else value < lo):
        raise ConfigError(f"{where}: must be {'>' if lo_exclusive else '>='} {lo}, got {value}")
    if hi is not None and value > hi:
        raise ConfigError(f"{where}: must be <= {hi}, got {value}")


# ---- plants, scenarios, sim --------------------------------------------------------------------


def resolve_file(ref: str, kind: str, base_dir: Path) -> Path:
    """A name (``paper-cell``) means ``<dir>/<kind>/<name>.yaml``, looked up in ``base_dir``
    and then in the repository's ``config/``; anything else is a path relative to ``base_dir``.
    """
    if "/" not in ref and not ref.endswith((".yaml", ".yml")):
        dirs = list(dict.fromkeys([base_dir / kind, CONFIG_DIR / kind]))
        for d in dirs:
            if (d / f"{ref}.yaml").is_file():
                return d / f"{ref}.yaml"
        known = sorted({p.stem for d in dirs for p in d.glob("*.yaml")})
        searched = ", ".join(str(d) for d in dirs)
        raise ConfigError(f"no {kind[:-1]} named {ref!r} in {searched}; known: {known}")
    path = Path(ref)
    return path if path.is_absolute() else base_dir / path


def load_plant(ref: str | Path, base_dir: Path = CONFIG_DIR) -> PlantFile:
    path = resolve_file(str(ref), "plants", base_dir)
    plant = load_dataclass(PlantFile, read_yaml(path), str(path))
    _check_axes(plant, str(path))
    return plant


def _check_axes(plant: PlantFile, source: str) -> None:
    for axis, overrides in plant.axes.items():
        if axis not in AXES:
            raise ConfigError(f"{source}: axes.{axis}: unknown axis; allowed: {', '.join(AXES)}")
        load_dataclass(DriveParams, overrides, source, f"axes.{axis}", base=plant.drive)


def load_scenario(ref: str | Path, base_dir: Path = CONFIG_DIR) -> ScenarioFile:
    path = resolve_file(str(ref), "scenarios", base_dir)
    scenario = load_dataclass(ScenarioFile, read_yaml(path), str(path))
    load_dataclass(DriveParams, scenario.drive, str(path), "drive")  # check keys and values now
    return scenario


def plant_params(plant: PlantFile, scenario: ScenarioFile, source: str = "") -> PlantParams:
    """Combine a reference plant with a scenario into the parameters of one plant instance."""
    drives = tuple(
        load_dataclass(
            DriveParams,
            scenario.drive,
            source,
            "scenario drive",
            base=load_dataclass(
                DriveParams, plant.axes.get(a, {}), source, f"axes.{a}", base=plant.drive
            ),
        )
        for a in AXES
    )
    for a, d in zip(AXES, drives, strict=True):
        lo, hi = d.position_min_m, d.position_max_m
        if lo is not None and hi is not None and lo >= hi:
            raise ConfigError(
                f"{source}: axes.{a}: position_min_m ({lo}) must be below position_max_m ({hi})"
            )
    surface = plant.surface
    if scenario.surface_normal is not None:
        surface = dataclasses.replace(surface, normal=scenario.surface_normal)
    nx, ny, nz = surface.normal
    norm = (nx * nx + ny * ny + nz * nz) ** 0.5
    if norm < 1e-9:
        raise ConfigError(f"{source}: surface normal: must not be the zero vector")
    q1 = (nx / norm, ny / norm, nz / norm)
    expected = surface.point_m
    offset_m = scenario.surface_offset_mm * 1e-3
    start_m = scenario.start_height_mm * 1e-3
    changes: dict[str, Any] = {
        "normal": q1,
        "point_m": tuple(p + q * offset_m for p, q in zip(expected, q1, strict=True)),
    }
    if scenario.stiffness_n_per_m is not None:
        changes["stiffness_n_per_m"] = scenario.stiffness_n_per_m
    if scenario.knee is False:
        changes["knee_stiffness_n_per_m"] = None
    elif scenario.knee is True and surface.knee_stiffness_n_per_m is None:
        changes["knee_stiffness_n_per_m"] = KNEE_TABLE1_N_PER_M
    if scenario.friction_mu is not None:
        changes["friction_mu"] = scenario.friction_mu
    sensor = plant.sensor
    if scenario.seed is not None:
        sensor = dataclasses.replace(sensor, seed=scenario.seed)
    if scenario.tool_mass_kg is not None:
        sensor = dataclasses.replace(sensor, tool_mass_kg=scenario.tool_mass_kg)
    start = (
        expected[0] + q1[0] * start_m,
        expected[1] + q1[1] * start_m,
        expected[2] + q1[2] * start_m,
    )
    return PlantParams(
        name=f"{plant.name}/{scenario.name}",
        drives=drives,  # type: ignore[arg-type]
        surface=dataclasses.replace(surface, **changes),
        sensor=sensor,
        start_position_m=start,
        estop_sto_delay_s=plant.estop_sto_delay_s,
    )


def load_sim(source: str | Path | Mapping[str, Any], base_dir: Path | None = None) -> SimConfig:
    """Load ``sim.yaml`` (a path) or an equivalent mapping; names resolve under ``base_dir``.

    For a file, ``base_dir`` defaults to the file's directory; for a mapping, to ``config/``.
    ``plant`` and ``scenario`` may also be given inline as mappings with a file's content.
    """
    if isinstance(source, Mapping):
        data: dict[str, Any] = dict(source)
        where = "<sim config>"
        base = base_dir or CONFIG_DIR
    else:
        path = Path(source)
        data = read_yaml(path)
        where = str(path)
        base = base_dir or path.resolve().parent
    inline_plant = data.get("plant")
    inline_scenario = data.get("scenario")
    if isinstance(inline_plant, Mapping):
        data["plant"] = str(inline_plant.get("name", "inline"))
    if isinstance(inline_scenario, Mapping):
        data["scenario"] = str(inline_scenario.get("name", "inline"))
    sim = load_dataclass(SimFile, data, where)
    if isinstance(inline_plant, Mapping):
        plant = load_dataclass(PlantFile, inline_plant, where, "plant")
        _check_axes(plant, where)
    else:
        plant = load_plant(sim.plant, base)
    if isinstance(inline_scenario, Mapping):
        scenario = load_dataclass(ScenarioFile, inline_scenario, where, "scenario")
        load_dataclass(DriveParams, scenario.drive, where, "scenario.drive")
    else:
        scenario = load_scenario(sim.scenario, base)
    return SimConfig(
        source=where,
        plant=plant,
        scenario=scenario,
        plant_params=plant_params(plant, scenario, where),
        plc_project=_path(sim.plc_project, base),
        io_map=_path(sim.io_map, base),
        ads=sim.ads,
        clock=sim.clock,
        plc_tasks=_task_names(sim.plc_tasks, where),
    )


def _task_names(text: str, where: str) -> tuple[str, ...]:
    names = tuple(n.strip() for n in text.split(",") if n.strip())
    if not names:
        raise ConfigError(f"{where}: plc_tasks: name at least one task of the project (PlcTask)")
    return names


def _path(ref: str, base: Path) -> Path:
    p = Path(ref)
    return (p if p.is_absolute() else base / p).resolve()
