"""``cellctl sensor info | bias | stream``: the ATI Net F/T on the bench, straight over its network.

Talks to the box (or to ``python -m fakes.netft``) through ``drivers.netft``: calibration from
``http://HOST:HTTP_PORT/netftapi2.xml``, RDT over UDP ``HOST:RDT_PORT``. Every command sends *stop*
when it ends, Ctrl-C included. ``stream`` ends with one summary line (records, rate, mean force,
loss); it exits 1 when a record reported an error status (saturation first), 0 otherwise. With
``--log FILE`` every record also goes to an MCAP log on ``/sensor/wrench`` (the pass log's schema
family, ``cellctl.logbook.wrench``), with the summary as events and diagnostics; writes only FILE.
"""

from __future__ import annotations

import argparse
import json
import time
from collections.abc import Callable, Iterator
from contextlib import contextmanager
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from cellctl.errors import UserError
from drivers.netft import (
    HTTP_PORT,
    RDT_PORT,
    Calibration,
    NetFtClient,
    NetFtError,
    Reading,
    StatusKind,
)

ORDER = 80
BIAS_CHECK_RECORDS = 100  # records averaged after a bias to show what is left
INFO_TIMEOUT_S = 1.0  # how long to wait for the one record of `info`
DEFAULT_RDT_RATE_HZ = 1000.0  # the box's output rate when netftapi2.xml does not give it


class SensorError(UserError):
    """The Net F/T cannot be reached or answers something that is not a Net F/T."""


def register(sub: Any) -> None:
    parser = sub.add_parser("sensor", help="the ATI Net F/T: info, bias, stream")
    verbs = parser.add_subparsers(dest="sensor_command", metavar="VERB", required=True)

    def common(p: argparse.ArgumentParser) -> None:
        p.add_argument("--host", required=True, help="the Net F/T's address")
        p.add_argument("--rdt-port", type=_port, default=RDT_PORT, help="RDT UDP port (49152)")
        p.add_argument("--http-port", type=_port, default=HTTP_PORT, help="HTTP port (80)")
        p.add_argument("--json", action="store_true", help="one JSON object on stdout")

    info = verbs.add_parser("info", help="calibration, units and one reading with its status")
    common(info)
    info.set_defaults(func=cmd_info)
    bias = verbs.add_parser("bias", help="zero the readings at the present load (software bias)")
    common(bias)
    bias.set_defaults(func=cmd_bias)
    stream = verbs.add_parser("stream", help="stream for a while, then summarise")
    common(stream)
    stream.add_argument("--seconds", type=_positive, default=5.0, help="how long (5)")
    stream.add_argument("--buffered", action="store_true", help="buffered RDT mode")
    stream.add_argument(
        "--log", type=Path, metavar="FILE.mcap", help="write every record to an MCAP log"
    )
    stream.set_defaults(func=cmd_stream)


def _port(text: str) -> int:
    try:
        value = int(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"a port is a number, got {text!r}") from None
    if not 1 <= value <= 65535:
        raise argparse.ArgumentTypeError(f"a port is within 1..65535, got {value}")
    return value


def _positive(text: str) -> float:
    try:
        value = float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected seconds, got {text!r}") from None
    if not value > 0.0:
        raise argparse.ArgumentTypeError(f"must be > 0, got {text}")
    return value


@contextmanager
def _client(args: argparse.Namespace) -> Iterator[NetFtClient]:
    """A client with its calibration read; driver errors become one-line user errors."""
    where = f"Net F/T {args.host} (RDT {args.rdt_port}, HTTP {args.http_port})"
    try:
        with NetFtClient(args.host, args.rdt_port, args.http_port) as client:
            client.read_calibration()
            yield client
    except NetFtError as exc:
        raise SensorError(f"{where}: {exc}") from exc


@dataclass
class Summary:
    records: int = 0
    sum_force_n: list[float] = field(default_factory=lambda: [0.0, 0.0, 0.0])
    by_status: dict[str, int] = field(default_factory=dict)
    first_bad: str = ""

    def add(self, r: Reading) -> None:
        self.records += 1
        for i in range(3):
            self.sum_force_n[i] += r.force_n[i]
        kind = r.status.kind.value
        self.by_status[kind] = self.by_status.get(kind, 0) + 1
        if not r.status.ok and not self.first_bad:
            self.first_bad = f"record {r.rdt_sequence}: {r.status.describe()}"

    def mean_force_n(self) -> list[float]:
        return [s / self.records if self.records else 0.0 for s in self.sum_force_n]

    @property
    def errors(self) -> int:
        return sum(self.by_status.get(k.value, 0) for k in (StatusKind.SATURATED, StatusKind.ERROR))


def _collect(
    client: NetFtClient,
    count: int,
    timeout_s: float,
    keep: Callable[[list[Reading]], None] | None = None,
) -> Summary:
    summary = Summary()
    deadline = time.monotonic() + timeout_s
    while summary.records < count and time.monotonic() < deadline:
        batch = client.receive(max(0.01, deadline - time.monotonic()))
        for r in batch or []:
            summary.add(r)
        if batch and keep is not None:
            keep(list(batch))
    return summary


