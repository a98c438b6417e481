"""The contract client against a scripted PLC: commit, request/acknowledge, heartbeat, timeouts."""

from __future__ import annotations

from typing import Any

import pytest

from cellctl.contract import CellClient, ContractError
from cellctl.declarations import load_declarations

TYPES = load_declarations()  # enum values and comments from plc/, as the CLI uses them
PARAM_REJECT = TYPES.enum("E_ParamReject").values
REQUEST = TYPES.enum("E_Request").values
REJECT = TYPES.enum("E_RejectReason").values


class ScriptedPlc:
    """Answers commits and requests at its next 'cycle' (each wait), with a scripted verdict."""

    def __init__(self) -> None:
        self.v: dict[str, Any] = {
            "GVL_Ads.stParams": {"fForceDesired": 10.0, "eStrategy": 3},
            "GVL_Ads.nParamsCommit": 0,
            "GVL_Ads.nParamsAck": 0,
            "GVL_Ads.eParamsReject": 0,
            "GVL_Ads.stCommand.eRequest": 0,
            "GVL_Ads.stCommand.nRequestSeq": 0,
            "GVL_Ads.stCommand.nHeartbeat": 41,
            "GVL_Ads.stStatus.nAckSeq": 0,
            "GVL_Ads.stStatus.eReject": 0,
            "GVL_Ads.stStatus.eState": 0,
            "GVL_Ads.stStatus.eFault": 0,
        }
        self.param_verdict = 0
        self.request_verdict = 0
        self.asleep = False  # True: the PLC never answers
        self.writes: list[tuple[str, Any]] = []

    def read(self, name: str) -> Any:
        return self.v[name]

    def write(self, name: str, value: Any) -> None:
        self.writes.append((name, value))
        self.v[name] = value

    def cycle(self, _seconds: float) -> None:
        if self.asleep:
            return
        self.v["GVL_Ads.nParamsAck"] = self.v["GVL_Ads.nParamsCommit"]
        self.v["GVL_Ads.eParamsReject"] = self.param_verdict
        self.v["GVL_Ads.stStatus.nAckSeq"] = self.v["GVL_Ads.stCommand.nRequestSeq"]
        self.v["GVL_Ads.stStatus.eReject"] = self.request_verdict


def client_for(plc: ScriptedPlc) -> CellClient:
    now = [0.0]

    def wait(seconds: float) -> None:
        now[0] += seconds
        plc.cycle(seconds)

    return CellClient(plc, TYPES, wait=wait, clock=lambda: now[0])


def test_a_block_is_written_whole_then_committed() -> None:
    plc = ScriptedPlc()
    client_for(plc).commit_params({"fForceDesired": 12.0, "eStrategy": "MODULATED_APPROACH"})
    assert plc.writes[0] == (
        "GVL_Ads.stParams",
        {"fForceDesired": 12.0, "eStrategy": TYPES.enum("E_Strategy").values["MODULATED_APPROACH"]},
    )
    assert plc.writes[1] == ("GVL_Ads.nParamsCommit", 1)


def test_the_plcs_verdict_is_given_in_words() -> None:
    plc = ScriptedPlc()
    plc.param_verdict = PARAM_REJECT["FORCE"]
    with pytest.raises(
        ContractError, match=r"rejected .*FORCE \(0 < fForceDesired < fForceLimit\)"
    ):
        client_for(plc).commit_params({"fForceDesired": 12.0})
    plc.request_verdict = REJECT["NOT_READY"]
    with pytest.raises(ContractError, match="NOT_READY: START_PASS before the drives") as err:
        client_for(plc).request("START_PASS")
    assert err.value.reason == "NOT_READY"
    assert plc.v["GVL_Ads.stCommand.eRequest"] == REQUEST["START_PASS"]


def test_an_unknown_field_writes_nothing() -> None:
    plc = ScriptedPlc()
    with pytest.raises(ContractError, match="no field 'fForce'"):
        client_for(plc).commit_params({"fForce": 1.0})
    assert plc.writes == []


def test_a_plc_that_does_not_answer_times_out_with_its_state() -> None:
    plc = ScriptedPlc()
    plc.asleep = True
    with pytest.raises(ContractError, match=r"timed out after 1 s .*ARM.*state IDLE, fault NONE"):
        client_for(plc).request("ARM")


def test_the_heartbeat_counts_on_from_the_plcs_value_and_wraps() -> None:
    plc = ScriptedPlc()
    client = client_for(plc)
    client.beat()
    client.beat()
    assert plc.v["GVL_Ads.stCommand.nHeartbeat"] == 43
    plc.v["GVL_Ads.stCommand.nHeartbeat"] = (1 << 32) - 1
    fresh = client_for(plc)
    fresh.beat()
    assert plc.v["GVL_Ads.stCommand.nHeartbeat"] == 0
