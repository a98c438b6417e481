"""The cell configuration ``config/cell.yaml``: the targets cellctl talks to, by name.

Reads that file (and, for a simulated target, the plant and scenario YAML its ``sim_config``
composes, for the servo lag and contact stiffness the stability pre-check needs). No sockets.
Every error names the file and key and says what is allowed, e.g.
``config/cell.yaml: targets.cx5130.net_id: must be an AMS NetId (6 numbers 0..255 joined by
'.'), got '5.80.201'``. The file's own comments document every field.
"""

from __future__ import annotations

import difflib
import re
from collections.abc import Mapping
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import yaml

from cellctl.errors import ConfigError

CONFIG_DIR = Path(__file__).resolve().parent.parent / "config"
DEFAULT_CELL_CONFIG = CONFIG_DIR / "cell.yaml"
DEFAULT_SIM_CONFIG = CONFIG_DIR / "sim.yaml"
SIM_TARGET = "sim"
ADS_TCP_PORT = 48898
_NET_ID = re.compile(r"^\d{1,3}(\.\d{1,3}){5}$")
_NAME = re.compile(r"^[A-Za-z0-9][A-Za-z0-9_.-]*$")
_REAL_KEYS = ("net_id", "host", "port", "local_net_id", "servo_lag_s", "stiffness_range_n_per_m",
              "delay_cycles", "sim", "preset")  # fmt: skip
_SIM_KEYS = ("sim", "sim_config", "servo_lag_s", "stiffness_range_n_per_m", "delay_cycles",
             "preset")  # fmt: skip


@dataclass(frozen=True)
class TargetConfig:
    """One target: where it is on the wire and the physics the parameter pre-check assumes.

    A simulated target has no address until its child process listens (``net_id``/``host``/
    ``port`` are None); ``sim_config`` is the ``python -m fakes serve --config`` file.
    """

    name: str
    net_id: str | None
    host: str | None
    port: int
    local_net_id: str | None
    servo_lag_s: float
    stiffness_range_n_per_m: tuple[float, float]
    sim: bool
    sim_config: Path | None = None
    delay_cycles: int = 1
    preset: str | None = None  # the parameter preset `cellctl pass` uses unless told otherwise


@dataclass(frozen=True)
class CellConfig:
    """The targets of ``cell.yaml`` (``sim`` always among them) and the default one."""

    path: Path | None
    targets: dict[str, TargetConfig]
    default_target_name: str

    def target(self, name: str) -> TargetConfig:
        try:
            return self.targets[name]
        except KeyError:
            where = self.path or "the built-in configuration"
            raise ConfigError(
                f"no target {name!r} in {where}{_closest(name, self.targets)} "
                f"(targets: {', '.join(sorted(self.targets))})"
            ) from None

    @property
    def default_target(self) -> TargetConfig:
        return self.target(self.default_target_name)


def load_cell_config(path: Path | str | None = None) -> CellConfig:
    """Read ``cell.yaml`` (default ``config/cell.yaml``; only ``sim`` when that file is absent
    and no path was given)."""
    if path is None and not DEFAULT_CELL_CONFIG.is_file():
        return CellConfig(None, {SIM_TARGET: sim_target(SIM_TARGET)}, SIM_TARGET)
    file = Path(path) if path is not None else DEFAULT_CELL_CONFIG
    try:
        data = yaml.safe_load(file.read_text())
    except FileNotFoundError:
        raise ConfigError(
            f"{file}: no such file (a cell configuration, see config/cell.yaml)"
        ) from None
    except (OSError, UnicodeDecodeError) as exc:
        raise ConfigError(f"{file}: cannot read it: {exc}") from None
    except yaml.YAMLError as exc:
        raise ConfigError(f"{file}: not valid YAML: {exc}") from None
    data = {} if data is None else data
    _expect(
        isinstance(data, dict),
        file,
        "",
        "must be a mapping with 'targets' (and 'default_target')",
        data,
    )
    _no_unknown(data, ("targets", "default_target"), file, "")
    raw_targets = data.get("targets") or {}
    _expect(
        isinstance(raw_targets, dict),
        file,
        "targets",
        "must be a mapping NAME -> fields",
        raw_targets,
    )
    targets = {SIM_TARGET: sim_target(SIM_TARGET)}
    for name, fields in raw_targets.items():
        key = f"targets.{name}"
        _expect(isinstance(name, str) and bool(_NAME.match(name)), file, key,
                "a target name is letters, digits, '_', '-', '.'", name)  # fmt: skip
        _expect(isinstance(fields, dict), file, key, "must be a mapping of fields", fields)
        targets[name] = _target(name, fields, file, key)
    default = data.get("default_target", SIM_TARGET)
    _expect(isinstance(default, str), file, "default_target", "must be a target name", default)
    if default not in targets:
        raise ConfigError(
            f"{file}: default_target: no target {default!r}{_closest(default, targets)} "
            f"(targets: {', '.join(sorted(targets))})"
        )
    return CellConfig(file, targets, default)


