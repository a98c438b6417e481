"""The contract client's edges: status and parameters read back with enum names, the heartbeat's
timing, and the exact words and reasons of every error (plc/README.md, "ADS contract").

The scripted PLC of test_contract.py answers at its next "cycle"; the enum values and comments
are the ``plc/`` declarations, and the numbers written in the tests are the README's.
"""

from __future__ import annotations

from dataclasses import replace

import pytest

from cellctl.contract import CellClient, ContractError
from cellctl.declarations import load_declarations
from drivers.plc_types import PlcEnum, PlcTypeTable
from tests.unit.supervisor.test_contract import TYPES, ScriptedPlc


class Clock:
    """A stepped clock that the client's waits advance."""

    def __init__(self, plc: ScriptedPlc) -> None:
        self.now_s = 0.0
        self.plc = plc
        self.waits: list[float] = []

    def wait(self, seconds: float) -> None:
        self.waits.append(seconds)
        self.now_s += seconds
        self.plc.cycle(seconds)


def client_with_clock(plc: ScriptedPlc, types: PlcTypeTable = TYPES) -> tuple[CellClient, Clock]:
    clock = Clock(plc)
    return CellClient(plc, types, wait=clock.wait, clock=lambda: clock.now_s), clock


def test_the_status_names_its_enum_members_and_keeps_the_rest() -> None:
    plc = ScriptedPlc()
    # E_CellState.CONTACT = 3, E_RejectReason.NOT_READY = 4, E_FaultCode.FORCE_LIMIT = 8,
    # E_Strategy.GUARDED = 3 (plc/README.md)
    plc.v["GVL_Ads.stStatus"] = {"eState": 3, "eReject": 4, "eFault": 8, "eStrategy": 3,
                                 "nAckSeq": 5, "fForceNormal": 9.5}  # fmt: skip
    client, _ = client_with_clock(plc)
    assert client.status() == {
        "eState": "CONTACT", "eReject": "NOT_READY", "eFault": "FORCE_LIMIT",
        "eStrategy": "GUARDED", "nAckSeq": 5, "fForceNormal": 9.5,
    }  # fmt: skip
    # an older program's status without some members: the others are still named
    plc.v["GVL_Ads.stStatus"] = {"eState": 7, "nCycleCount": 12}
    assert client.status() == {"eState": "FAULT", "nCycleCount": 12}
    # a value no member has stays a number (as text)
    plc.v["GVL_Ads.stStatus"] = {"eState": 42}
    assert client.status() == {"eState": "42"}


def test_state_fault_and_version() -> None:
    plc = ScriptedPlc()
    plc.v["GVL_Ads.stStatus.eState"] = 6
    plc.v["GVL_Ads.stStatus.eFault"] = 11
    plc.v["GVL_Ads.sVersion"] = "0.9.1"
    client, _ = client_with_clock(plc)
    assert (client.state(), client.fault(), client.version()) == ("HOLD", "HEARTBEAT_LOST", "0.9.1")
    assert client.enum_value("E_Request", "RESET") == 8
    assert client.enum_name("E_FaultCode", 12) == "SURFACE_NOT_FOUND"


def test_the_parameters_are_read_back_with_the_strategy_named() -> None:
    plc = ScriptedPlc()
    plc.v["GVL_Ads.stParams"] = {"fForceDesired": 10.0, "eStrategy": 0}
    plc.v["GVL_Ads.stParamsActive"] = {"fForceDesired": 12.0, "eStrategy": 2}
    client, _ = client_with_clock(plc)
    assert client.params() == {"fForceDesired": 10.0, "eStrategy": "IMPEDANCE_ONLY"}
    active = client.params(active=True)
    assert active == {"fForceDesired": 12.0, "eStrategy": "MODULATED_THROUGHOUT"}
    # the table without ST_Params: nothing to name
    bare = PlcTypeTable(enums=dict(TYPES.enums))
    assert CellClient(plc, bare).params() == {"fForceDesired": 10.0, "eStrategy": 0}


def test_a_rejected_block_carries_the_plcs_reason() -> None:
    plc = ScriptedPlc()
    plc.param_verdict = 15  # E_ParamReject.MODULATION
    client, _ = client_with_clock(plc)
    with pytest.raises(ContractError) as err:
        client.commit_params({"fForceDesired": 12.0})
    assert err.value.reason == "MODULATION"
    assert str(err.value) == (
        "the PLC rejected the parameter block: MODULATION "
        "(fRho >= 0, fOmega > 0, fEpsilon > 0, fDelta < 0, fNu > 0)"
    )


def test_an_accepted_block_raises_nothing_and_the_commit_counts_on() -> None:
    plc = ScriptedPlc()
    plc.v["GVL_Ads.nParamsCommit"] = plc.v["GVL_Ads.nParamsAck"] = (1 << 32) - 1
    client, clock = client_with_clock(plc)
    client.commit_params({"eStrategy": "GUARDED"})
    assert plc.v["GVL_Ads.nParamsCommit"] == 0  # wraps at 2^32 as the UDINT does
    assert plc.v["GVL_Ads.stParams"]["eStrategy"] == 3
    assert clock.waits == [0.002]  # one poll period, then the ack was there


def test_a_commit_the_plc_never_acknowledges_times_out_in_words() -> None:
    plc = ScriptedPlc()
    plc.asleep = True
    plc.v["GVL_Ads.stStatus.eState"] = 1
    client, clock = client_with_clock(plc)
    client.ack_timeout_s = 0.25
    with pytest.raises(ContractError) as err:
        client.commit_params({"fForceDesired": 12.0})
    assert str(err.value) == (
        "timed out after 0.25 s waiting for params ack (state ARMED, fault NONE)"
    )
    assert err.value.reason == ""
    assert clock.now_s == pytest.approx(0.25, abs=0.0021)


