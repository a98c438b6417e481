"""Fault injection and test control of the simulated cell, over ADS on a fake-only AMS port.

The control channel is the ADS server itself: AMS port ``PORT_CONTROL`` (27999, which no TwinCAT
target has) on the same TCP port and NetId as the PLC. One service, ADS read/write to index group
``IG_COMMAND`` (1): the write data is a UTF-8 JSON object ``{"cmd": NAME, ...arguments}``, the
read data the JSON answer ``{"ok": true, "result": ...}`` or ``{"ok": false, "error": "..."}``.
Unknown commands and bad arguments answer ADS 0x70B (invalid parameter) with the JSON error.

``python -m fakes inject --port P [--net-id N] COMMAND [ARG]`` is the CLI client
(``ControlClient``); tests use ``ControlClient`` directly. Commands are registered by the
service (``fakes.serve``): drop, delay MS, freeze-sensor, corrupt-sensor, drive-fault AXIS,
shift-surface MM, estop, clear-faults, step N (stepped clock), stats.
"""

from __future__ import annotations

import json
import socket
from collections.abc import Callable
from typing import Any

from fakes.ads.codec import (
    AmsHeader,
    ReadWriteRequest,
    Request,
    StreamDeframer,
    decode_data_response,
    decode_packet,
    encode_data_response,
    encode_error,
    encode_packet,
    encode_request,
    parse_net_id,
)
from fakes.ads.constants import (
    ADSERR_DEVICE_INVALIDGRP,
    ADSERR_DEVICE_INVALIDPARM,
    ADSERR_DEVICE_INVALIDSIZE,
    ADSERR_DEVICE_SRVNOTSUPP,
    STATE_FLAGS_REQUEST,
    Command,
)
from fakes.ads.transport import Connection

PORT_CONTROL = 27999
IG_COMMAND = 1
MAX_ANSWER_BYTES = 64 * 1024
CLIENT_NET_ID = "127.0.0.1.1.20"
CLIENT_PORT = 32999

ControlHandler = Callable[[dict[str, Any]], Any]


class ControlError(RuntimeError):
    """The control service refused a command (its message says why)."""


class ControlPort:
    """The server side: dispatches JSON commands to registered handlers."""

    def __init__(self) -> None:
        self._handlers: dict[str, ControlHandler] = {}

    def register(self, name: str, handler: ControlHandler) -> None:
        self._handlers[name] = handler

    @property
    def commands(self) -> list[str]:
        return sorted(self._handlers)

    def handle(self, conn: Connection, header: AmsHeader, request: Request) -> bytes:
        if not isinstance(request, ReadWriteRequest):
            return encode_error(header.command, ADSERR_DEVICE_SRVNOTSUPP)
        if request.index_group != IG_COMMAND:
            return encode_data_response(ADSERR_DEVICE_INVALIDGRP, b"")
        code, answer = self._run(request.data)
        raw = json.dumps(answer).encode()
        if len(raw) > request.read_length:
            return encode_data_response(ADSERR_DEVICE_INVALIDSIZE, b"")
        return encode_data_response(code, raw)

    def _run(self, data: bytes) -> tuple[int, dict[str, Any]]:
        try:
            command = json.loads(data.decode())
            if not isinstance(command, dict) or not isinstance(command.get("cmd"), str):
                raise ValueError('expected a JSON object with a "cmd" string')
            handler = self._handlers.get(command["cmd"])
            if handler is None:
                raise ValueError(f"unknown command {command['cmd']!r}; known: {self.commands}")
            return 0, {"ok": True, "result": handler(command)}
        except (ValueError, TypeError, KeyError, RuntimeError) as exc:
            return ADSERR_DEVICE_INVALIDPARM, {"ok": False, "error": str(exc)}


class ControlClient:
    """Sends control commands to a served cell over its ADS TCP port (no pyads needed)."""

    def __init__(self, host: str, port: int, net_id: str, timeout_s: float = 10.0) -> None:
        self._target = parse_net_id(net_id)
        self._source = parse_net_id(CLIENT_NET_ID)
        self._sock = socket.create_connection((host, port), timeout=timeout_s)
        self._deframer = StreamDeframer()
        self._invoke_id = 0

    def close(self) -> None:
        self._sock.close()

    def __enter__(self) -> ControlClient:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()

    def call(self, cmd: str, **arguments: Any) -> Any:
        self._invoke_id += 1
        body = json.dumps({"cmd": cmd, **arguments}).encode()
        request = encode_request(ReadWriteRequest(IG_COMMAND, 0, MAX_ANSWER_BYTES, body))
        header = AmsHeader(
            self._target,
            PORT_CONTROL,
            self._source,
            CLIENT_PORT,
            Command.READ_WRITE,
            STATE_FLAGS_REQUEST,
            0,
            0,
            self._invoke_id,
        )
        self._sock.sendall(encode_packet(header, request))
        while True:
            chunk = self._sock.recv(65536)
            if not chunk:
                raise ControlError("the served cell closed the control connection")
            for _, frame in self._deframer.feed(chunk):
                packet = decode_packet(frame)
                if packet.header.invoke_id != self._invoke_id:
                    continue
                if packet.header.error_code:
                    raise ControlError(f"AMS error 0x{packet.header.error_code:X}")
                code, data = decode_data_response(packet.data)
                answer = json.loads(data.decode()) if data else {}
                if code or not answer.get("ok"):
                    raise ControlError(answer.get("error", f"ADS error 0x{code:X}"))
                return answer.get("result")
