"""Sum commands of the fake PLC port: many reads, writes or notifications in one request.

No I/O: runs the sub-requests through the port's own services (``PortServices``). Bounds: at
most 500 sub-requests (TwinCAT's documented limit; beyond, ADS 0x70B); an answer of at most
``MAX_RESPONSE_BYTES`` (0x705). A sum read's answer keeps every slot at its requested length,
so its size is known from the request and checked before anything is read or allocated.

Clients poll the same list again and again: a sum read of plain memory whose sub-reads all
succeeded is kept as one planned reader of all its ranges (``MAX_SUM_PLANS`` of them; the soft
PLC packs a list of scalars with one struct call), so the next identical request only reads.
"""

from __future__ import annotations

import struct
from collections.abc import Callable
from dataclasses import dataclass
from typing import Protocol

from fakes.ads import sums
from fakes.ads.codec import (
    AddNotificationRequest,
    AmsHeader,
    PayloadError,
    ReadRequest,
    ReadWriteRequest,
)
from fakes.ads.constants import (
    ADSERR_DEVICE_INVALIDDATA,
    ADSERR_DEVICE_INVALIDPARM,
    ADSERR_DEVICE_INVALIDSIZE,
    ADSIGRP_SUMUP_ADDDEVNOTE,
    ADSIGRP_SUMUP_DELDEVNOTE,
    ADSIGRP_SUMUP_READ,
    ADSIGRP_SUMUP_READWRITE,
    ADSIGRP_SUMUP_WRITE,
    MAX_SUM_REQUESTS,
)
from fakes.ads.transport import Connection
from fakes.softplc.tables import IG_INPUTS, IG_OUTPUTS, IG_PLC_MEMORY, ImageError

MEMORY_GROUPS = frozenset({IG_PLC_MEMORY, IG_INPUTS, IG_OUTPUTS})
SUM_GROUPS = frozenset(
    {
        ADSIGRP_SUMUP_READ,
        ADSIGRP_SUMUP_WRITE,
        ADSIGRP_SUMUP_READWRITE,
        ADSIGRP_SUMUP_ADDDEVNOTE,
        ADSIGRP_SUMUP_DELDEVNOTE,
    }
)
MAX_RESPONSE_BYTES = 8 * 1024 * 1024  # bound on one answer's data (sum read: all its slots)
MAX_SUM_PLANS = 256

_U32 = struct.Struct("<I")
_ZERO = _U32.pack(0)


class Refused(Exception):
    """A (sub-)request refused with an ADS code."""

    def __init__(self, code: int) -> None:
        super().__init__(code)
        self.code = code


def count_of(count: int) -> int:
    """The sub-request count of a sum command, refused (0x70B) beyond TwinCAT's 500."""
    if count > MAX_SUM_REQUESTS:
        raise Refused(ADSERR_DEVICE_INVALIDPARM)
    return count


class PortServices(Protocol):
    """What the sum commands need of the PLC port (each raises ``Refused``)."""

    def read(self, conn: Connection, req: ReadRequest) -> bytes: ...

    def memory_read(self, ig: int, io: int, length: int) -> bytes: ...

    def batch_reader(self, items: list[tuple[int, int, int]]) -> Callable[[], bytes]: ...

    def read_write(self, conn: Connection, header: AmsHeader, req: ReadWriteRequest) -> bytes: ...

    def write_code(self, conn: Connection, ig: int, io: int, data: bytes) -> int: ...

    def add_notification(
        self, conn: Connection, header: AmsHeader, req: AddNotificationRequest
    ) -> tuple[int, int]: ...

    def delete_notification(self, conn: Connection, handle: int) -> int: ...


@dataclass(frozen=True)
class _SumPlan:
    codes: bytes  # every sub-result 0
    read: Callable[[], bytes]  # every sub-read's bytes, each exactly its length
    answer_bytes: int


