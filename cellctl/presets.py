"""Parameter presets: YAML files under ``config/presets/`` (see config/presets/README.md).

A preset is a mapping with ``params`` (``ST_Params`` member -> value, enum members by name),
optionally ``extends`` (another preset whose params apply first), ``name``, ``description`` and
``plant`` (the reference plant it is tuned for). Fields no preset in the chain names keep the
PLC's declared defaults. Reads only those files; names and types are checked against the PLC's
declarations, with errors that name the file and key and say what fits.
"""

from __future__ import annotations

import difflib
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import yaml

from cellctl.config import CONFIG_DIR
from cellctl.errors import ConfigError
from cellctl.params import ParamBlock, ParamError, ParamValue
from drivers.plc_types import PlcTypeTable

PRESETS_DIR = CONFIG_DIR / "presets"
_KEYS = ("name", "description", "extends", "plant", "params")


class PresetError(ConfigError):
    """A preset is missing, malformed, or names a field or value the PLC does not declare."""


@dataclass(frozen=True)
class Preset:
    """A loaded preset: its chain (itself first) and the merged, typed values it sets."""

    name: str  # file stem, as given to `params load`
    title: str  # its `name:` field (e.g. "E2b"), or the stem
    description: str
    plant: str | None
    chain: tuple[str, ...]
    values: dict[str, ParamValue]  # only the fields the chain sets
    block: ParamBlock  # the PLC's defaults with those values applied


def available_presets(presets_dir: Path | None = None) -> list[str]:
    folder = presets_dir if presets_dir is not None else PRESETS_DIR
    return sorted(p.stem for p in folder.glob("*.yaml"))


def load_preset(name: str, types: PlcTypeTable, presets_dir: Path | None = None) -> Preset:
    """The preset ``name`` with its ``extends`` chain, checked against the declarations."""
    folder = presets_dir if presets_dir is not None else PRESETS_DIR
    chain: list[tuple[str, Path, dict[str, Any]]] = []
    current: str | None = name
    while current is not None:
        names = [c[0] for c in chain]
        if current in names:
            loop = " -> ".join([*names, current])
            raise PresetError(f"preset {name!r}: 'extends' loops ({loop}); break the cycle")
        path = folder / f"{current}.yaml"
        if not path.is_file():
            known = available_presets(folder)
            via = f" (extended by {chain[-1][1]})" if chain else ""
            match = difflib.get_close_matches(current, known, n=1)
            hint = f"; did you mean {match[0]!r}?" if match else ""
            raise PresetError(
                f"no preset {current!r} in {folder}{via}{hint} "
                f"(available: {', '.join(known) or 'none'})"
            )
        data = _read(path)
        chain.append((current, path, data))
        nxt = data.get("extends")
        if nxt is not None and not isinstance(nxt, str):
            raise PresetError(f"{path}: extends: must name another preset, got {nxt!r}")
        current = nxt
    block = ParamBlock.defaults(types)
    values: dict[str, ParamValue] = {}
    for _stem, path, data in reversed(chain):
        try:
            block = block.with_values(data.get("params") or {}, where=f"{path}: params.")
        except ParamError as exc:
            raise PresetError(str(exc)) from None
        values.update({k: block[k] for k in data.get("params") or {}})
    stem, _path, top = chain[0]
    plant = top.get("plant", next((d.get("plant") for _, _, d in chain if d.get("plant")), None))
    return Preset(
        name=stem,
        title=str(top.get("name", stem)),
        description=str(top.get("description", "")),
        plant=None if plant is None else str(plant),
        chain=tuple(c[0] for c in chain),
        values=values,
        block=block,
    )


def _read(path: Path) -> dict[str, Any]:
    try:
        data = yaml.safe_load(path.read_text())
    except (OSError, UnicodeDecodeError) as exc:
        raise PresetError(f"{path}: cannot read it: {exc}") from None
    except yaml.YAMLError as exc:
        raise PresetError(f"{path}: not valid YAML: {exc}") from None
    if not isinstance(data, dict):
        raise PresetError(f"{path}: a preset is a mapping with a 'params' mapping")
    for key in data:
        if key not in _KEYS:
            match = difflib.get_close_matches(str(key), _KEYS, n=1)
            hint = f" (did you mean {match[0]!r}?)" if match else ""
            raise PresetError(f"{path}: {key}: unknown key{hint} (allowed: {', '.join(_KEYS)})")
    params = data.get("params", {})
    if params is not None and not isinstance(params, dict):
        raise PresetError(f"{path}: params: must be a mapping of ST_Params fields to values")
    for field in params or {}:
        if not isinstance(field, str):
            raise PresetError(f"{path}: params: field names are text, got {field!r}")
    return data


__all__ = ["PRESETS_DIR", "ParamError", "Preset", "PresetError", "available_presets", "load_preset"]