def sim_target(name: str = SIM_TARGET, sim_config: Path | str | None = None) -> TargetConfig:
    """A simulated target: servo lag, transport delay and stiffness of the plant it composes."""
    cfg = Path(sim_config) if sim_config is not None else DEFAULT_SIM_CONFIG
    lag, delay, k_range = sim_physics(cfg)
    return TargetConfig(name, None, None, 0, None, lag, k_range, True, cfg, delay)


def sim_physics(sim_config: Path) -> tuple[float, int, tuple[float, float]]:
    """(servo lag [s], delay [cycles], (k_min, k_max) [N/m]) of a simulated cell's config."""
    sim = _read_mapping(sim_config)
    plant = _resolve(sim.get("plant"), "plants", sim_config, "plant")
    scenario = _resolve(sim.get("scenario", {}), "scenarios", sim_config, "scenario")
    drive = {**(plant.get("drive") or {}), **(scenario.get("drive") or {})}
    surface = plant.get("surface") or {}
    try:
        lag = float(drive["tau_s"])
        delay = int(drive.get("delay_cycles", 1))
        k = float(scenario.get("stiffness_n_per_m", surface["stiffness_n_per_m"]))
        knee = scenario.get("knee_stiffness_n_per_m", surface.get("knee_stiffness_n_per_m"))
    except (KeyError, TypeError, ValueError) as exc:
        raise ConfigError(f"{sim_config}: its plant lacks a valid drive.tau_s or surface "
                          f"stiffness ({exc})") from None  # fmt: skip
    ks = [k] + ([float(knee)] if knee is not None else [])
    return lag, delay, (min(ks), max(ks))


# ---- reading ---------------------------------------------------------------------------------
def _target(name: str, fields: Mapping[str, Any], file: Path, key: str) -> TargetConfig:
    sim = fields.get("sim", name == SIM_TARGET)
    _expect(isinstance(sim, bool), file, f"{key}.sim", "must be true or false", sim)
    _no_unknown(fields, _SIM_KEYS if sim else _REAL_KEYS, file, key)
    preset = fields.get("preset")
    _expect(preset is None or isinstance(preset, str), file, f"{key}.preset",
            "must name a preset of config/presets/", preset)  # fmt: skip
    if sim:
        cfg = fields.get("sim_config")
        _expect(cfg is None or isinstance(cfg, str), file, f"{key}.sim_config",
                "must be a path to a sim config (relative to this file)", cfg)  # fmt: skip
        base = sim_target(name, (file.parent / cfg) if cfg else None)
        lag = _positive(fields.get("servo_lag_s", base.servo_lag_s), file, f"{key}.servo_lag_s")
        k_range = _range(fields.get("stiffness_range_n_per_m", base.stiffness_range_n_per_m),
                         file, f"{key}.stiffness_range_n_per_m")  # fmt: skip
        delay = _delay(fields.get("delay_cycles", base.delay_cycles), file, f"{key}.delay_cycles")
        return TargetConfig(
            name, None, None, 0, None, lag, k_range, True, base.sim_config, delay, preset
        )
    for required in ("net_id", "host", "servo_lag_s", "stiffness_range_n_per_m"):
        if required not in fields:
            raise ConfigError(f"{file}: {key}: a real target needs {required} "
                              "(see the comments at the top of config/cell.yaml)")  # fmt: skip
    net_id = _net_id(fields["net_id"], file, f"{key}.net_id")
    host = fields["host"]
    _expect(isinstance(host, str) and host.strip() != "", file, f"{key}.host",
            "must be the PLC's IP address or host name", host)  # fmt: skip
    port = fields.get("port", ADS_TCP_PORT)
    _expect(isinstance(port, int) and not isinstance(port, bool) and 1 <= port <= 65535,
            file, f"{key}.port", "must be a TCP port 1..65535 (ADS: 48898)", port)  # fmt: skip
    local = fields.get("local_net_id")
    local = None if local is None else _net_id(local, file, f"{key}.local_net_id")
    lag = _positive(fields["servo_lag_s"], file, f"{key}.servo_lag_s")
    k_range = _range(fields["stiffness_range_n_per_m"], file, f"{key}.stiffness_range_n_per_m")
    delay = _delay(fields.get("delay_cycles", 1), file, f"{key}.delay_cycles")
    return TargetConfig(
        name, net_id, host.strip(), port, local, lag, k_range, False, None, delay, preset
    )