class SumCommands:
    def __init__(self, port: PortServices) -> None:
        self._port = port
        self._plans: dict[tuple[int, bytes], _SumPlan] = {}

    def clear(self) -> None:
        self._plans.clear()

    def handle(
        self, conn: Connection, header: AmsHeader, ig: int, io: int, data: bytes, read_length: int
    ) -> bytes:
        """The answer data of sum command ``ig`` with ``io`` sub-requests."""
        port = self._port
        try:
            if ig == ADSIGRP_SUMUP_READ:
                return self.read(conn, io, data, read_length)
            if ig == ADSIGRP_SUMUP_WRITE:
                items = sums.decode_sum_write(data, count_of(io))
                return b"".join(_U32.pack(port.write_code(conn, g, o, d)) for g, o, d in items)
            if ig == ADSIGRP_SUMUP_READWRITE:
                return self._read_write(conn, header, io, data)
            if ig == ADSIGRP_SUMUP_ADDDEVNOTE:
                notes = sums.decode_sum_add_notifications(data, count_of(io))
                added = [port.add_notification(conn, header, note) for note in notes]
                return b"".join(struct.pack("<II", result, handle) for result, handle in added)
            handles = sums.decode_sum_handles(data, count_of(io))
            return b"".join(_U32.pack(port.delete_notification(conn, h)) for h in handles)
        except PayloadError as exc:
            raise Refused(ADSERR_DEVICE_INVALIDDATA) from exc

    def read(self, conn: Connection, count: int, data: bytes, read_length: int) -> bytes:
        """A sum read's answer: every sub-result, then every slot at its requested length."""
        plan = self._plans.get((count, data))
        if plan is not None and plan.answer_bytes <= read_length:
            try:
                return plan.codes + plan.read()
            except ImageError:
                self._plans.clear()
        items = sums.decode_sum_read(data, count_of(count))
        answer_bytes = 4 * len(items) + sum(length for _, _, length in items)
        if answer_bytes > min(read_length, MAX_RESPONSE_BYTES):
            raise Refused(ADSERR_DEVICE_INVALIDSIZE)
        codes: list[bytes] = []
        blocks: list[bytes] = []
        for ig, io, length in items:
            try:
                if ig in MEMORY_GROUPS:  # the common case first: plain memory, exact length
                    block = self._port.memory_read(ig, io, length)
                else:
                    block = self._port.read(conn, ReadRequest(ig, io, length))
                code = 0
            except Refused as exc:
                block, code = b"", exc.code
            codes.append(_U32.pack(code))
            blocks.append(block if len(block) == length else block[:length].ljust(length, b"\0"))
        self._remember(count, data, items, codes, answer_bytes)
        return b"".join(codes) + b"".join(blocks)

    def _remember(
        self,
        count: int,
        data: bytes,
        items: list[tuple[int, int, int]],
        codes: list[bytes],
        answer_bytes: int,
    ) -> None:
        if any(code != _ZERO for code in codes) or any(
            ig not in MEMORY_GROUPS for ig, _, _ in items
        ):
            return
        if len(self._plans) >= MAX_SUM_PLANS:
            self._plans.clear()
        try:
            read = self._port.batch_reader(items)
        except Refused:
            return  # (the ranges were just read: only a reload in between gets here)
        self._plans[(count, bytes(data))] = _SumPlan(b"".join(codes), read, answer_bytes)

    def _read_write(self, conn: Connection, header: AmsHeader, count: int, data: bytes) -> bytes:
        items = sums.decode_sum_read_write(data, count_of(count))
        heads: list[bytes] = []
        blocks: list[bytes] = []
        total_bytes = 0
        for ig, io, read_length, write_data in items:
            try:
                request = ReadWriteRequest(ig, io, read_length, write_data)
                block = self._port.read_write(conn, header, request)
                code = 0
            except Refused as exc:
                block, code = b"", exc.code
            total_bytes += 8 + len(block)
            if total_bytes > MAX_RESPONSE_BYTES:  # each block is at most one symbol's size
                raise Refused(ADSERR_DEVICE_INVALIDSIZE)
            heads.append(struct.pack("<II", code, len(block)))
            blocks.append(block)
        return b"".join(heads) + b"".join(blocks)
