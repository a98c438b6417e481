"""The checks a parameter block must pass before it is committed: the PLC's, then stability.

``range_issues`` repeats ``FB_ParamManager.Validate`` (plc/CellCtl/CellPlc/POUs/IO/
FB_ParamManager.TcPOU) condition by condition, in its order, with the reason names of
``E_ParamReject``: the first error's reason is what the PLC would report in
``GVL_Ads.eParamsReject`` (tests/contract/test_params_contract.py holds the two copies together
through the soft PLC). Unlike the PLC, every failed condition is reported, each in words that
say which field and what is allowed. ``check_block`` adds the contact-loop pre-check of
``cellctl.stability`` when the block passes. Pure: results are data, nothing is printed.
"""

from __future__ import annotations

import math
from collections.abc import Iterator, Mapping
from dataclasses import dataclass, field
from typing import TYPE_CHECKING

from cellctl.params import ParamBlock, format_value

if TYPE_CHECKING:
    from cellctl.stability import LoopPlant

CYCLE_S = 0.001  # PlcTask's cycle time T (GVL_Const.cCycleTime, FB_ParamManager's cCycleTime)


@dataclass(frozen=True)
class ParamIssue:
    """One finding: ``reason`` is an E_ParamReject name (or STABILITY / DAMPING / SETTLING for
    the pre-check, which the PLC does not make); ``figures`` carry the numbers behind it."""

    severity: str  # "error" (nothing is written) or "warning"
    reason: str
    fields: tuple[str, ...]
    message: str
    figures: dict[str, float] = field(default_factory=dict)


@dataclass(frozen=True)
class CheckResult:
    errors: tuple[ParamIssue, ...]
    warnings: tuple[ParamIssue, ...]

    @property
    def ok(self) -> bool:
        return not self.errors

    @property
    def first_reject(self) -> str:
        """The E_ParamReject name the PLC would answer: NONE or its first failed check."""
        for e in self.errors:
            if e.reason not in PRECHECK_REASONS:
                return e.reason
        return "NONE"


PRECHECK_REASONS = frozenset({"STABILITY", "DAMPING", "SETTLING"})


def check_block(block: ParamBlock, plant: LoopPlant | None = None) -> CheckResult:
    """The PLC's checks, then (if they pass and a plant is given) the stability pre-check
    for that plant's servo lag, delay and stiffness range."""
    errors = tuple(range_issues(block))
    warnings: tuple[ParamIssue, ...] = ()
    if not errors and plant is not None:
        from cellctl.stability import stability_issues  # it builds on this module

        found = stability_issues(block, plant)
        errors = tuple(i for i in found if i.severity == "error")
        warnings = tuple(i for i in found if i.severity == "warning")
    return CheckResult(errors, warnings)


def describe_reject(
    reason: str, block: ParamBlock | None = None, meanings: Mapping[str, str] | None = None
) -> str:
    """The PLC's verdict (an E_ParamReject name) in words: the client's own messages for that
    reason when it finds the failure in ``block`` too, else what the reason's declaration says
    (``meanings``: member -> comment, by default E_ParamReject's from the declarations)."""
    if reason == "NONE":
        return "applied"
    if block is not None:
        found = [i.message for i in range_issues(block) if i.reason == reason]
        if found:
            return "; ".join(found)
    if meanings is None:
        if block is not None and "E_ParamReject" in block.types.enums:
            meanings = block.types.enum("E_ParamReject").comments
        else:
            from cellctl.declarations import load_declarations

            meanings = load_declarations().enum("E_ParamReject").comments
    return f"{reason}: {meanings.get(reason) or 'not a reason the PLC program declares'}"