def _net_id(value: Any, file: Path, key: str) -> str:
    ok = isinstance(value, str) and bool(_NET_ID.match(value))
    ok = ok and all(int(p) <= 255 for p in str(value).split("."))
    _expect(ok, file, key, "must be an AMS NetId (6 numbers 0..255 joined by '.')", value)
    return str(value)


def _positive(value: Any, file: Path, key: str) -> float:
    ok = isinstance(value, int | float) and not isinstance(value, bool) and 0 < value < 10
    _expect(ok, file, key, "must be a time in seconds, > 0 and < 10", value)
    return float(value)


def _delay(value: Any, file: Path, key: str) -> int:
    ok = isinstance(value, int) and not isinstance(value, bool) and 0 <= value <= 100
    _expect(ok, file, key, "must be a whole number of PLC cycles 0..100", value)
    return int(value)


def _range(value: Any, file: Path, key: str) -> tuple[float, float]:
    ok = (
        isinstance(value, list | tuple)
        and len(value) == 2
        and all(isinstance(v, int | float) and not isinstance(v, bool) and v > 0 for v in value)
    )
    ok = ok and value[0] <= value[1]
    _expect(ok, file, key, "must be [min, max] in N/m with 0 < min <= max", value)
    return float(value[0]), float(value[1])


def _read_mapping(path: Path) -> dict[str, Any]:
    try:
        data = yaml.safe_load(path.read_text())
    except FileNotFoundError:
        raise ConfigError(f"{path}: no such file") from None
    except (OSError, UnicodeDecodeError, yaml.YAMLError) as exc:
        raise ConfigError(f"{path}: cannot read it as YAML: {exc}") from None
    if not isinstance(data, dict):
        raise ConfigError(f"{path}: must be a mapping")
    return data


def _resolve(ref: Any, folder: str, referrer: Path, key: str) -> dict[str, Any]:
    """A plant or scenario by name (``folder/NAME.yaml`` next to the referrer, then in
    config/), by path (with a '/' or '.yaml'), or inline as a mapping (config/README.md)."""
    if isinstance(ref, dict):
        return ref
    if not isinstance(ref, str) or not ref:
        raise ConfigError(f"{referrer}: {key}: must name a {key} (e.g. paper-cell) or be a mapping")
    if "/" in ref or ref.endswith(".yaml"):
        return _read_mapping(referrer.parent / ref)
    for base in (referrer.parent, CONFIG_DIR):
        candidate = base / folder / f"{ref}.yaml"
        if candidate.is_file():
            return _read_mapping(candidate)
    raise ConfigError(f"{referrer}: {key}: no {folder}/{ref}.yaml next to it or in {CONFIG_DIR}")


def _expect(ok: bool, file: Path, key: str, allowed: str, got: Any) -> None:
    if not ok:
        where = f"{file}: {key}: " if key else f"{file}: "
        raise ConfigError(f"{where}{allowed}, got {got!r}")


def _no_unknown(data: Mapping[str, Any], allowed: tuple[str, ...], file: Path, key: str) -> None:
    for k in data:
        if k not in allowed:
            where = f"{key}.{k}" if key else str(k)
            raise ConfigError(f"{file}: {where}: unknown key{_closest(str(k), allowed)} "
                              f"(allowed: {', '.join(allowed)})")  # fmt: skip


def _closest(name: str, choices: Any) -> str:
    match = difflib.get_close_matches(name, [str(c) for c in choices], n=1)
    return f" (did you mean {match[0]!r}?)" if match else ""


__all__ = [
    "ADS_TCP_PORT",
    "DEFAULT_CELL_CONFIG",
    "DEFAULT_SIM_CONFIG",
    "SIM_TARGET",
    "CellConfig",
    "TargetConfig",
    "load_cell_config",
    "sim_physics",
    "sim_target",
]
