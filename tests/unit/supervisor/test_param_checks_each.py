"""cellctl.param_checks, check by check: what each violation reports, and where each bound lies.

Every condition of ``FB_ParamManager.Validate`` (plc/README.md, "Parameter reject reasons") is
broken alone, just past its bound, and the test compares the whole report: the reason (the
``E_ParamReject`` member the README names for that field), the fields named, the message
(written out here, with the value and the unit of the field as the README's parameter table
gives them) and the figures. A value exactly at a bound the README allows must pass.
"""

from __future__ import annotations

from dataclasses import replace
from typing import Any

import pytest

from cellctl.declarations import load_declarations
from cellctl.param_checks import (
    CheckResult,
    ParamIssue,
    check_block,
    describe_reject,
    range_issues,
)
from cellctl.params import ParamBlock
from drivers.plc_types import PlcTypeTable

TABLE = load_declarations()
DEFAULTS = ParamBlock.defaults(TABLE)
Expected = tuple[str, tuple[str, ...], str]

# (changes to the defaults, every issue expected: reason, fields, message)
VIOLATIONS: list[tuple[dict[str, Any], list[Expected]]] = [
    ({"fMassD": 0.0}, [("IMPEDANCE", ("fMassD",),
        "IMPEDANCE: fMassD (M_d) must be > 0; got fMassD = 0 N*s^3/m")]),
    ({"fDampingD": -1.0}, [("IMPEDANCE", ("fDampingD",),
        "IMPEDANCE: fDampingD must be >= 0; got fDampingD = -1 N*s^2/m")]),
    ({"fStiffnessFree": 0.0}, [("IMPEDANCE", ("fStiffnessFree",),
        "IMPEDANCE: fStiffnessFree (K_e) must be > 0; got fStiffnessFree = 0 N*s/m")]),
    ({"fStiffnessContact": 0.0}, [("IMPEDANCE", ("fStiffnessContact",),
        "IMPEDANCE: fStiffnessContact (K_e) must be > 0; got fStiffnessContact = 0 N*s/m")]),
    ({"fKv": -1.0}, [("POSITION_CONTROL", ("fKv",),
        "POSITION_CONTROL: fKv must be >= 0; got fKv = -1 1/s")]),
    ({"fKp": -1.0}, [("POSITION_CONTROL", ("fKp",),
        "POSITION_CONTROL: fKp must be >= 0; got fKp = -1 1/s^2")]),
    ({"fApproachDepth": -0.01}, [("POSITION_CONTROL", ("fApproachDepth",),
        "POSITION_CONTROL: fApproachDepth must be >= 0; got fApproachDepth = -0.01 m")]),
    ({"fForceLimit": 0.0}, [
        ("SAFETY_LIMITS", ("fForceLimit",),
         "SAFETY_LIMITS: fForceLimit must be > 0; got fForceLimit = 0 N"),
        ("FORCE", ("fForceDesired", "fForceLimit"),
         "FORCE: fForceDesired must be below fForceLimit; "
         "got fForceDesired = 10 N, fForceLimit = 0 N"),
        ("CONTACT", ("fContactThreshold", "fForceLimit"),
         "CONTACT: fContactThreshold must be below fForceLimit; "
         "got fContactThreshold = 3 N, fForceLimit = 0 N"),
    ]),
    ({"fVelocityLimit": 0.0}, [
        ("SAFETY_LIMITS", ("fVelocityLimit",),
         "SAFETY_LIMITS: fVelocityLimit must be > 0; got fVelocityLimit = 0 m/s"),
        ("MOTION_LIMITS", ("fVelocityMax", "fVelocityLimit"),
         "MOTION_LIMITS: fVelocityMax must not exceed fVelocityLimit; "
         "got fVelocityMax = 0.3 m/s, fVelocityLimit = 0 m/s"),
        ("RETRACT", ("fRetractSpeed", "fVelocityLimit"),
         "RETRACT: fRetractSpeed must be > 0 and not exceed fVelocityLimit; "
         "got fRetractSpeed = 0.05 m/s, fVelocityLimit = 0 m/s"),
    ]),
    ({"fSearchDepth": 0.0}, [("SAFETY_LIMITS", ("fSearchDepth",),
        "SAFETY_LIMITS: fSearchDepth must be > 0; got fSearchDepth = 0 m")]),
    ({"fDriveEnableTimeout": 0.0}, [("SAFETY_LIMITS", ("fDriveEnableTimeout",),
        "SAFETY_LIMITS: fDriveEnableTimeout must be > 0; got fDriveEnableTimeout = 0 s")]),
    ({"fForceDesired": 0.0}, [("FORCE", ("fForceDesired",),
        "FORCE: fForceDesired (F_d) must be > 0; got fForceDesired = 0 N")]),
    ({"fForceDesired": 80.0}, [("FORCE", ("fForceDesired", "fForceLimit"),
        "FORCE: fForceDesired must be below fForceLimit; "
        "got fForceDesired = 80 N, fForceLimit = 80 N")]),
    ({"fReleaseForce": 0.0}, [("CONTACT", ("fReleaseForce",),
        "CONTACT: fReleaseForce must be > 0; got fReleaseForce = 0 N")]),
    ({"fReleaseForce": 3.0}, [("CONTACT", ("fReleaseForce", "fContactThreshold"),
        "CONTACT: fReleaseForce must be below fContactThreshold (the hysteresis); "
        "got fReleaseForce = 3 N, fContactThreshold = 3 N")]),
    ({"fContactThreshold": 80.0}, [("CONTACT", ("fContactThreshold", "fForceLimit"),
        "CONTACT: fContactThreshold must be below fForceLimit; "
        "got fContactThreshold = 80 N, fForceLimit = 80 N")]),
    ({"fReleaseTime": -0.01}, [("CONTACT", ("fReleaseTime",),
        "CONTACT: fReleaseTime must be >= 0; got fReleaseTime = -0.01 s")]),
    ({"fContactArmDistance": -0.01}, [("CONTACT", ("fContactArmDistance",),
        "CONTACT: fContactArmDistance must be >= 0; got fContactArmDistance = -0.01 m")]),
    ({"fSettleTime": -0.01}, [("CONTACT", ("fSettleTime",),
        "CONTACT: fSettleTime must be >= 0; got fSettleTime = -0.01 s")]),
    ({"fSettleBand": 0.0}, [("CONTACT", ("fSettleBand",),
        "CONTACT: fSettleBand must be > 0; got fSettleBand = 0 N")]),
    ({"fFilterCutoff": 0.0}, [("FILTER", ("fFilterCutoff",),
        "FILTER: fFilterCutoff must be > 0 and < 500 Hz (half the cycle rate); "
        "got fFilterCutoff = 0 Hz")]),
    ({"fFilterCutoff": 500.0}, [("FILTER", ("fFilterCutoff",),
        "FILTER: fFilterCutoff must be > 0 and < 500 Hz (half the cycle rate); "
        "got fFilterCutoff = 500 Hz")]),
    ({"fRho": -0.001}, [("MODULATION", ("fRho",),
        "MODULATION: fRho (rho) must be >= 0; got fRho = -0.001 m")]),
    ({"fOmega": 0.0}, [("MODULATION", ("fOmega",),
        "MODULATION: fOmega must be > 0; got fOmega = 0 1/s")]),
    ({"fEpsilon": 0.0}, [("MODULATION", ("fEpsilon",),
        "MODULATION: fEpsilon must be > 0; got fEpsilon = 0 m")]),
    ({"fNu": 0.0}, [("MODULATION", ("fNu",),
        "MODULATION: fNu must be > 0; got fNu = 0 m/s")]),
    ({"fDelta": 0.0}, [("MODULATION", ("fDelta",),
        "MODULATION: fDelta (the contact velocity) must be < 0: towards the surface; "
        "got fDelta = 0 m/s")]),
    ({"fVelocityMax": 0.0}, [
        ("MOTION_LIMITS", ("fVelocityMax",),
         "MOTION_LIMITS: fVelocityMax must be > 0; got fVelocityMax = 0 m/s"),
        ("TRAVERSE", ("fTraverseFeed", "fVelocityMax"),
         "TRAVERSE: fTraverseFeed must be > 0 and not exceed fVelocityMax; "
         "got fTraverseFeed = 0.02 m/s, fVelocityMax = 0 m/s"),
    ]),
    ({"fVelocityMax": 0.6}, [("MOTION_LIMITS", ("fVelocityMax", "fVelocityLimit"),
        "MOTION_LIMITS: fVelocityMax must not exceed fVelocityLimit; "
        "got fVelocityMax = 0.6 m/s, fVelocityLimit = 0.5 m/s")]),
    ({"fAccelMax": 0.0}, [("MOTION_LIMITS", ("fAccelMax",),
        "MOTION_LIMITS: fAccelMax must be > 0; got fAccelMax = 0 m/s^2")]),
    *[
        ({f"fWorkspaceMin{ax}": 0.35, f"fSurfacePoint{ax}": 0.35}, [
            ("WORKSPACE", (f"fWorkspaceMin{ax}", f"fWorkspaceMax{ax}"),
             f"WORKSPACE: fWorkspaceMin{ax} must be below fWorkspaceMax{ax}; "
             f"got fWorkspaceMin{ax} = 0.35 m, fWorkspaceMax{ax} = 0.35 m"),
        ])
        for ax in "XYZ"
    ],
    ({"fSurfaceNormalX": 0.3, "fSurfaceNormalY": 0.4, "fSurfaceNormalZ": 0.5}, [
        ("SURFACE", ("fSurfaceNormalX", "fSurfaceNormalY", "fSurfaceNormalZ"),
         "SURFACE: the surface normal must be a unit vector within 1 % (its length is "
         "0.707107); got fSurfaceNormalX = 0.3, fSurfaceNormalY = 0.4, fSurfaceNormalZ = 0.5"),
    ]),
    ({"fSurfaceNormalZ": 1.0101}, [
        ("SURFACE", ("fSurfaceNormalX", "fSurfaceNormalY", "fSurfaceNormalZ"),
         "SURFACE: the surface normal must be a unit vector within 1 % (its length is "
         "1.0101); got fSurfaceNormalX = 0, fSurfaceNormalY = 0, fSurfaceNormalZ = 1.0101"),
    ]),
    # a zero normal: rejected for its length, never divided by (no traverse finding follows)
    ({"fSurfaceNormalZ": 0.0}, [
        ("SURFACE", ("fSurfaceNormalX", "fSurfaceNormalY", "fSurfaceNormalZ"),
         "SURFACE: the surface normal must be a unit vector within 1 % (its length is "
         "0); got fSurfaceNormalX = 0, fSurfaceNormalY = 0, fSurfaceNormalZ = 0"),
    ]),
    ({"fGuardOffset": -0.001}, [("SURFACE", ("fGuardOffset",),
        "SURFACE: fGuardOffset must be >= 0; got fGuardOffset = -0.001 m")]),
    ({"fSurfacePointX": 0.36}, [("SURFACE", ("fSurfacePointX", "fWorkspaceMinX", "fWorkspaceMaxX"),
        "SURFACE: fSurfacePointX must lie inside the workspace [fWorkspaceMinX, fWorkspaceMaxX]; "
        "got fSurfacePointX = 0.36 m, fWorkspaceMinX = -0.35 m, fWorkspaceMaxX = 0.35 m")]),
    ({"fSurfacePointY": -0.36}, [("SURFACE", ("fSurfacePointY", "fWorkspaceMinY", "fWorkspaceMaxY"),
        "SURFACE: fSurfacePointY must lie inside the workspace [fWorkspaceMinY, fWorkspaceMaxY]; "
        "got fSurfacePointY = -0.36 m, fWorkspaceMinY = -0.35 m, fWorkspaceMaxY = 0.35 m")]),
    ({"fSurfacePointZ": -0.046}, [("SURFACE",
        ("fSurfacePointZ", "fWorkspaceMinZ", "fWorkspaceMaxZ"),
        "SURFACE: fSurfacePointZ must lie inside the workspace [fWorkspaceMinZ, fWorkspaceMaxZ]; "
        "got fSurfacePointZ = -0.046 m, fWorkspaceMinZ = -0.045 m, fWorkspaceMaxZ = 0.35 m")]),
    ({"fTauHat": 0.0}, [("ADMITTANCE", ("fTauHat",),
        "ADMITTANCE: fTauHat must be > 0; got fTauHat = 0 s")]),
    ({"fTm": 0.0009}, [("ADMITTANCE", ("fTm",),
        "ADMITTANCE: fTm must be at least one cycle (0.001 s); got fTm = 0.0009 s")]),
    ({"fLagFeedforward": -0.1}, [("ADMITTANCE", ("fLagFeedforward",),
        "ADMITTANCE: fLagFeedforward must be within 0..1; got fLagFeedforward = -0.1")]),
    ({"fLagFeedforward": 1.1}, [("ADMITTANCE", ("fLagFeedforward",),
        "ADMITTANCE: fLagFeedforward must be within 0..1; got fLagFeedforward = 1.1")]),
    ({"fRlsForgetting": 0.5}, [("ESTIMATOR", ("fRlsForgetting",),
        "ESTIMATOR: fRlsForgetting must be > 0.5 and <= 1; got fRlsForgetting = 0.5")]),
    ({"fRlsForgetting": 1.01}, [("ESTIMATOR", ("fRlsForgetting",),
        "ESTIMATOR: fRlsForgetting must be > 0.5 and <= 1; got fRlsForgetting = 1.01")]),
    ({"fRlsMinStep": 0.0}, [("ESTIMATOR", ("fRlsMinStep",),
        "ESTIMATOR: fRlsMinStep must be > 0; got fRlsMinStep = 0 m")]),
    ({"fSecantLowForce": 0.0}, [("ESTIMATOR", ("fSecantLowForce",),
        "ESTIMATOR: fSecantLowForce must be > 0; got fSecantLowForce = 0 N")]),
    ({"fSecantLowForce": 3.0}, [("ESTIMATOR", ("fSecantLowForce", "fContactThreshold"),
        "ESTIMATOR: fSecantLowForce must be below fContactThreshold; "
        "got fSecantLowForce = 3 N, fContactThreshold = 3 N")]),
    ({"fStiffnessMin": 0.0}, [("ESTIMATOR", ("fStiffnessMin",),
        "ESTIMATOR: fStiffnessMin must be > 0; got fStiffnessMin = 0 N/m")]),
    ({"fStiffnessInit": 499.0}, [("ESTIMATOR", ("fStiffnessMin", "fStiffnessInit", "fStiffnessMax"),
        "ESTIMATOR: fStiffnessInit must lie within [fStiffnessMin, fStiffnessMax]; "
        "got fStiffnessMin = 500 N/m, fStiffnessInit = 499 N/m, fStiffnessMax = 50000 N/m")]),
    ({"fStiffnessInit": 50001.0}, [("ESTIMATOR",
        ("fStiffnessMin", "fStiffnessInit", "fStiffnessMax"),
        "ESTIMATOR: fStiffnessInit must lie within [fStiffnessMin, fStiffnessMax]; "
        "got fStiffnessMin = 500 N/m, fStiffnessInit = 50001 N/m, fStiffnessMax = 50000 N/m")]),
    ({"fHeartbeatTimeout": 0.0}, [("HEARTBEAT", ("fHeartbeatTimeout",),
        "HEARTBEAT: fHeartbeatTimeout must be > 0; got fHeartbeatTimeout = 0 s")]),
    ({"fRetractHeight": 0.0}, [("RETRACT", ("fRetractHeight",),
        "RETRACT: fRetractHeight must be > 0; got fRetractHeight = 0 m")]),
    ({"fRetractSpeed": 0.0}, [("RETRACT", ("fRetractSpeed", "fVelocityLimit"),
        "RETRACT: fRetractSpeed must be > 0 and not exceed fVelocityLimit; "
        "got fRetractSpeed = 0 m/s, fVelocityLimit = 0.5 m/s")]),
    ({"fRetractSpeed": 0.51}, [("RETRACT", ("fRetractSpeed", "fVelocityLimit"),
        "RETRACT: fRetractSpeed must be > 0 and not exceed fVelocityLimit; "
        "got fRetractSpeed = 0.51 m/s, fVelocityLimit = 0.5 m/s")]),
    ({"fTraverseLength": -0.01}, [("TRAVERSE", ("fTraverseLength",),
        "TRAVERSE: fTraverseLength must be >= 0; got fTraverseLength = -0.01 m")]),
    ({"fTraverseFeed": 0.0}, [("TRAVERSE", ("fTraverseFeed", "fVelocityMax"),
        "TRAVERSE: fTraverseFeed must be > 0 and not exceed fVelocityMax; "
        "got fTraverseFeed = 0 m/s, fVelocityMax = 0.3 m/s")]),
    ({"fTraverseFeed": 0.31}, [("TRAVERSE", ("fTraverseFeed", "fVelocityMax"),
        "TRAVERSE: fTraverseFeed must be > 0 and not exceed fVelocityMax; "
        "got fTraverseFeed = 0.31 m/s, fVelocityMax = 0.3 m/s")]),
    # 0.09 of the direction in the surface plane: 0.8 % of its square, less than the 1 % allowed
    ({"fTraverseDirX": 0.09, "fTraverseDirZ": 1.0}, [
        ("TRAVERSE", ("fTraverseDirX", "fTraverseDirY", "fTraverseDirZ"),
         "TRAVERSE: the traverse direction must not lie along the surface normal (more than "
         "10 % of it in the surface plane), unless fTraverseLength is 0; "
         "got fTraverseDirX = 0.09, fTraverseDirY = 0, fTraverseDirZ = 1"),
    ]),
    # exactly 10 % of it in the plane, as LREAL computes it: not more, so refused
    ({"fTraverseDirX": 1.0, "fTraverseDirZ": 9.9498743710662}, [
        ("TRAVERSE", ("fTraverseDirX", "fTraverseDirY", "fTraverseDirZ"),
         "TRAVERSE: the traverse direction must not lie along the surface normal (more than "
         "10 % of it in the surface plane), unless fTraverseLength is 0; "
         "got fTraverseDirX = 1, fTraverseDirY = 0, fTraverseDirZ = 9.949874371"),
    ]),
    # the share is of the direction's own length, whatever that length is
    ({"fTraverseDirX": 0.5, "fTraverseDirZ": 10.0}, [
        ("TRAVERSE", ("fTraverseDirX", "fTraverseDirY", "fTraverseDirZ"),
         "TRAVERSE: the traverse direction must not lie along the surface normal (more than "
         "10 % of it in the surface plane), unless fTraverseLength is 0; "
         "got fTraverseDirX = 0.5, fTraverseDirY = 0, fTraverseDirZ = 10"),
    ]),
    ({"fIncrementsPerMetre": 0.0}, [("SCALING", ("fIncrementsPerMetre",),
        "SCALING: fIncrementsPerMetre must be > 0; got fIncrementsPerMetre = 0 increments/m")]),
    ({"fCountsPerNewton": 0.0}, [("SCALING", ("fCountsPerNewton",),
        "SCALING: fCountsPerNewton must be > 0; got fCountsPerNewton = 0 counts/N")]),
    ({"fCountsPerNewtonMetre": 0.0}, [("SCALING", ("fCountsPerNewtonMetre",),
        "SCALING: fCountsPerNewtonMetre must be > 0; got fCountsPerNewtonMetre = 0 counts/(N*m)")]),
    ({"fToolMass": -0.1}, [("SCALING", ("fToolMass",),
        "SCALING: fToolMass must be >= 0; got fToolMass = -0.1 kg")]),
    ({"nSensorStaleCycles": 0}, [("SENSOR", ("nSensorStaleCycles",),
        "SENSOR: nSensorStaleCycles must be >= 1; got nSensorStaleCycles = 0 cycles")]),
    ({"nTareSamples": 0}, [("SENSOR", ("nTareSamples",),
        "SENSOR: nTareSamples must be >= 1; got nTareSamples = 0 samples")]),
]  # fmt: skip