class WrenchLog:
    """``--log``: the records of a stream as ``/sensor/wrench`` messages of an MCAP log."""

    def __init__(self, path: Path, args: argparse.Namespace, cal: Calibration) -> None:
        from cellctl.logbook import LogWriter
        from cellctl.logbook.wrench import WrenchClock

        rate = cal.rdt_rate_hz or DEFAULT_RDT_RATE_HZ
        sensor = {"host": args.host, "rdt_port": str(args.rdt_port), "serial": cal.serial or "",
                  "counts_per_force": repr(cal.counts_per_force), "force_unit": cal.force_unit,
                  "counts_per_torque": repr(cal.counts_per_torque),
                  "torque_unit": cal.torque_unit, "rdt_rate_hz": repr(rate),
                  "rdt_rate_from": "netftapi2.xml" if cal.rdt_rate_hz else "assumed",
                  "mode": "buffered" if args.buffered else "real-time"}  # fmt: skip
        meta = {"cell": {"command": "sensor stream"}, "sensor": sensor}
        self.writer = LogWriter(path, metadata=meta, state_names={}, wrench=True)
        self.clock = WrenchClock(rate)
        self.anchor_ns: int | None = None  # wall time of the first record's arrival

    def __call__(self, batch: list[Reading]) -> None:
        now = time.time_ns()
        if self.anchor_ns is None:
            self.anchor_ns = now - max(0, time.monotonic_ns() - batch[0].received_ns)
        rows = self.clock.rows(batch)
        self.writer.write_wrench(rows, self.clock.log_ns(rows, self.anchor_ns), now)

    def close(self, summary: dict[str, Any], line: str) -> None:
        level = "error" if summary["first_error"] else "info"
        self.writer.write_event(level, line, "cellctl sensor")
        self.writer.write_diagnostics(
            {k: summary[k] for k in ("records", "rate_hz", "lost", "reordered", "duplicates")}
        )
        self.writer.close()


def cmd_info(args: argparse.Namespace) -> int:
    with _client(args) as client:
        cal = client.read_calibration()
        client.start(1)
        got = _collect(client, 1, INFO_TIMEOUT_S)
    if got.records == 0:
        raise SensorError(
            f"Net F/T {args.host}: HTTP answers but no RDT record came on UDP {args.rdt_port} "
            f"within {INFO_TIMEOUT_S} s (check --rdt-port and that no firewall drops UDP)"
        )
    out = {
        "serial": cal.serial,
        "counts_per_force": cal.counts_per_force,
        "counts_per_torque": cal.counts_per_torque,
        "force_unit": cal.force_unit,
        "torque_unit": cal.torque_unit,
        "rdt_rate_hz": cal.rdt_rate_hz,
        "rdt_buffer_size": cal.rdt_buffer_size,
        "force_n": got.mean_force_n(),
        "status": got.first_bad or "healthy",
    }
    if args.json:
        print(json.dumps(out))
    else:
        print(
            f"serial {cal.serial or '?'}; {cal.counts_per_force:g} counts/{cal.force_unit}, "
            f"{cal.counts_per_torque:g} counts/{cal.torque_unit}; "
            f"RDT {cal.rdt_rate_hz or '?'} Hz, {cal.rdt_buffer_size or '?'} records per datagram"
        )
        fx, fy, fz = got.mean_force_n()
        print(f"now Fx {fx:.3f} Fy {fy:.3f} Fz {fz:.3f} N; status {out['status']}")
    return 1 if got.errors else 0


def cmd_bias(args: argparse.Namespace) -> int:
    with _client(args) as client:
        client.stop()
        client.bias()  # unacknowledged: the records that follow show whether it took
        client.start(BIAS_CHECK_RECORDS)
        got = _collect(client, BIAS_CHECK_RECORDS, 2.0)
    if got.records == 0:
        raise SensorError(f"Net F/T {args.host}: bias sent, but no RDT record came back")
    mean = got.mean_force_n()
    if args.json:
        print(json.dumps({"records": got.records, "residual_force_n": mean}))
    else:
        print(
            f"bias set; residual mean over {got.records} records: "
            f"Fx {mean[0]:.3f} Fy {mean[1]:.3f} Fz {mean[2]:.3f} N"
        )
    return 1 if got.errors else 0


def cmd_stream(args: argparse.Namespace) -> int:
    log: WrenchLog | None = None
    with _client(args) as client:
        if args.log is not None:
            log = WrenchLog(args.log, args, client.calibration or client.read_calibration())
        client.start(0, buffered=args.buffered)
        t0 = time.monotonic()
        try:
            got = _collect(client, 1 << 62, args.seconds, log)
        except BaseException:
            if log is not None:  # Ctrl-C or a failure: what was received stays in the log
                log.writer.close()
            raise
        elapsed_s = time.monotonic() - t0
        client.stop()
        tracker = client.tracker
    rate_hz = got.records / elapsed_s if elapsed_s > 0 else 0.0
    mean = got.mean_force_n()
    out = {
        "records": got.records,
        "seconds": elapsed_s,
        "rate_hz": rate_hz,
        "mean_force_n": mean,
        "lost": tracker.lost,
        "reordered": tracker.reordered,
        "duplicates": tracker.duplicates,
        "status": got.by_status,
        "first_error": got.first_bad,
    }
    extra = f", {tracker.reordered} reordered, {tracker.duplicates} duplicates"
    if got.errors:
        extra += f"; {got.errors} records with error status, first {got.first_bad}"
    line = (
        f"{got.records} records, {rate_hz:.1f} Hz, mean Fx {mean[0]:.3f} Fy {mean[1]:.3f} "
        f"Fz {mean[2]:.3f} N, {tracker.lost} lost{extra}"
    )
    if log is not None:
        log.close(out, line)
        out["log"] = str(args.log)
    print(json.dumps(out) if args.json else line)
    if got.records == 0:
        raise SensorError(f"Net F/T {args.host}: no RDT record in {args.seconds:g} s")
    return 1 if got.errors else 0
