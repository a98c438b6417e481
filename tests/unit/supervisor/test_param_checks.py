"""cellctl.param_checks: messages in words, every failure reported, the PLC's first reason.

Agreement with the PLC itself is tests/contract/test_params_contract.py; these pin the words.
"""

from __future__ import annotations

import pytest

from cellctl.declarations import load_declarations
from cellctl.param_checks import PRECHECK_REASONS, check_block, describe_reject, range_issues
from cellctl.params import ParamBlock
from cellctl.presets import available_presets, load_preset
from cellctl.stability import LoopPlant

TABLE = load_declarations()
DEFAULTS = ParamBlock.defaults(TABLE)


def test_the_defaults_and_every_preset_pass() -> None:
    assert list(range_issues(DEFAULTS)) == []
    for name in available_presets():
        assert list(range_issues(load_preset(name, TABLE).block)) == [], name


def test_every_failed_condition_is_reported_in_words() -> None:
    bad = DEFAULTS.with_values({"fMassD": 0.0, "fForceDesired": 90.0, "nTareSamples": 0})
    result = check_block(bad)
    assert not result.ok
    assert [e.reason for e in result.errors] == ["IMPEDANCE", "FORCE", "SENSOR"]
    assert result.first_reject == "IMPEDANCE"
    force = result.errors[1]
    assert force.fields == ("fForceDesired", "fForceLimit")
    assert force.message == (
        "FORCE: fForceDesired must be below fForceLimit; "
        "got fForceDesired = 90 N, fForceLimit = 80 N"
    )
    assert force.figures == {"fForceDesired": 90.0, "fForceLimit": 80.0}
    assert (
        result.errors[2].message
        == "SENSOR: nTareSamples must be >= 1; got nTareSamples = 0 samples"
    )


@pytest.mark.parametrize(
    ("changes", "reason", "words"),
    [
        ({"fFilterCutoff": 600.0}, "FILTER", "fFilterCutoff must be > 0 and < 500 Hz"),
        ({"fSurfaceNormalZ": 0.5}, "SURFACE", "unit vector within 1 % (its length is 0.5)"),
        ({"fSurfacePointZ": -1.0}, "SURFACE", "fSurfacePointZ must lie inside the workspace"),
        ({"fTm": 0.0005}, "ADMITTANCE", "fTm must be at least one cycle (0.001 s)"),
        ({"fStiffnessInit": 100.0}, "ESTIMATOR", "within [fStiffnessMin, fStiffnessMax]"),
        (
            {"fTraverseDirX": 0.0, "fTraverseDirZ": 1.0},
            "TRAVERSE",
            "must not lie along the surface normal",
        ),
        ({"fDelta": 0.01}, "MODULATION", "fDelta (the contact velocity) must be < 0"),
        ({"fWorkspaceMinY": 1.0}, "WORKSPACE", "fWorkspaceMinY must be below fWorkspaceMaxY"),
    ],
)
def test_messages(changes: dict[str, float], reason: str, words: str) -> None:
    errors = check_block(DEFAULTS.with_values(changes)).errors
    assert errors[0].reason == reason
    assert words in errors[0].message


def test_undeclared_strategy_number() -> None:
    block = ParamBlock.from_plc(TABLE, {**DEFAULTS.to_plc(), "eStrategy": 7})
    result = check_block(block)
    assert result.first_reject == "STRATEGY"
    assert "eStrategy must be one of IMPEDANCE_ONLY" in result.errors[0].message


def test_reasons_are_declared_plc_names() -> None:
    declared = set(TABLE.enum("E_ParamReject").values)
    assert not PRECHECK_REASONS & declared  # the pre-check's own names never look like the PLC's
    block = DEFAULTS.with_values({f: 0.0 for f in ("fMassD", "fKv", "fOmega", "fTauHat")})
    block = block.with_values({"fKv": -1.0})
    assert {e.reason for e in check_block(block).errors} <= declared


def test_stability_runs_only_on_a_block_the_plc_would_take() -> None:
    plant = LoopPlant(0.06, (19163.0, 19163.0))
    e2b = load_preset("e2b", TABLE).block
    result = check_block(e2b, plant)
    assert result.ok and result.first_reject == "NONE"
    assert [w.reason for w in result.warnings] == ["DAMPING"]
    unstable = e2b.with_values({"fStiffnessContact": 300.0})
    result = check_block(unstable, plant)
    assert [e.reason for e in result.errors] == ["STABILITY"]
    assert result.first_reject == "NONE"  # the PLC itself would take it
    broken = unstable.with_values({"fMassD": 0.0})
    assert [e.reason for e in check_block(broken, plant).errors] == ["IMPEDANCE"]


def test_the_plcs_verdict_in_words() -> None:
    bad = DEFAULTS.with_values({"fForceDesired": 90.0})
    assert describe_reject("FORCE", bad) == (
        "FORCE: fForceDesired must be below fForceLimit; "
        "got fForceDesired = 90 N, fForceLimit = 80 N"
    )
    # without the block (or when the client does not see it): the reason's declaration
    assert describe_reject("FORCE") == "FORCE: 0 < fForceDesired < fForceLimit"
    assert describe_reject("WRONG_STATE", bad) == (
        "WRONG_STATE: commit only in IDLE, ARMED or FAULT (never during a pass)"
    )
    assert describe_reject("NONE") == "applied"
    assert "not a reason" in describe_reject("BOGUS", meanings={})


def test_a_nan_read_from_the_plc_is_shown_and_flagged() -> None:
    block = ParamBlock.from_plc(TABLE, {**DEFAULTS.to_plc(), "fForceDesired": float("nan")})
    assert block["fForceDesired"] != block["fForceDesired"]
    result = check_block(block)
    assert result.first_reject == "FORCE"
    assert "got fForceDesired = nan N" in result.errors[0].message