# Values exactly at a bound the README allows (or just inside an open one): no finding.
AT_THE_BOUNDS: list[dict[str, Any]] = [
    {"fDampingD": 0.0}, {"fKv": 0.0}, {"fKp": 0.0}, {"fApproachDepth": 0.0},
    {"fForceDesired": 79.99}, {"fReleaseForce": 2.99}, {"fContactThreshold": 79.99},
    {"fReleaseTime": 0.0}, {"fContactArmDistance": 0.0}, {"fSettleTime": 0.0},
    {"fFilterCutoff": 499.9}, {"fFilterCutoff": 0.01}, {"fRho": 0.0},
    {"fVelocityMax": 0.5, "fVelocityLimit": 0.5},
    {"fSurfaceNormalZ": 1.0099}, {"fSurfaceNormalZ": 0.9901}, {"fGuardOffset": 0.0},
    {"fSurfacePointX": -0.35, "fSurfacePointY": 0.35, "fSurfacePointZ": -0.045},
    {"fSurfacePointX": 0.35, "fSurfacePointY": -0.35, "fSurfacePointZ": 0.35},
    {"fTm": 0.001}, {"fLagFeedforward": 0.0}, {"fLagFeedforward": 1.0},
    {"fRlsForgetting": 1.0}, {"fRlsForgetting": 0.5001}, {"fSecantLowForce": 2.99},
    {"fStiffnessInit": 500.0}, {"fStiffnessInit": 50000.0},
    {"fRetractSpeed": 0.5}, {"fTraverseFeed": 0.3}, {"fTraverseLength": 0.0},
    # a direction along the normal is allowed when there is no traverse
    {"fTraverseLength": 0.0, "fTraverseDirX": 0.0, "fTraverseDirZ": 1.0},
    # 0.11 of it in the surface plane: 1.2 % of its square
    {"fTraverseDirX": 0.11, "fTraverseDirZ": 1.0},
    {"fTraverseDirX": 2.0, "fTraverseDirZ": 10.0},  # 2 of its 10.2 in the plane
    # the projection onto a normal of length 1.0099 divides by that length
    {"fSurfaceNormalZ": 1.0099, "fTraverseDirX": 0.15, "fTraverseDirZ": 1.0},
    {"fToolMass": 0.0}, {"nSensorStaleCycles": 1}, {"nTareSamples": 1},
    # any positive value where the bound is "> 0", however small
    *({name: 0.5} for name in ("fMassD", "fStiffnessFree", "fStiffnessContact", "fForceDesired",
                               "fReleaseForce", "fSettleBand", "fOmega", "fAccelMax", "fTauHat",
                               "fSecantLowForce", "fHeartbeatTimeout", "fIncrementsPerMetre",
                               "fCountsPerNewton", "fCountsPerNewtonMetre")),
    {"fRlsMinStep": 1e-9, "fEpsilon": 1e-9, "fNu": 1e-9, "fSearchDepth": 1e-9,
     "fDriveEnableTimeout": 1e-9, "fRetractHeight": 1e-9, "fRetractSpeed": 1e-9,
     "fTraverseFeed": 1e-9, "fDelta": -1e-9},
    {"fForceLimit": 3.5, "fForceDesired": 3.25, "fStiffnessMin": 0.5, "fStiffnessInit": 0.5,
     "fVelocityLimit": 0.05, "fVelocityMax": 0.05},
]  # fmt: skip


