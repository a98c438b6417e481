"""A minimal AMS client on a plain socket (built on the codec) for frame-level tests."""

from __future__ import annotations

import socket

from fakes.ads.codec import (
    AmsHeader,
    AmsPacket,
    Request,
    StreamDeframer,
    decode_packet,
    encode_packet,
    encode_request,
    parse_net_id,
)
from fakes.ads.constants import STATE_FLAGS_REQUEST

SOURCE_NET_ID = parse_net_id("10.9.8.7.1.1")
SOURCE_PORT = 40001


class RawClient:
    def __init__(
        self,
        address: tuple[str, int],
        net_id: str,
        timeout_s: float = 5.0,
        source_host: str | None = None,
    ) -> None:
        source = None if source_host is None else (source_host, 0)
        self.sock = socket.create_connection(address, timeout=timeout_s, source_address=source)
        self.target = parse_net_id(net_id)
        self.deframer = StreamDeframer()
        self.invoke_id = 0
        self.pending: list[AmsPacket] = []

    def close(self) -> None:
        self.sock.close()

    def frame(
        self, ams_port: int, command: int, request: Request, target: bytes | None = None
    ) -> bytes:
        self.invoke_id += 1
        header = AmsHeader(
            target or self.target,
            ams_port,
            SOURCE_NET_ID,
            SOURCE_PORT,
            command,
            STATE_FLAGS_REQUEST,
            0,
            0,
            self.invoke_id,
        )
        return encode_packet(header, encode_request(request))

    def receive(self) -> AmsPacket:
        while not self.pending:
            chunk = self.sock.recv(65536)
            if not chunk:
                raise ConnectionError("server closed the connection")
            self.pending += [decode_packet(body) for _, body in self.deframer.feed(chunk)]
        return self.pending.pop(0)

    def request(
        self, ams_port: int, command: int, request: Request, target: bytes | None = None
    ) -> AmsPacket:
        self.sock.sendall(self.frame(ams_port, command, request, target))
        while True:
            packet = self.receive()
            if packet.header.invoke_id == self.invoke_id:
                return packet
