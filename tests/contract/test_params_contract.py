"""cellctl.param_checks against the PLC's FB_ParamManager, through the soft PLC.

Each case writes a whole block to ``GVL_Ads.stParams``, a new ``nParamsCommit``, runs one cycle
and reads ``eParamsReject``; the client-side checks must name the same reason (their first
error) for the same block. The table walks every rule's boundary on both sides (the expected
reason is read off FB_ParamManager.Validate and E_ParamReject's comments); hypothesis then
compares the two on blocks with several fields moved at once, where the order of the checks
decides. Last, the stability pre-check's linear model against the PLC's own contact loop: the
paper's runs on the paper cell, the soft PLC with the reference plant.
"""

from __future__ import annotations

from typing import Any

import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from cellctl.declarations import load_declarations
from cellctl.param_checks import check_block
from cellctl.params import ParamBlock
from cellctl.presets import load_preset
from cellctl.stability import LoopPlant, contact_loop, stability_issues
from tests.conftest import PLC_PROJECT

TABLE = load_declarations()
DEFAULTS = ParamBlock.defaults(TABLE).to_plc()
_UDINT = 1 << 32
TINY = 1e-9
NAN = float("nan")

# (changes to the PLC's default block, the reason FB_ParamManager gives)
CASES: list[tuple[dict[str, Any], str]] = [
    ({}, "NONE"),
    ({"eStrategy": 4}, "STRATEGY"),
    ({"eStrategy": -1}, "STRATEGY"),
    ({"eStrategy": 0}, "NONE"),
    ({"fMassD": 0.0}, "IMPEDANCE"),
    ({"fMassD": TINY}, "NONE"),
    ({"fDampingD": -TINY}, "IMPEDANCE"),
    ({"fDampingD": 0.0}, "NONE"),
    ({"fStiffnessFree": 0.0}, "IMPEDANCE"),
    ({"fStiffnessFree": TINY}, "NONE"),
    ({"fStiffnessContact": 0.0}, "IMPEDANCE"),
    ({"fStiffnessContact": TINY}, "NONE"),
    ({"fKv": -TINY}, "POSITION_CONTROL"),
    ({"fKv": 0.0}, "NONE"),
    ({"fKp": -TINY}, "POSITION_CONTROL"),
    ({"fKp": 0.0}, "NONE"),
    ({"fApproachDepth": -TINY}, "POSITION_CONTROL"),
    ({"fApproachDepth": 0.0}, "NONE"),
    ({"fForceLimit": 0.0}, "SAFETY_LIMITS"),
    ({"fVelocityLimit": 0.0}, "SAFETY_LIMITS"),
    ({"fSearchDepth": 0.0}, "SAFETY_LIMITS"),
    ({"fSearchDepth": TINY}, "NONE"),
    ({"fDriveEnableTimeout": 0.0}, "SAFETY_LIMITS"),
    ({"fDriveEnableTimeout": TINY}, "NONE"),
    ({"fForceDesired": 0.0}, "FORCE"),
    ({"fForceDesired": TINY}, "NONE"),
    ({"fForceDesired": 80.0}, "FORCE"),
    ({"fForceDesired": 79.999}, "NONE"),
    ({"fReleaseForce": 0.0}, "CONTACT"),
    ({"fReleaseForce": 3.0}, "CONTACT"),
    ({"fReleaseForce": 2.999}, "NONE"),
    ({"fContactThreshold": 80.0, "fForceDesired": 10.0}, "CONTACT"),
    ({"fContactThreshold": 79.999}, "NONE"),
    ({"fReleaseTime": -TINY}, "CONTACT"),
    ({"fReleaseTime": 0.0}, "NONE"),
    ({"fContactArmDistance": -TINY}, "CONTACT"),
    ({"fContactArmDistance": 0.0}, "NONE"),
    ({"fSettleBand": 0.0}, "CONTACT"),
    ({"fSettleBand": TINY}, "NONE"),
    ({"fSettleTime": -TINY}, "CONTACT"),
    ({"fSettleTime": 0.0}, "NONE"),
    ({"fFilterCutoff": 0.0}, "FILTER"),
    ({"fFilterCutoff": 500.0}, "FILTER"),
    ({"fFilterCutoff": 499.999}, "NONE"),
    ({"fRho": -TINY}, "MODULATION"),
    ({"fRho": 0.0}, "NONE"),
    ({"fOmega": 0.0}, "MODULATION"),
    ({"fEpsilon": 0.0}, "MODULATION"),
    ({"fEpsilon": TINY}, "NONE"),
    ({"fDelta": 0.0}, "MODULATION"),
    ({"fDelta": -TINY}, "NONE"),
    ({"fNu": 0.0}, "MODULATION"),
    ({"fNu": TINY}, "NONE"),
    ({"fVelocityMax": 0.0}, "MOTION_LIMITS"),
    ({"fVelocityMax": 0.5}, "NONE"),
    ({"fVelocityMax": 0.5000001}, "MOTION_LIMITS"),
    ({"fAccelMax": 0.0}, "MOTION_LIMITS"),
    ({"fWorkspaceMinX": 0.35}, "WORKSPACE"),
    ({"fWorkspaceMinY": 0.35}, "WORKSPACE"),
    ({"fWorkspaceMaxZ": -0.045}, "WORKSPACE"),
    ({"fWorkspaceMaxZ": -0.0449, "fSurfacePointZ": -0.045}, "NONE"),
    ({"fSurfaceNormalZ": 1.0099}, "NONE"),
    ({"fSurfaceNormalZ": 1.0101}, "SURFACE"),
    ({"fSurfaceNormalZ": 0.9901}, "NONE"),
    ({"fSurfaceNormalZ": 0.9899}, "SURFACE"),
    ({"fSurfaceNormalZ": 0.0, "fSurfaceNormalX": 1.0, "fTraverseLength": 0.0}, "NONE"),
    ({"fGuardOffset": -TINY}, "SURFACE"),
    ({"fGuardOffset": 0.0}, "NONE"),
    ({"fSurfacePointZ": -0.045}, "NONE"),
    ({"fSurfacePointZ": -0.0451}, "SURFACE"),
    ({"fSurfacePointX": 0.35}, "NONE"),
    ({"fSurfacePointX": 0.3501}, "SURFACE"),
    ({"fSurfacePointY": -0.3501}, "SURFACE"),
    ({"fTauHat": 0.0}, "ADMITTANCE"),
    ({"fTauHat": TINY}, "NONE"),
    ({"fTm": 0.001}, "NONE"),
    ({"fTm": 0.000999}, "ADMITTANCE"),
    ({"fLagFeedforward": 1.0}, "NONE"),
    ({"fLagFeedforward": 1.0001}, "ADMITTANCE"),
    ({"fLagFeedforward": -TINY}, "ADMITTANCE"),
    ({"fLagFeedforward": 0.0}, "NONE"),
    ({"fRlsForgetting": 0.5}, "ESTIMATOR"),
    ({"fRlsForgetting": 0.5001}, "NONE"),
    ({"fRlsForgetting": 1.0}, "NONE"),
    ({"fRlsForgetting": 1.0001}, "ESTIMATOR"),
    ({"fRlsMinStep": 0.0}, "ESTIMATOR"),
    ({"fSecantLowForce": 0.0}, "ESTIMATOR"),
    ({"fSecantLowForce": 3.0}, "ESTIMATOR"),
    ({"fSecantLowForce": 2.999}, "NONE"),
    ({"fStiffnessMin": 0.0}, "ESTIMATOR"),
    ({"fStiffnessMin": 19163.0}, "NONE"),
    ({"fStiffnessMin": 19163.1}, "ESTIMATOR"),
    ({"fStiffnessMax": 19163.0}, "NONE"),
    ({"fStiffnessMax": 19162.9}, "ESTIMATOR"),
    ({"fHeartbeatTimeout": 0.0}, "HEARTBEAT"),
    ({"fHeartbeatTimeout": TINY}, "NONE"),
    ({"fRetractHeight": 0.0}, "RETRACT"),
    ({"fRetractSpeed": 0.0}, "RETRACT"),
    ({"fRetractSpeed": 0.5}, "NONE"),
    ({"fRetractSpeed": 0.5001}, "RETRACT"),
    ({"fTraverseLength": -TINY}, "TRAVERSE"),
    ({"fTraverseLength": 0.0}, "NONE"),
    ({"fTraverseFeed": 0.0}, "TRAVERSE"),
    ({"fTraverseFeed": 0.3}, "NONE"),
    ({"fTraverseFeed": 0.3001}, "TRAVERSE"),
    ({"fTraverseDirX": 0.0, "fTraverseDirZ": 1.0}, "TRAVERSE"),
    ({"fTraverseDirX": 0.0, "fTraverseDirZ": 1.0, "fTraverseLength": 0.0}, "NONE"),
    ({"fTraverseDirZ": 9.9}, "NONE"),  # tangential part just above 10 % of the direction
    ({"fTraverseDirZ": 9.96}, "TRAVERSE"),
    ({"fIncrementsPerMetre": 0.0}, "SCALING"),
    ({"fCountsPerNewton": 0.0}, "SCALING"),
    ({"fCountsPerNewtonMetre": 0.0}, "SCALING"),
    ({"fToolMass": -TINY}, "SCALING"),
    ({"fToolMass": 0.0}, "NONE"),
    ({"nSensorStaleCycles": 0}, "SENSOR"),
    ({"nSensorStaleCycles": 1}, "NONE"),
    ({"nTareSamples": 0}, "SENSOR"),
    ({"nTareSamples": 1}, "NONE"),
    # NaN fails every comparison, in ST as in Python
    ({"fForceDesired": NAN}, "FORCE"),
    ({"fSurfaceNormalX": NAN}, "SURFACE"),
    ({"fTraverseDirY": NAN}, "TRAVERSE"),
    ({"fTraverseDirY": NAN, "fTraverseLength": 0.0}, "NONE"),
    # several at once: the first check in the PLC's order wins
    ({"nTareSamples": 0, "fMassD": 0.0}, "IMPEDANCE"),
    ({"fForceDesired": 0.0, "fForceLimit": 0.0}, "SAFETY_LIMITS"),
    ({"fTraverseFeed": 0.0, "fTm": 0.0}, "ADMITTANCE"),
]