def _block(changes: dict[str, Any]) -> ParamBlock:
    return DEFAULTS.with_values(changes)


@pytest.mark.parametrize(("changes", "expected"), VIOLATIONS, ids=lambda v: str(v)[:48])
def test_each_violation_reports_its_reason_fields_and_message(
    changes: dict[str, Any], expected: list[Expected]
) -> None:
    block = _block(changes)
    found = list(range_issues(block))
    assert [(i.reason, i.fields, i.message) for i in found] == expected
    for issue in found:
        assert issue.severity == "error"
        assert issue.figures == {n: float(block[n]) for n in issue.fields}  # type: ignore[arg-type]
    result = check_block(block)
    assert not result.ok
    assert result.errors == tuple(found)
    assert result.warnings == ()
    assert result.first_reject == expected[0][0]


@pytest.mark.parametrize("changes", AT_THE_BOUNDS, ids=lambda v: str(v)[:48])
def test_a_value_at_an_allowed_bound_passes(changes: dict[str, Any]) -> None:
    result = check_block(_block(changes))
    assert list(range_issues(_block(changes))) == []
    assert result.ok and result.first_reject == "NONE"


def test_a_tilted_surface_judges_the_traverse_in_its_own_plane() -> None:
    """q1 = (0, 0.6, 0.8): a direction along it is refused, one in its plane is not, whatever
    its components; the check projects onto q1 with every component of both vectors."""
    tilted = {"fSurfaceNormalX": 0.0, "fSurfaceNormalY": 0.6, "fSurfaceNormalZ": 0.8}
    for direction in [(0.0, 0.8, -0.6), (1.0, 0.0, 0.0), (0.6, 0.64, -0.48), (0.0, 0.0, 1.0)]:
        dx, dy, dz = direction
        changes = {**tilted, "fTraverseDirX": dx, "fTraverseDirY": dy, "fTraverseDirZ": dz}
        assert list(range_issues(_block(changes))) == [], direction
    for direction in [(0.0, 0.6, 0.8), (0.0, -1.2, -1.6), (0.05, 0.6, 0.8)]:
        dx, dy, dz = direction
        changes = {**tilted, "fTraverseDirX": dx, "fTraverseDirY": dy, "fTraverseDirZ": dz}
        assert [i.reason for i in range_issues(_block(changes))] == ["TRAVERSE"], direction
    # the normal's length is taken from all three of its components
    skew = {"fSurfaceNormalX": 0.48, "fSurfaceNormalY": 0.6, "fSurfaceNormalZ": 0.64}
    assert list(range_issues(_block(skew))) == []