def test_a_string_for_a_field_that_is_not_an_enum_is_refused_before_writing() -> None:
    plc = ScriptedPlc()
    client, _ = client_with_clock(plc)
    with pytest.raises(ContractError) as err:
        client.commit_params({"fForceDesired": "ten"})
    assert str(err.value) == "ST_Params.fForceDesired is not an enum field: 'ten'"
    assert plc.writes == []


def test_a_request_answered_otherwise_than_expected_says_both() -> None:
    plc = ScriptedPlc()
    plc.v["GVL_Ads.stStatus.eState"] = 1
    client, _ = client_with_clock(plc)
    with pytest.raises(ContractError) as err:
        client.request("START_PASS", expect="NOT_READY")
    assert err.value.reason == "NONE"
    assert str(err.value) == (
        "request START_PASS: NONE (expected NOT_READY): accepted (state ARMED, fault NONE)"
    )
    plc.request_verdict = 2  # WRONG_STATE
    with pytest.raises(ContractError) as err:
        client.request("DISARM")
    assert str(err.value) == (
        "request DISARM: WRONG_STATE: the request is not valid in the current state "
        "(state ARMED, fault NONE)"
    )
    # the expected rejection is returned, not raised
    assert client.request("DISARM", expect="WRONG_STATE") == "WRONG_STATE"
    assert plc.v["GVL_Ads.stCommand.eRequest"] == 2  # E_Request.DISARM


def test_a_member_without_a_comment_points_at_the_readme() -> None:
    enum = TYPES.enum("E_RejectReason")
    bare = replace(enum, comments={k: v for k, v in enum.comments.items() if k != "WRONG_STATE"})
    types = PlcTypeTable(enums={**TYPES.enums, "E_RejectReason": bare}, structs=TYPES.structs)
    plc = ScriptedPlc()
    plc.request_verdict = 2
    client, _ = client_with_clock(plc, types)
    assert client.describe("E_RejectReason", "WRONG_STATE") == "see plc/README.md, E_RejectReason"
    assert client.describe("E_Unknown", "X") == "see plc/README.md, E_Unknown"
    assert client.describe("E_RejectReason", "NOT_READY") == (
        "START_PASS before the drives are enabled and the sensor is tared"
    )
    with pytest.raises(ContractError) as err:
        client.request("ARM")
    assert str(err.value) == (
        "request ARM: WRONG_STATE: see plc/README.md, E_RejectReason (state IDLE, fault NONE)"
    )


def test_the_first_heartbeat_is_due_at_once_then_every_period() -> None:
    plc = ScriptedPlc()  # nHeartbeat starts at 41 on the PLC
    client, clock = client_with_clock(plc)
    client.keep_alive(0.25)
    assert plc.v["GVL_Ads.stCommand.nHeartbeat"] == 42  # due at once, at clock 0
    client.keep_alive(0.25)
    clock.now_s = 0.125
    client.keep_alive(0.25)
    assert plc.v["GVL_Ads.stCommand.nHeartbeat"] == 42  # not yet due
    clock.now_s = 0.25
    client.keep_alive(0.25)
    assert plc.v["GVL_Ads.stCommand.nHeartbeat"] == 43  # due exactly one period on
    clock.now_s = 0.375
    client.keep_alive(0.25)
    assert plc.v["GVL_Ads.stCommand.nHeartbeat"] == 43
    clock.now_s = 0.5
    client.keep_alive(0.25)
    assert plc.v["GVL_Ads.stCommand.nHeartbeat"] == 44
    # the count is read from the PLC once; later beats count on from the client's own
    reads = [w for w in plc.writes if w[0] == "GVL_Ads.stCommand.nHeartbeat"]
    assert [v for _, v in reads] == [42, 43, 44]


def test_a_client_on_a_clock_far_from_zero_beats_at_once_too() -> None:
    plc = ScriptedPlc()
    client = CellClient(plc, TYPES, wait=lambda s: None, clock=lambda: 5.0e5)
    client.keep_alive(1.0)
    assert plc.v["GVL_Ads.stCommand.nHeartbeat"] == 42


def test_a_contract_error_without_a_reason_has_an_empty_one() -> None:
    assert ContractError("the PLC did not answer").reason == ""
    assert ContractError("rejected", "FORCE").reason == "FORCE"


def test_the_declarations_carry_the_readme_numbers_used_here() -> None:
    """The numbers written above, checked once against the declarations of plc/."""
    table = load_declarations()
    assert table.enum("E_ParamReject").values["MODULATION"] == 15
    assert table.enum("E_RejectReason").values["WRONG_STATE"] == 2
    assert table.enum("E_Request").values["DISARM"] == 2
    assert isinstance(table.enum("E_Strategy"), PlcEnum)


def test_a_wait_that_reaches_its_deadline_exactly_ends_there() -> None:
    """The timeout is a bound on the wait: a poll that wakes exactly at the deadline gives up
    instead of sleeping once more (here each wake-up comes 0.125 s late, exactly)."""
    plc = ScriptedPlc()
    plc.asleep = True
    now_s, waits = [0.0], []

    def late_wait(seconds: float) -> None:
        waits.append(seconds)
        now_s[0] += 0.125

    client = CellClient(plc, TYPES, wait=late_wait, clock=lambda: now_s[0], ack_timeout_s=0.25)
    with pytest.raises(ContractError, match=r"timed out after 0.25 s waiting for the ack"):
        client.request("ARM")
    assert (now_s[0], waits) == (0.25, [0.002, 0.002])