class Plc:
    """The soft PLC with the cell's program, committing blocks as a supervisor does."""

    def __init__(self) -> None:
        from fakes.softplc import load_project

        self.rt = load_project(PLC_PROJECT, tasks=["PlcTask"])
        self.rt.run(1)
        self.reject = TABLE.enum("E_ParamReject")

    def verdict(self, block: dict[str, Any]) -> str:
        self.rt.write("GVL_Ads.stParams", block)
        commit = (int(self.rt.read("GVL_Ads.nParamsCommit")) + 1) % _UDINT
        self.rt.write("GVL_Ads.nParamsCommit", commit)
        self.rt.run(1)
        assert self.rt.read("GVL_Ads.nParamsAck") == commit
        state = TABLE.enum("E_CellState").name_of(self.rt.read("GVL_Ads.stStatus.eState"))
        assert state in ("IDLE", "ARMED", "FAULT"), state  # commits are taken in these
        return self.reject.name_of(int(self.rt.read("GVL_Ads.eParamsReject")))


@pytest.fixture(scope="module")
def plc() -> Plc:
    return Plc()


def _python_verdict(raw: dict[str, Any]) -> str:
    return check_block(ParamBlock.from_plc(TABLE, raw)).first_reject


@pytest.mark.parametrize(("changes", "expected"), CASES, ids=[str(c[0]) for c in CASES])
def test_boundary(plc: Plc, changes: dict[str, Any], expected: str) -> None:
    raw = {**DEFAULTS, **changes}
    assert plc.verdict(raw) == expected, "FB_ParamManager changed: update the table"
    assert _python_verdict(raw) == expected