def test_an_undeclared_strategy_number_is_reported_with_the_declared_names() -> None:
    block = ParamBlock.from_plc(TABLE, {**DEFAULTS.to_plc(), "eStrategy": 7})
    found = list(range_issues(block))
    assert [(i.reason, i.fields, i.message, i.figures) for i in found] == [
        (
            "STRATEGY",
            ("eStrategy",),
            "STRATEGY: eStrategy must be one of IMPEDANCE_ONLY, MODULATED_APPROACH, "
            "MODULATED_THROUGHOUT, GUARDED; got eStrategy = 7",
            {"eStrategy": 7.0},
        )
    ]


def test_the_first_reject_skips_the_precheck_findings() -> None:
    def issue(reason: str) -> ParamIssue:
        return ParamIssue("error", reason, (), reason)

    assert CheckResult((issue("STABILITY"), issue("FORCE")), ()).first_reject == "FORCE"
    assert CheckResult((issue("DAMPING"), issue("SETTLING")), ()).first_reject == "NONE"
    assert CheckResult((), (issue("DAMPING"),)).ok
    assert not CheckResult((issue("SETTLING"),), ()).ok
    assert CheckResult((), ()).first_reject == "NONE"


def test_an_undeclared_strategy_name_is_reported_without_a_figure() -> None:
    values = {name: DEFAULTS[name] for name in DEFAULTS}
    block = ParamBlock(TABLE, {**values, "eStrategy": "BOGUS"})
    found = list(range_issues(block))
    assert [(i.reason, i.fields, i.message, i.figures) for i in found] == [
        (
            "STRATEGY",
            ("eStrategy",),
            "STRATEGY: eStrategy must be one of IMPEDANCE_ONLY, MODULATED_APPROACH, "
            "MODULATED_THROUGHOUT, GUARDED; got eStrategy = BOGUS",
            {},
        )
    ]


