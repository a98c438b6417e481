"""cellctl.params: the typed block, NAME=VALUE assignments, diff and table."""

from __future__ import annotations

import math

import pytest

from cellctl.declarations import load_declarations
from cellctl.params import (
    ParamBlock,
    ParamError,
    diff_blocks,
    format_diff,
    parse_assignments,
)

TABLE = load_declarations()
DEFAULTS = ParamBlock.defaults(TABLE)


def test_defaults_are_the_declared_initial_values() -> None:
    assert DEFAULTS["eStrategy"] == "GUARDED"
    assert DEFAULTS["fForceDesired"] == 10.0 and isinstance(DEFAULTS["fForceDesired"], float)
    assert DEFAULTS["nTareSamples"] == 100 and isinstance(DEFAULTS["nTareSamples"], int)
    assert list(DEFAULTS) == [m.name for m in TABLE.struct("ST_Params").members]
    assert len(DEFAULTS) == len(TABLE.struct("ST_Params").members)


def test_to_plc_and_back() -> None:
    raw = DEFAULTS.to_plc()
    assert raw["eStrategy"] == TABLE.enum("E_Strategy").value_of("GUARDED")
    again = ParamBlock.from_plc(TABLE, raw)
    assert dict(again) == dict(DEFAULTS)
    odd = ParamBlock.from_plc(TABLE, {**raw, "eStrategy": 9})
    assert odd["eStrategy"] == 9  # an undeclared number read from a PLC stays visible
    with pytest.raises(ParamError, match="lacks fMassD"):
        ParamBlock.from_plc(TABLE, {k: v for k, v in raw.items() if k != "fMassD"})


def test_with_values_checks_names_and_types() -> None:
    b = DEFAULTS.with_values({"fForceDesired": 12, "eStrategy": "IMPEDANCE_ONLY"})
    assert b["fForceDesired"] == 12.0 and isinstance(b["fForceDesired"], float)
    assert DEFAULTS["fForceDesired"] == 10.0  # blocks are values: the original is unchanged
    with pytest.raises(
        ParamError, match=r"has no field 'fForceDesird' \(did you mean 'fForceDesired'"
    ):
        DEFAULTS.with_values({"fForceDesird": 1.0})
    with pytest.raises(ParamError, match=r"did you mean 'fForceDesired'"):
        DEFAULTS.with_values({"fforcedesired": 1.0})
    with pytest.raises(ParamError, match="must be a finite number"):
        DEFAULTS.with_values({"fForceDesired": math.inf})
    with pytest.raises(ParamError, match=r"must be a whole number 0\.\.4294967295 \(UDINT\)"):
        DEFAULTS.with_values({"nTareSamples": 1 << 32})
    with pytest.raises(ParamError, match="must be a number"):
        DEFAULTS.with_values({"fForceDesired": False})


def test_assignments_typed_by_the_declarations() -> None:
    got = parse_assignments(
        ["fForceDesired=12.5", "eStrategy=MODULATED_APPROACH", "nTareSamples = 50", "fDelta=-2e-2"],
        DEFAULTS,
    )
    assert got == {"fForceDesired": 12.5, "eStrategy": "MODULATED_APPROACH",
                   "nTareSamples": 50, "fDelta": -0.02}  # fmt: skip
    assert isinstance(got["nTareSamples"], int)


@pytest.mark.parametrize(
    ("text", "value"),
    [
        ("fForceDesired=12N", 12.0),
        ("fForceDesired=12 N", 12.0),
        ("fDelta=-0.02m/s", -0.02),
        ("fDelta=-0.02 m/s", -0.02),
        ("fMassD=2 N*s^3/m", 2.0),
        ("fFilterCutoff=100Hz", 100.0),
    ],
)
def test_the_declared_unit_is_accepted(text: str, value: float) -> None:
    name = text.split("=")[0]
    assert parse_assignments([text], DEFAULTS) == {name: value}


@pytest.mark.parametrize(
    ("text", "message"),
    [
        (
            "fForceDesired=12kN",
            r"unit 'kN' is not accepted; fForceDesired is in N \(write 12 or 12N\)",
        ),
        ("fDelta=-20mm/s", r"unit 'mm/s' is not accepted; fDelta is in m/s"),
        (
            "fSurfaceNormalZ=1m",
            r"unit 'm' is not accepted; fSurfaceNormalZ takes no unit \(write 1\)",
        ),
        ("eStrategy=GUARDEDX", r"E_Strategy has no member 'GUARDEDX' \(did you mean 'GUARDED'"),
        ("nTareSamples=1.5", "must be a whole number"),
        ("fForceDesired", r"write NAME=VALUE"),
        ("fForceDesired=", r"write NAME=VALUE"),
        ("=3", r"write NAME=VALUE"),
        ("fForceDesired=ten", r"'ten' is not a number"),
        ("fNope=1", r"ST_Params has no field 'fNope'"),
    ],
)
def test_bad_assignments(text: str, message: str) -> None:
    with pytest.raises(ParamError, match=message):
        parse_assignments([text], DEFAULTS)


def test_diff() -> None:
    new = DEFAULTS.with_values({"fForceDesired": 12.0, "eStrategy": "IMPEDANCE_ONLY"})
    changes = diff_blocks(DEFAULTS, new)
    assert [(c.name, c.old, c.new, c.unit) for c in changes] == [
        ("eStrategy", "GUARDED", "IMPEDANCE_ONLY", ""),
        ("fForceDesired", 10.0, 12.0, "N"),
    ]
    assert diff_blocks(new, new) == []
    text = format_diff(changes)
    assert "fForceDesired" in text and "12" in text and "GUARDED" in text
    assert format_diff([]) == "no differences"


def test_table_has_name_value_unit_comment() -> None:
    lines = DEFAULTS.table().splitlines()
    assert lines[0].split() == ["name", "value", "unit", "comment"]
    assert len(lines) == 1 + len(DEFAULTS)
    row = next(line for line in lines if line.startswith("fForceDesired "))
    assert row.split()[:3] == ["fForceDesired", "10", "N"]
    assert row.rstrip().endswith("desired contact force F_d")
    rows = DEFAULTS.rows()
    assert rows[0] == {"name": "eStrategy", "value": "GUARDED", "unit": "",
                       "comment": "control strategy of the pass"}  # fmt: skip