def test_every_reject_reason_of_validate_is_covered() -> None:
    covered = {reason for _, reason in CASES}
    declared = set(TABLE.enum("E_ParamReject").values) - {"WRONG_STATE"}
    assert declared <= covered, f"no case for {sorted(declared - covered)}"


_SPECIALS = [0.0, -TINY, TINY, -1.0, 0.5, 1.0, 1.0101, 3.0, 80.0, 499.999, 500.0, 1e6, NAN]
_FLOAT_FIELDS = [m.name for m in TABLE.struct("ST_Params").members if m.type_name == "LREAL"]
_mutation = st.one_of(
    st.tuples(st.sampled_from(_FLOAT_FIELDS), st.sampled_from(_SPECIALS)),
    st.tuples(st.sampled_from(_FLOAT_FIELDS), st.floats(-2.0, 2.0, allow_nan=False)),
    st.tuples(st.sampled_from(["nSensorStaleCycles", "nTareSamples"]), st.integers(0, 3)),
    st.tuples(st.just("eStrategy"), st.integers(-1, 5)),
)


@settings(
    max_examples=300, deadline=None, suppress_health_check=[HealthCheck.function_scoped_fixture]
)
@given(st.lists(_mutation, min_size=1, max_size=5))
def test_python_and_plc_agree(plc: Plc, mutations: list[tuple[str, Any]]) -> None:
    raw = dict(DEFAULTS)
    raw.update(dict(mutations))
    assert _python_verdict(raw) == plc.verdict(raw)


