"""The grid file of ``scripts/sweep.py``: parse, check and expand it into cases. Reads one file.

A case is a plant (a name under config/plants/, with ``plant_overrides`` deep-merged into the
file's content), a scenario (the keys of config/scenarios/*.yaml), a preset with ``params`` on
top, a duration and targets. ``matrix`` expands one entry into a case per combination of its
scenario values, named ``NAME/key=value,...``. Errors name the file, the case and the key.
"""

from __future__ import annotations

import copy
import itertools
from collections.abc import Mapping
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import yaml

CONFIG_DIR = Path(__file__).resolve().parent.parent / "config"

CASE_KEYS = (
    "name",
    "plant",
    "preset",
    "plant_overrides",
    "scenario",
    "params",
    "duration_s",
    "matrix",
    "targets",
)
DEFAULT_KEYS = tuple(k for k in CASE_KEYS if k not in ("name", "matrix"))
SCENARIO_KEYS = (
    "surface_offset_mm",
    "start_height_mm",
    "stiffness_n_per_m",
    "surface_normal",
    "knee",
    "friction_mu",
    "seed",
    "tool_mass_kg",
    "drive",
)
# target name -> what it bounds (all maxima, except the two booleans)
TARGETS = {
    "peak_force_n": "peak of the true normal force after contact [N]",
    "contact_time_s": "first true force > 1 N, from START_PASS [s]",
    "settle_after_contact_s": "settled within +-1 N of F_d, after contact [s]",
    "liftoffs": "number of lift-offs after first contact",
    "no_oscillation": "no sustained oscillation over the last 1 s",
    "no_fault": "the PLC latched no fault",
    "traverse_band_n": "max |F_n - F_d| over the whole TRAVERSE [N]",
    "completes": "the pass ends in IDLE after its retract",
}
_SHORT = {"surface_offset_mm": "off", "stiffness_n_per_m": "k", "seed": "seed"}


class GridError(ValueError):
    """The grid file is invalid; the message names the file, the case and the key."""


@dataclass(frozen=True)
class SweepCase:
    """One run of the sweep."""

    name: str
    plant: str
    preset: str
    plant_overrides: dict[str, Any] = field(default_factory=dict)
    scenario: dict[str, Any] = field(default_factory=dict)
    params: dict[str, Any] = field(default_factory=dict)
    duration_s: float = 3.0
    targets: dict[str, Any] = field(default_factory=dict)

    @property
    def file_stem(self) -> str:
        """A file name for the case's log."""
        return "".join(c if c.isalnum() or c in "-_.+" else "_" for c in self.name)


def deep_merge(base: Mapping[str, Any], top: Mapping[str, Any]) -> dict[str, Any]:
    """``base`` with ``top`` merged in: mappings recursively, anything else replaced."""
    out = copy.deepcopy(dict(base))
    for key, value in top.items():
        if isinstance(value, Mapping) and isinstance(out.get(key), Mapping):
            out[key] = deep_merge(out[key], value)
        else:
            out[key] = copy.deepcopy(value)
    return out


def load_grid(path: Path) -> list[SweepCase]:
    """Every case of a grid file, matrices expanded, in file order."""
    try:
        data = yaml.safe_load(path.read_text(encoding="utf-8"))
    except OSError as exc:
        raise GridError(f"{path}: cannot read: {exc.strerror or exc}") from exc
    except yaml.YAMLError as exc:
        raise GridError(f"{path}: not valid YAML: {exc}") from exc
    if not isinstance(data, dict):
        raise GridError(f"{path}: the top level must be a mapping with 'defaults' and 'cases'")
    unknown = set(data) - {"defaults", "cases", "description"}
    if unknown:
        raise GridError(
            f"{path}: unknown top-level key(s) {sorted(unknown)}; allowed: defaults, cases"
        )
    defaults = data.get("defaults") or {}
    _check_keys(defaults, DEFAULT_KEYS, f"{path}: defaults")
    cases = data.get("cases")
    if not isinstance(cases, list) or not cases:
        raise GridError(f"{path}: 'cases' must be a non-empty list of mappings")
    out: list[SweepCase] = []
    for i, entry in enumerate(cases):
        where = f"{path}: cases[{i}]"
        _check_keys(entry, CASE_KEYS, where)
        name = entry.get("name")
        if not isinstance(name, str) or not name:
            raise GridError(f"{where}: every case needs a 'name' (a non-empty string)")
        out.extend(_expand(name, defaults, entry, f"{path}: case {name!r}"))
    names = [c.name for c in out]
    dupes = sorted({n for n in names if names.count(n) > 1})
    if dupes:
        raise GridError(f"{path}: case names must be unique, repeated: {dupes}")
    return out


