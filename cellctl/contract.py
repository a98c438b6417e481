"""The one client of the PLC's ADS contract (plc/README.md, "ADS contract").

Parameter commit (whole block + commit counter, the PLC's verdict), requests with acknowledge,
the supervisor heartbeat, and the status, all by symbol name through a small read/write protocol:
``drivers.ads_session.AdsSession`` provides it over TCP for a CX5130 or the simulated cell, and
``fakes.cell.Cell`` in-process for the paper reproduction and sweeps. Enum values come from the PLC
program's own declarations (a ``PlcTypeTable``), never from a copy kept here. Waiting is the
caller's: over ADS it sleeps, in-process it steps the cell.
"""

from __future__ import annotations

import time
from collections.abc import Callable, Mapping
from typing import Any, Protocol

from cellctl.errors import CellError
from drivers.plc_types import PlcTypeTable

UDINT_MODULO = 1 << 32
ACK_TIMEOUT_S = 1.0  # the PLC answers at its next cycle boundary; this covers the network too
POLL_PERIOD_S = 0.002

# Symbols of the contract (GVL_Ads)
PARAMS = "GVL_Ads.stParams"
PARAMS_ACTIVE = "GVL_Ads.stParamsActive"
PARAMS_COMMIT = "GVL_Ads.nParamsCommit"
PARAMS_ACK = "GVL_Ads.nParamsAck"
PARAMS_REJECT = "GVL_Ads.eParamsReject"
COMMAND = "GVL_Ads.stCommand"
STATUS = "GVL_Ads.stStatus"
VERSION = "GVL_Ads.sVersion"

# ST_Status members holding enum values, and their types
_STATUS_ENUMS = {
    "eState": "E_CellState",
    "eReject": "E_RejectReason",
    "eFault": "E_FaultCode",
    "eStrategy": "E_Strategy",
}


class SymbolIO(Protocol):
    """Read and write PLC variables by name (struct values as dicts of their members)."""

    def read(self, name: str) -> Any: ...
    def write(self, name: str, value: Any) -> None: ...


class ContractError(CellError):
    """The PLC rejected a request or parameter block, or did not answer in time."""

    def __init__(self, message: str, reason: str = "") -> None:
        super().__init__(message)
        self.reason = reason  # the E_RejectReason / E_ParamReject member, "" for a timeout