# ---- the stability pre-check against the PLC's contact loop -----------------------------------
PAPER_CELL = LoopPlant(0.060, (19163.0, 19163.0))  # config/plants/paper-cell.yaml


def _run_on_paper_cell(preset: str, seconds: float) -> tuple[Any, Any]:
    """The preset's pass on the paper cell: (time [s], normal force [N]) from the approach on."""
    import numpy as np

    from scripts.cell_driver import CellDriver, new_cell
    from scripts.cell_driver import load_preset as preset_values

    drv = CellDriver(new_cell("paper-cell"))
    drv.commit_params(preset_values(preset))
    drv.request("ARM")
    drv.wait_for(lambda: bool(drv.read("GVL_Ads.stStatus.bReady")), timeout_s=3.0, what="ready")
    drv.start_recording()
    drv.request("START_PASS")
    drv.run_for(seconds)
    rec = drv.recording(from_state="APPROACH")
    return np.asarray(rec.t_s), np.asarray(rec.fn_n)


@pytest.mark.slow
@pytest.mark.parametrize("preset", ["e2a", "e2b"])
def test_damping_warning_matches_the_plcs_ringing(preset: str) -> None:
    import numpy as np

    block = load_preset(preset, TABLE).block
    warned = [i.reason for i in stability_issues(block, PAPER_CELL)] == ["DAMPING"]
    t, f = _run_on_paper_cell(preset, 4.0)
    last = f[t > t[-1] - 1.0]
    sustained = float(np.ptp(last)) > 2.0  # docs/metrics.md: peak-to-peak over the last 1 s > 2 N
    assert warned == sustained == (preset == "e2b")
    if warned:
        contact = int(np.argmax(f > 1.0))
        ring = f[contact + 500 :] - f[contact + 500 :].mean()
        spectrum = np.abs(np.fft.rfft(ring))
        measured_hz = float(np.fft.rfftfreq(len(ring), 0.001)[int(np.argmax(spectrum))])
        [point] = contact_loop(block, PAPER_CELL)
        assert measured_hz == pytest.approx(point.frequency_hz, rel=0.15)


@pytest.mark.slow
@pytest.mark.parametrize("preset", ["e3a"])
def test_settling_warning_matches_where_the_plcs_force_stalls(preset: str) -> None:
    block = load_preset(preset, TABLE).block
    [point] = contact_loop(block, PAPER_CELL)
    t, f = _run_on_paper_cell(preset, 4.0)
    stalled_n = float(f[t > t[-1] - 1.0].mean())
    assert stalled_n == pytest.approx(point.equilibrium_force_n, abs=0.3)
    assert "SETTLING" in [i.reason for i in stability_issues(block, PAPER_CELL)]