def test_the_verdict_in_words_joins_every_finding_of_its_reason() -> None:
    bad = DEFAULTS.with_values({"fMassD": 0.0, "fDampingD": -1.0, "fKv": -1.0})
    assert describe_reject("IMPEDANCE", bad) == (
        "IMPEDANCE: fMassD (M_d) must be > 0; got fMassD = 0 N*s^3/m; "
        "IMPEDANCE: fDampingD must be >= 0; got fDampingD = -1 N*s^2/m"
    )


def test_the_verdict_in_words_takes_the_meaning_from_the_blocks_own_declarations() -> None:
    """A block read from a target carries that target's E_ParamReject and its comments; a
    table without the enum (an older upload) falls back to the plc/ declarations."""
    own = replace(TABLE.enum("E_ParamReject"), comments={"FORCE": "the target's own words"})
    theirs = PlcTypeTable(enums={**TABLE.enums, "E_ParamReject": own}, structs=TABLE.structs)
    values = {name: DEFAULTS[name] for name in DEFAULTS}
    assert describe_reject("FORCE", ParamBlock(theirs, values)) == "FORCE: the target's own words"
    without = {k: v for k, v in TABLE.enums.items() if k != "E_ParamReject"}
    older = ParamBlock(PlcTypeTable(enums=without, structs=TABLE.structs), values)
    assert describe_reject("FORCE", older) == "FORCE: 0 < fForceDesired < fForceLimit"
    assert describe_reject("BOGUS", meanings={}) == ("BOGUS: not a reason the PLC program declares")
    assert describe_reject("FORCE", meanings={"FORCE": ""}) == (
        "FORCE: not a reason the PLC program declares"
    )