def range_issues(block: ParamBlock) -> Iterator[ParamIssue]:
    """Every failed condition of FB_ParamManager.Validate, in the PLC's order."""
    p = block
    v = p.number

    def show(name: str) -> str:
        unit = p.unit(name)
        return f"{name} = {format_value(p[name])}{'' if unit in ('', '-') else ' ' + unit}"

    def issue(reason: str, names: tuple[str, ...], allowed: str) -> ParamIssue:
        got = ", ".join(show(n) for n in names)
        figures = {n: v(n) for n in names if not isinstance(p[n], str)}
        return ParamIssue("error", reason, names, f"{reason}: {allowed}; got {got}", figures)

    def need(reason: str, ok: bool, names: tuple[str, ...], allowed: str) -> Iterator[ParamIssue]:
        if not ok:
            yield issue(reason, names, allowed)

    enum = p.types.enum(p.member("eStrategy").type_name)
    strategy = p["eStrategy"]
    if not (isinstance(strategy, str) and strategy in enum.values):
        yield issue(
            "STRATEGY", ("eStrategy",), f"eStrategy must be one of {', '.join(enum.values)}"
        )
    yield from need("IMPEDANCE", v("fMassD") > 0, ("fMassD",), "fMassD (M_d) must be > 0")
    yield from need("IMPEDANCE", v("fDampingD") >= 0, ("fDampingD",), "fDampingD must be >= 0")
    for n in ("fStiffnessFree", "fStiffnessContact"):
        yield from need("IMPEDANCE", v(n) > 0, (n,), f"{n} (K_e) must be > 0")
    for n in ("fKv", "fKp", "fApproachDepth"):
        yield from need("POSITION_CONTROL", v(n) >= 0, (n,), f"{n} must be >= 0")
    for n in ("fForceLimit", "fVelocityLimit", "fSearchDepth", "fDriveEnableTimeout"):
        yield from need("SAFETY_LIMITS", v(n) > 0, (n,), f"{n} must be > 0")
    f_d, f_lim = v("fForceDesired"), v("fForceLimit")
    yield from need("FORCE", f_d > 0, ("fForceDesired",), "fForceDesired (F_d) must be > 0")
    yield from need("FORCE", f_d < f_lim, ("fForceDesired", "fForceLimit"),
                    "fForceDesired must be below fForceLimit")  # fmt: skip
    rel, thr = v("fReleaseForce"), v("fContactThreshold")
    yield from need("CONTACT", rel > 0, ("fReleaseForce",), "fReleaseForce must be > 0")
    yield from need("CONTACT", rel < thr, ("fReleaseForce", "fContactThreshold"),
                    "fReleaseForce must be below fContactThreshold (the hysteresis)")  # fmt: skip
    yield from need("CONTACT", thr < f_lim, ("fContactThreshold", "fForceLimit"),
                    "fContactThreshold must be below fForceLimit")  # fmt: skip
    for n in ("fReleaseTime", "fContactArmDistance", "fSettleTime"):
        yield from need("CONTACT", v(n) >= 0, (n,), f"{n} must be >= 0")
    yield from need("CONTACT", v("fSettleBand") > 0, ("fSettleBand",), "fSettleBand must be > 0")
    fc, nyquist = v("fFilterCutoff"), 0.5 / CYCLE_S
    yield from need("FILTER", fc > 0 and fc < nyquist, ("fFilterCutoff",),
                    f"fFilterCutoff must be > 0 and < {nyquist:g} Hz (half the cycle "
                    "rate)")  # fmt: skip
    yield from need("MODULATION", v("fRho") >= 0, ("fRho",), "fRho (rho) must be >= 0")
    for n in ("fOmega", "fEpsilon", "fNu"):
        yield from need("MODULATION", v(n) > 0, (n,), f"{n} must be > 0")
    yield from need("MODULATION", v("fDelta") < 0, ("fDelta",),
                    "fDelta (the contact velocity) must be < 0: towards the surface")  # fmt: skip
    v_max, v_lim = v("fVelocityMax"), v("fVelocityLimit")
    yield from need("MOTION_LIMITS", v_max > 0, ("fVelocityMax",), "fVelocityMax must be > 0")
    yield from need("MOTION_LIMITS", v_max <= v_lim, ("fVelocityMax", "fVelocityLimit"),
                    "fVelocityMax must not exceed fVelocityLimit")  # fmt: skip
    yield from need("MOTION_LIMITS", v("fAccelMax") > 0, ("fAccelMax",), "fAccelMax must be > 0")
    for ax in "XYZ":
        lo, hi = f"fWorkspaceMin{ax}", f"fWorkspaceMax{ax}"
        yield from need("WORKSPACE", v(lo) < v(hi), (lo, hi), f"{lo} must be below {hi}")
    nx, ny, nz = v("fSurfaceNormalX"), v("fSurfaceNormalY"), v("fSurfaceNormalZ")
    norm_len = math.sqrt(nx * nx + ny * ny + nz * nz)  # the PLC's expression order
    yield from need("SURFACE", abs(norm_len - 1.0) <= 0.01,
                    ("fSurfaceNormalX", "fSurfaceNormalY", "fSurfaceNormalZ"),
                    f"the surface normal must be a unit vector within 1 % (its length is "
                    f"{norm_len:.6g})")  # fmt: skip
    yield from need("SURFACE", v("fGuardOffset") >= 0, ("fGuardOffset",),
                    "fGuardOffset must be >= 0")  # fmt: skip
    for ax in "XYZ":
        pt, lo, hi = f"fSurfacePoint{ax}", f"fWorkspaceMin{ax}", f"fWorkspaceMax{ax}"
        yield from need("SURFACE", v(pt) >= v(lo) and v(pt) <= v(hi), (pt, lo, hi),
                        f"{pt} must lie inside the workspace [{lo}, {hi}]")  # fmt: skip
    yield from need("ADMITTANCE", v("fTauHat") > 0, ("fTauHat",), "fTauHat must be > 0")
    yield from need("ADMITTANCE", v("fTm") >= CYCLE_S, ("fTm",),
                    f"fTm must be at least one cycle ({CYCLE_S:g} s)")  # fmt: skip
    ff = v("fLagFeedforward")
    yield from need("ADMITTANCE", ff >= 0 and ff <= 1, ("fLagFeedforward",),
                    "fLagFeedforward must be within 0..1")  # fmt: skip
    lam = v("fRlsForgetting")
    yield from need("ESTIMATOR", lam > 0.5 and lam <= 1.0, ("fRlsForgetting",),
                    "fRlsForgetting must be > 0.5 and <= 1")  # fmt: skip
    for n in ("fRlsMinStep", "fSecantLowForce", "fStiffnessMin"):
        yield from need("ESTIMATOR", v(n) > 0, (n,), f"{n} must be > 0")
    yield from need("ESTIMATOR", v("fSecantLowForce") < thr,
                    ("fSecantLowForce", "fContactThreshold"),
                    "fSecantLowForce must be below fContactThreshold")  # fmt: skip
    k_min, k_init, k_max = v("fStiffnessMin"), v("fStiffnessInit"), v("fStiffnessMax")
    yield from need("ESTIMATOR", k_min <= k_init and k_init <= k_max,
                    ("fStiffnessMin", "fStiffnessInit", "fStiffnessMax"),
                    "fStiffnessInit must lie within [fStiffnessMin, fStiffnessMax]")  # fmt: skip
    yield from need("HEARTBEAT", v("fHeartbeatTimeout") > 0, ("fHeartbeatTimeout",),
                    "fHeartbeatTimeout must be > 0")  # fmt: skip
    yield from need("RETRACT", v("fRetractHeight") > 0, ("fRetractHeight",),
                    "fRetractHeight must be > 0")  # fmt: skip
    r_speed = v("fRetractSpeed")
    yield from need("RETRACT", r_speed > 0 and r_speed <= v_lim,
                    ("fRetractSpeed", "fVelocityLimit"),
                    "fRetractSpeed must be > 0 and not exceed fVelocityLimit")  # fmt: skip
    length, feed = v("fTraverseLength"), v("fTraverseFeed")
    dx, dy, dz = v("fTraverseDirX"), v("fTraverseDirY"), v("fTraverseDirZ")
    dir_len = math.sqrt(dx * dx + dy * dy + dz * dz)
    dir_n = (dx * nx + dy * ny + dz * nz) / norm_len if norm_len > 0.0 else 0.0
    tang_len2 = dir_len * dir_len - dir_n * dir_n
    yield from need("TRAVERSE", length >= 0, ("fTraverseLength",), "fTraverseLength must be >= 0")
    yield from need("TRAVERSE", feed > 0 and feed <= v_max, ("fTraverseFeed", "fVelocityMax"),
                    "fTraverseFeed must be > 0 and not exceed fVelocityMax")  # fmt: skip
    yield from need("TRAVERSE", length == 0.0 or tang_len2 > 0.01 * dir_len * dir_len,
                    ("fTraverseDirX", "fTraverseDirY", "fTraverseDirZ"),
                    "the traverse direction must not lie along the surface normal (more than "
                    "10 % of it in the surface plane), unless fTraverseLength is 0")  # fmt: skip
    for n in ("fIncrementsPerMetre", "fCountsPerNewton", "fCountsPerNewtonMetre"):
        yield from need("SCALING", v(n) > 0, (n,), f"{n} must be > 0")
    yield from need("SCALING", v("fToolMass") >= 0, ("fToolMass",), "fToolMass must be >= 0")
    for n in ("nSensorStaleCycles", "nTareSamples"):
        yield from need("SENSOR", v(n) >= 1, (n,), f"{n} must be >= 1")


__all__ = [
    "CYCLE_S",
    "PRECHECK_REASONS",
    "CheckResult",
    "ParamIssue",
    "check_block",
    "describe_reject",
    "range_issues",
]