class CellClient:
    """Parameters, requests, heartbeat and status of the cell's PLC program."""

    def __init__(
        self,
        io: SymbolIO,
        types: PlcTypeTable,
        *,
        wait: Callable[[float], None] = time.sleep,
        clock: Callable[[], float] = time.monotonic,
        ack_timeout_s: float = ACK_TIMEOUT_S,
    ) -> None:
        self.io = io
        self.types = types
        self._wait = wait
        self._clock = clock
        self.ack_timeout_s = ack_timeout_s
        self._last_beat_s = -1e9
        self._beat: int | None = None  # the heartbeat count this client last wrote

    # ---- enums -----------------------------------------------------------------------------------
    def enum_value(self, type_name: str, member: str) -> int:
        return self.types.enum(type_name).value_of(member)

    def enum_name(self, type_name: str, value: int) -> str:
        return self.types.enum(type_name).name_of(int(value))

    # ---- status ----------------------------------------------------------------------------------
    def status(self) -> dict[str, Any]:
        """``stStatus`` with its enum members as names."""
        raw = dict(self.io.read(STATUS))
        for member, enum in _STATUS_ENUMS.items():
            if member in raw:
                raw[member] = self.enum_name(enum, raw[member])
        return raw

    def state(self) -> str:
        return self.enum_name("E_CellState", self.io.read(f"{STATUS}.eState"))

    def fault(self) -> str:
        return self.enum_name("E_FaultCode", self.io.read(f"{STATUS}.eFault"))

    def version(self) -> str:
        return str(self.io.read(VERSION))

    # ---- waiting ---------------------------------------------------------------------------------
    def wait_until(self, predicate: Callable[[], bool], timeout_s: float, what: str) -> None:
        deadline = self._clock() + timeout_s
        while not predicate():
            if self._clock() >= deadline:
                raise ContractError(
                    f"timed out after {timeout_s:g} s waiting for {what} "
                    f"(state {self.state()}, fault {self.fault()})"
                )
            self._wait(POLL_PERIOD_S)

    # ---- parameters ------------------------------------------------------------------------------
    def params(self, *, active: bool = False) -> dict[str, Any]:
        """The parameter block being prepared (or the active one), enum members as names."""
        block = dict(self.io.read(PARAMS_ACTIVE if active else PARAMS))
        return self._enum_names("ST_Params", block)

    def commit_params(self, changes: Mapping[str, Any]) -> None:
        """Write ``changes`` on top of the current ``stParams`` as one block and commit it.

        Raises ``ContractError`` with the PLC's ``E_ParamReject`` reason when it is rejected
        (the active block then stays as it was)."""
        block = dict(self.io.read(PARAMS))
        unknown = sorted(set(changes) - set(block))
        if unknown:
            raise ContractError(f"ST_Params has no field {unknown[0]!r}")
        block.update(self._enum_values("ST_Params", dict(changes)))
        self.io.write(PARAMS, block)
        commit = (int(self.io.read(PARAMS_COMMIT)) + 1) % UDINT_MODULO
        self.io.write(PARAMS_COMMIT, commit)
        self.wait_until(
            lambda: int(self.io.read(PARAMS_ACK)) == commit, self.ack_timeout_s, "params ack"
        )
        reason = self.enum_name("E_ParamReject", self.io.read(PARAMS_REJECT))
        if reason != "NONE":
            raise ContractError(
                f"the PLC rejected the parameter block: {reason} "
                f"({self.describe('E_ParamReject', reason)})",
                reason,
            )

    def describe(self, enum: str, member: str) -> str:
        """The member's comment in the PLC's declarations (what it means), if they carry one."""
        text = self.types.enums[enum].comments.get(member, "") if enum in self.types.enums else ""
        return text or f"see plc/README.md, {enum}"

    def _enum_members(self, struct_name: str) -> dict[str, str]:
        st = self.types.structs.get(struct_name)
        if st is None:
            return {}
        return {m.name: m.type_name for m in st.members if m.type_name in self.types.enums}

    def _enum_values(self, struct_name: str, block: dict[str, Any]) -> dict[str, Any]:
        enums = self._enum_members(struct_name)
        for key, value in block.items():
            if isinstance(value, str):
                if key not in enums:
                    raise ContractError(f"{struct_name}.{key} is not an enum field: {value!r}")
                block[key] = self.enum_value(enums[key], value)
        return block

    def _enum_names(self, struct_name: str, block: dict[str, Any]) -> dict[str, Any]:
        for key, enum in self._enum_members(struct_name).items():
            if key in block:
                block[key] = self.enum_name(enum, block[key])
        return block

    # ---- requests --------------------------------------------------------------------------------
    def request(self, name: str, *, expect: str = "NONE") -> str:
        """Submit a request and wait for its acknowledge; returns the reject reason's name.

        Raises ``ContractError`` unless the reason is ``expect`` (``NONE`` = accepted)."""
        value = self.enum_value("E_Request", name)
        seq = (int(self.io.read(f"{COMMAND}.nRequestSeq")) + 1) % UDINT_MODULO
        self.io.write(f"{COMMAND}.eRequest", value)
        self.io.write(f"{COMMAND}.nRequestSeq", seq)
        self.wait_until(
            lambda: int(self.io.read(f"{STATUS}.nAckSeq")) == seq,
            self.ack_timeout_s,
            f"the acknowledge of {name}",
        )
        reason = self.enum_name("E_RejectReason", self.io.read(f"{STATUS}.eReject"))
        if reason != expect:
            raise ContractError(
                f"request {name}: {reason}"
                + (f" (expected {expect})" if expect != "NONE" else "")
                + f": {self.describe('E_RejectReason', reason)} "
                f"(state {self.state()}, fault {self.fault()})",
                reason,
            )
        return reason

    # ---- heartbeat -------------------------------------------------------------------------------
    def beat(self) -> None:
        """Increment the heartbeat now (one write; the count is read once)."""
        if self._beat is None:
            self._beat = int(self.io.read(f"{COMMAND}.nHeartbeat"))
        self._beat = (self._beat + 1) % UDINT_MODULO
        self.io.write(f"{COMMAND}.nHeartbeat", self._beat)
        self._last_beat_s = self._clock()

    def keep_alive(self, period_s: float) -> None:
        """Increment the heartbeat if ``period_s`` has passed since the last beat."""
        if self._clock() - self._last_beat_s >= period_s:
            self.beat()
