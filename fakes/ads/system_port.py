"""AMS port 10000 of the fake target: the TwinCAT system service's state machine.

It also serves the ADS file service (``fakes.ads.files``) when given a sandbox.

``write_control`` drives TwinCAT's system state as on a real target: RECONFIG (16) switches to
CONFIG (reads 15), RESET (2) restarts into RUN (reads 5), STOP (6) stops the runtime; RUN (5) is
accepted from STOP. While the system is not in RUN the PLC port 851 does not exist (the router
answers AMS error 0x6). Transitions call the listeners the server registers, which invalidate the
PLC port's handles and notifications as a real restart does.
"""

from __future__ import annotations

from collections.abc import Callable

from fakes.ads.codec import (
    AmsHeader,
    ReadRequest,
    ReadWriteRequest,
    Request,
    WriteControlRequest,
    WriteRequest,
    encode_data_response,
    encode_device_info,
    encode_error,
    encode_result,
    encode_state,
)
from fakes.ads.constants import (
    ADSERR_DEVICE_INVALIDGRP,
    ADSERR_DEVICE_INVALIDPARM,
    ADSERR_DEVICE_INVALIDSTATE,
    ADSERR_DEVICE_SRVNOTSUPP,
    AdsState,
    Command,
)
from fakes.ads.files import FILE_GROUPS, FileRefused, FileService
from fakes.ads.transport import Connection

SYSTEM_DEVICE_NAME = "TwinCAT System"
TWINCAT_VERSION = (3, 1, 4024)

# requested state -> (states it may be requested from, resulting state)
_TRANSITIONS: dict[AdsState, tuple[frozenset[AdsState], AdsState]] = {
    AdsState.RECONFIG: (frozenset({AdsState.RUN, AdsState.CONFIG, AdsState.STOP}), AdsState.CONFIG),
    AdsState.RESET: (frozenset({AdsState.RUN, AdsState.CONFIG, AdsState.STOP}), AdsState.RUN),
    AdsState.STOP: (frozenset({AdsState.RUN, AdsState.STOP}), AdsState.STOP),
    AdsState.RUN: (frozenset({AdsState.RUN, AdsState.STOP}), AdsState.RUN),
}

StateListener = Callable[[AdsState, AdsState], None]


class SystemPort:
    """Services of AMS port 10000."""

    def __init__(self, port: int, files: FileService | None = None) -> None:
        self.port = port
        self.files = files
        self.state = AdsState.RUN
        self._listeners: list[StateListener] = []

    def on_transition(self, listener: StateListener) -> None:
        """``listener(old, new)`` runs (under the runtime lock) after every state change."""
        self._listeners.append(listener)

    def request_state(self, requested: int) -> int:
        """Apply a write_control state request; returns the ADS result code."""
        try:
            wanted = AdsState(requested)
        except ValueError:
            return ADSERR_DEVICE_INVALIDPARM
        rule = _TRANSITIONS.get(wanted)
        if rule is None:
            return ADSERR_DEVICE_INVALIDPARM
        allowed_from, result = rule
        if self.state not in allowed_from:
            return ADSERR_DEVICE_INVALIDSTATE
        old, self.state = self.state, result
        for listener in self._listeners:
            listener(old, result)
        return 0

    def handle(self, conn: Connection, header: AmsHeader, request: Request) -> bytes:
        command = header.command
        if command == Command.READ_DEVICE_INFO:
            return encode_device_info(0, *TWINCAT_VERSION, SYSTEM_DEVICE_NAME)
        if command == Command.READ_STATE:
            return encode_state(0, self.state, 0)
        if isinstance(request, WriteControlRequest):
            return encode_result(self.request_state(request.ads_state))
        if (
            self.files is not None
            and isinstance(request, ReadWriteRequest | WriteRequest)
            and request.index_group in FILE_GROUPS
        ):
            return self._file_request(conn, request)
        if isinstance(request, ReadRequest | ReadWriteRequest):
            return encode_data_response(ADSERR_DEVICE_INVALIDGRP, b"")
        if isinstance(request, WriteRequest):
            return encode_result(ADSERR_DEVICE_INVALIDGRP)
        return encode_error(command, ADSERR_DEVICE_SRVNOTSUPP)

    def _file_request(self, conn: Connection, request: ReadWriteRequest | WriteRequest) -> bytes:
        assert self.files is not None
        read_length = request.read_length if isinstance(request, ReadWriteRequest) else 0
        try:
            data = self.files.handle(
                conn, request.index_group, request.index_offset, request.data, read_length
            )
            code = 0
        except FileRefused as exc:
            data, code = b"", exc.code
        if isinstance(request, WriteRequest):
            return encode_result(code)
        return encode_data_response(code, data)
