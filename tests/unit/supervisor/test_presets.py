"""cellctl.presets: the repository's presets, the extends chain, and clear errors."""

from __future__ import annotations

from pathlib import Path

import pytest
import yaml

from cellctl.declarations import load_declarations
from cellctl.params import ParamBlock
from cellctl.presets import PRESETS_DIR, PresetError, available_presets, load_preset

TABLE = load_declarations()


@pytest.mark.parametrize("name", available_presets())
def test_every_repository_preset_loads(name: str) -> None:
    preset = load_preset(name, TABLE)
    raw = yaml.safe_load((PRESETS_DIR / f"{name}.yaml").read_text())
    for field, value in (raw.get("params") or {}).items():
        assert preset.block[field] == value, field
    assert preset.chain[0] == name


def test_extends_applies_the_parent_first() -> None:
    e2b = load_preset("e2b", TABLE)
    assert e2b.chain == ("e2b", "paper-common")
    assert e2b.title == "E2b" and e2b.plant == "paper-cell"
    assert e2b.block["eStrategy"] == "MODULATED_APPROACH"
    assert e2b.block["fStiffnessContact"] == 1000.0  # e2b's own
    assert e2b.block["fOmega"] == 10.0  # paper-common's
    assert e2b.block["fTauHat"] == ParamBlock.defaults(TABLE)["fTauHat"]  # nobody sets it
    assert "fTauHat" not in e2b.values and e2b.values["fOmega"] == 10.0
    child = load_preset("guarded-fast-cell-pass", TABLE)
    assert child.block["fTraverseLength"] == 0.05  # overrides the parent's 0.0
    assert child.plant == "fast-cell"


def write(folder: Path, name: str, text: str) -> None:
    (folder / f"{name}.yaml").write_text(text)


@pytest.mark.parametrize(
    ("text", "message"),
    [
        (
            "params:\n  fStifnessContact: 1.0\n",
            r"bad.yaml: params.fStifnessContact: ST_Params has no field 'fStifnessContact' "
            r"\(did you mean 'fStiffnessContact'\?\)",
        ),
        (
            "params:\n  fForceDesired: ten\n",
            r"params.fForceDesired: must be a number \(LREAL\) \[N\], got 'ten'",
        ),
        ("params:\n  fForceDesired: true\n", r"params.fForceDesired: must be a number"),
        (
            "params:\n  nTareSamples: 2.5\n",
            r"params.nTareSamples: must be a whole number 0..4294967295",
        ),
        ("params:\n  nTareSamples: -1\n", r"params.nTareSamples: must be a whole number"),
        (
            "params:\n  eStrategy: GUARD\n",
            r"params.eStrategy: E_Strategy has no member 'GUARD' \(did you mean 'GUARDED'\?\) "
            r"\(members: IMPEDANCE_ONLY, MODULATED_APPROACH, MODULATED_THROUGHOUT, GUARDED\)",
        ),
        ("params:\n  eStrategy: 3\n", r"params.eStrategy: E_Strategy has no member 3"),
        ("params:\n  fForceDesired: .nan\n", r"params.fForceDesired: must be a finite number"),
        ("params: [1, 2]\n", r"bad.yaml: params: must be a mapping"),
        ("parms: {}\n", r"bad.yaml: parms: unknown key \(did you mean 'params'\?\)"),
        ("- a\n", r"bad.yaml: a preset is a mapping"),
        ("params: {a: 1\n", r"bad.yaml: not valid YAML"),
        ("extends: 3\n", r"bad.yaml: extends: must name another preset"),
    ],
)
def test_errors(tmp_path: Path, text: str, message: str) -> None:
    write(tmp_path, "bad", text)
    with pytest.raises(PresetError, match=message):
        load_preset("bad", TABLE, tmp_path)


def test_qualified_enum_members_are_accepted(tmp_path: Path) -> None:
    write(tmp_path, "q", "params:\n  eStrategy: E_Strategy.IMPEDANCE_ONLY\n")
    assert load_preset("q", TABLE, tmp_path).block["eStrategy"] == "IMPEDANCE_ONLY"


def test_extends_loop(tmp_path: Path) -> None:
    write(tmp_path, "a", "extends: b\n")
    write(tmp_path, "b", "extends: c\n")
    write(tmp_path, "c", "extends: a\n")
    with pytest.raises(PresetError, match=r"'extends' loops \(a -> b -> c -> a\)"):
        load_preset("a", TABLE, tmp_path)
    write(tmp_path, "self", "extends: self\n")
    with pytest.raises(PresetError, match=r"loops \(self -> self\)"):
        load_preset("self", TABLE, tmp_path)


def test_missing_preset_lists_the_available_ones(tmp_path: Path) -> None:
    with pytest.raises(PresetError, match=r"no preset 'e4' .*available: .*e1a, e1b, e2a"):
        load_preset("e4", TABLE)
    with pytest.raises(PresetError, match=r"did you mean 'e2b'"):
        load_preset("e2c", TABLE)
    write(tmp_path, "child", "extends: parent\n")
    with pytest.raises(PresetError, match=r"no preset 'parent' .*\(extended by .*child.yaml\)"):
        load_preset("child", TABLE, tmp_path)