def _check_keys(entry: object, allowed: tuple[str, ...], where: str) -> None:
    if not isinstance(entry, Mapping):
        raise GridError(f"{where}: expected a mapping, got {type(entry).__name__}")
    unknown = sorted(set(entry) - set(allowed))
    if unknown:
        raise GridError(f"{where}: unknown key(s) {unknown}; allowed: {', '.join(allowed)}")


def _mapping(entry: Mapping[str, Any], key: str, where: str) -> dict[str, Any]:
    value = entry.get(key) or {}
    if not isinstance(value, Mapping):
        raise GridError(f"{where}: {key}: expected a mapping, got {type(value).__name__}")
    return dict(value)


def _expand(
    name: str, defaults: Mapping[str, Any], entry: Mapping[str, Any], where: str
) -> list[SweepCase]:
    merged = deep_merge(defaults, {k: v for k, v in entry.items() if k not in ("matrix",)})
    plant = merged.get("plant")
    preset = merged.get("preset")
    if not isinstance(plant, str) or not (CONFIG_DIR / "plants" / f"{plant}.yaml").is_file():
        raise GridError(f"{where}: plant: no plant {plant!r} under {CONFIG_DIR / 'plants'}")
    if not isinstance(preset, str) or not (CONFIG_DIR / "presets" / f"{preset}.yaml").is_file():
        raise GridError(f"{where}: preset: no preset {preset!r} under {CONFIG_DIR / 'presets'}")
    duration = merged.get("duration_s", 3.0)
    if isinstance(duration, bool) or not isinstance(duration, int | float) or not duration > 0:
        raise GridError(f"{where}: duration_s: must be a number > 0, got {duration!r}")
    scenario = _mapping(merged, "scenario", where)
    _check_keys(scenario, SCENARIO_KEYS, f"{where}: scenario")
    targets = _mapping(merged, "targets", where)
    _check_keys(targets, tuple(TARGETS), f"{where}: targets")
    targets = {k: v for k, v in targets.items() if v is not None}  # null: not checked here
    for key, value in targets.items():
        boolean = key in ("no_oscillation", "no_fault", "completes")
        if boolean != isinstance(value, bool) or not isinstance(value, int | float):
            kind = "true or false" if boolean else "a number"
            raise GridError(f"{where}: targets.{key}: must be {kind}, got {value!r}")
    matrix = _mapping(entry, "matrix", where)
    _check_keys(matrix, SCENARIO_KEYS, f"{where}: matrix")
    for key, values in matrix.items():
        if not isinstance(values, list) or not values:
            raise GridError(f"{where}: matrix.{key}: must be a non-empty list of values")
    combos: list[dict[str, Any]] = [
        dict(zip(matrix, combo, strict=True)) for combo in itertools.product(*matrix.values())
    ]
    cases = []
    for combo in combos:
        suffix = ",".join(f"{_SHORT.get(k, k)}={_fmt(v)}" for k, v in combo.items())
        cases.append(
            SweepCase(
                name=f"{name}/{suffix}" if suffix else name,
                plant=plant,
                preset=preset,
                plant_overrides=_mapping(merged, "plant_overrides", where),
                scenario={**scenario, **combo, "name": name},
                params=_mapping(merged, "params", where),
                duration_s=float(duration),
                targets=targets,
            )
        )
    return cases


def _fmt(value: object) -> str:
    if isinstance(value, float) and value.is_integer():
        return f"{value:+.0f}" if value < 0 else f"{value:.0f}"
    return str(value)
