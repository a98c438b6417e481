"""``cellctl pass`` (one machining pass, logged) and ``cellctl record`` (the stream, no pass)."""

from __future__ import annotations

import argparse
import contextlib
import json
import signal
import sys
import time
from collections.abc import Iterator, Mapping
from pathlib import Path
from typing import Any

import structlog

from cellctl.commands.params import active_block, check
from cellctl.contract import ContractError
from cellctl.declarations import load_declarations
from cellctl.errors import UserError
from cellctl.logbook import LogSink
from cellctl.params import ParamBlock, parse_assignments
from cellctl.passrun import Recorder, run_pass
from cellctl.presets import load_preset
from cellctl.progress import TerminalProgress
from cellctl.stream import SampleStream
from cellctl.target import Connection, add_target_options, connect

ORDER = 30
log = structlog.get_logger(__name__)


def register(sub: argparse._SubParsersAction[argparse.ArgumentParser]) -> None:
    p = sub.add_parser(
        "pass",
        help="run one machining pass: arm, approach, contact, traverse, retract",
        description=(
            "Commit the parameter block (a preset and overrides), arm, run one pass with the "
            "heartbeat going and every sample logged, then print the contact metrics. Ctrl-C "
            "requests RETRACT and waits for it; a second Ctrl-C requests STOP. Exit status 0 when "
            "the pass ended in IDLE without a fault, 1 on a fault or reject, 130 when interrupted."
        ),
    )
    add_target_options(p)
    p.add_argument(
        "--preset",
        help="a parameter preset of config/presets/ (default: the target's preset in cell.yaml)",
    )
    p.add_argument("--force", type=float, metavar="N", help="desired contact force [N]")
    p.add_argument(
        "--set",
        action="append",
        metavar="NAME=VALUE",
        help="any other ST_Params field for this pass (repeatable), e.g. fTraverseFeed=0.01",
    )
    p.add_argument(
        "--traverse-length", type=float, metavar="MM", help="traverse length [mm] (0: no traverse)"
    )
    p.add_argument(
        "--dwell",
        type=float,
        default=2.0,
        metavar="S",
        help="without a traverse: seconds in contact before RETRACT (default 2)",
    )
    p.add_argument(
        "--timeout",
        type=float,
        default=120.0,
        metavar="S",
        help="RETRACT when the pass takes longer (default 120 s)",
    )
    add_log_options(p)
    p.add_argument("--json", action="store_true", help="print the result as one JSON object")
    p.set_defaults(func=run_pass_command)

    r = sub.add_parser(
        "record",
        help="log the sample stream for a while, without a pass",
        description="Read the PLC's sample ring for --seconds and write it to an MCAP log.",
    )
    add_target_options(r)
    r.add_argument("--seconds", type=float, required=True, metavar="S", help="how long")
    add_log_options(r, required=True)
    r.add_argument("--json", action="store_true", help="print the result as one JSON object")
    r.set_defaults(func=run_record)


def add_log_options(p: argparse.ArgumentParser, *, required: bool = False) -> None:
    p.add_argument(
        "--log",
        type=Path,
        required=required,
        metavar="FILE.mcap",
        help="write every sample and event to this MCAP log",
    )
    p.add_argument(
        "--live",
        action="store_true",
        help="also serve the channels on a Foxglove WebSocket on 127.0.0.1",
    )
    p.add_argument(
        "--live-port",
        type=int,
        default=8765,
        metavar="PORT",
        help="port of the live view (default 8765)",
    )


def pass_block(conn: Connection, args: argparse.Namespace) -> ParamBlock:
    """The block of the pass: the preset's (or the active one) with the command line's
    overrides, checked on this side first (nothing is written when a check fails)."""
    preset = args.preset or (conn.target.config.preset if conn.target.config else None)
    block = load_preset(preset, load_declarations()).block if preset else active_block(conn)
    overrides: dict[str, Any] = {}
    if args.force is not None:
        overrides["fForceDesired"] = args.force
    if args.traverse_length is not None:
        overrides["fTraverseLength"] = args.traverse_length / 1000.0
    overrides.update(parse_assignments(args.set or [], block))
    block = block.with_values(overrides, where="--")
    check(conn, block)
    return block


def metadata(
    conn: Connection,
    args: argparse.Namespace,
    extra: Mapping[str, str],
    params: Mapping[str, Any] | None = None,
) -> dict[str, dict[str, str]]:
    """The log's metadata: the target, the PLC version, the preset and the parameter block."""
    if params is None:
        params = conn.client.params(active=True)
    return {
        "cell": {
            "target": conn.target.name,
            "address": str(conn.target.address),
            "plc_version": conn.plc_version,
            "preset": getattr(args, "preset", None) or "",
            "sim": str(conn.target.sim).lower(),
            "sim_config": str(conn.target.sim_config) if conn.target.sim else "",
            **extra,
        },
        "params": {k: str(v) for k, v in params.items()},
    }


@contextlib.contextmanager
def open_sink(
    conn: Connection, args: argparse.Namespace, meta: Mapping[str, Mapping[str, str]]
) -> Iterator[LogSink | None]:
    """The MCAP writer (--log) and the live view (--live), or None when neither is asked."""
    sinks: list[LogSink] = []
    state_names = {v: k for k, v in conn.client.types.enum("E_CellState").values.items()}
    with contextlib.ExitStack() as stack:
        if args.log is not None:
            from cellctl.logbook import LogWriter

            args.log.parent.mkdir(parents=True, exist_ok=True)
            sinks.append(
                stack.enter_context(LogWriter(args.log, metadata=meta, state_names=state_names))
            )
        if args.live:
            from cellctl.live import LiveView

            live = LiveView(port=args.live_port, state_names=state_names)
            stack.callback(live.close)
            log.info("live view: open it in Foxglove (Open connection)", url=live.url)
            sinks.append(live)
        if not sinks:
            yield None
        elif len(sinks) == 1:
            yield sinks[0]
        else:
            from cellctl.logbook import Tee

            yield Tee(*sinks)


def _sigterm_as_interrupt() -> None:
    """SIGTERM (a service manager stopping us) ends the pass like Ctrl-C: retract, close the log."""

    def handler(*_: object) -> None:
        raise KeyboardInterrupt

    signal.signal(signal.SIGTERM, handler)


def run_pass_command(args: argparse.Namespace) -> int:
    _sigterm_as_interrupt()
    with connect(args) as conn:
        block = pass_block(conn, args)
        changes = block.to_plc()
        meta = metadata(conn, args, {"command": "pass"}, params=dict(block))
        with open_sink(conn, args, meta) as sink:
            stream = SampleStream(conn.session, conn.session.types)
            progress = TerminalProgress()
            try:
                report = run_pass(
                    conn.client,
                    stream,
                    sink,
                    progress,
                    changes=changes,
                    dwell_s=args.dwell,
                    timeout_s=args.timeout,
                    reconnects=lambda: conn.session.reconnects,
                )
            except ContractError as exc:
                if sink is not None:
                    sink.write_event("error", str(exc))
                print(f"cellctl: {exc}", file=sys.stderr)
                return 1
    result: dict[str, Any] = {
        "state": report.final_state,
        "fault": None if report.fault == "NONE" else report.fault,
        "interrupted": report.interrupted,
        "samples": report.received,
        "lost": report.lost,
        "reconnects": report.reconnects,
        "log": str(args.log) if args.log else None,
        "error": report.error,
    }
    m = report.metrics
    result.update(
        contact_time_s=m.contact_time_s if m else None,
        peak_force_n=m.peak_force_n if m else None,
        settle_after_contact_s=m.settle_after_contact_s if m else None,
        liftoffs=m.liftoffs if m else None,
        sustained_oscillation=m.sustained_oscillation if m else None,
    )
    if args.json:
        print(json.dumps(result))
    else:
        print(format_result(result))
    if report.interrupted:
        return 130
    return 0 if report.ok else 1


def format_result(r: Mapping[str, Any]) -> str:
    def num(v: Any, unit: str, fmt: str = ".3f") -> str:
        return "-" if v is None else f"{v:{fmt}} {unit}"

    osc = r["sustained_oscillation"]
    lines = [
        f"pass ended in {r['state']}"
        + (f" after fault {r['fault']}" if r["fault"] else "")
        + (" (interrupted)" if r["interrupted"] else ""),
        f"  contact time        {num(r['contact_time_s'], 's')}",
        f"  peak force          {num(r['peak_force_n'], 'N', '.2f')}",
        f"  settled after       {num(r['settle_after_contact_s'], 's')}",
        f"  lift-offs           {'-' if r['liftoffs'] is None else r['liftoffs']}",
        f"  sustained oscill.   {'-' if osc is None else osc}",
        f"  samples             {r['samples']} ({r['lost']} lost, {r['reconnects']} reconnects)",
    ]
    if r["log"]:
        lines.append(f"  log                 {r['log']}")
    if r["error"]:
        lines.append(f"  error               {r['error']}")
    return "\n".join(lines)


def run_record(args: argparse.Namespace) -> int:
    if args.seconds <= 0:
        raise UserError("--seconds must be > 0")
    _sigterm_as_interrupt()
    with connect(args) as conn:
        meta = metadata(conn, args, {"command": "record"})
        with open_sink(conn, args, meta) as sink:
            stream = SampleStream(conn.session, conn.session.types)
            recorder = Recorder(
                conn.client,
                stream,
                sink,
                heartbeat_period_s=0.0,
                keep=False,
                reconnects=lambda: conn.session.reconnects,
            )
            stream.start()
            end = time.monotonic() + args.seconds
            interrupted = False
            try:
                while time.monotonic() < end:
                    recorder.poll()
                    recorder.sleep()
            except KeyboardInterrupt:
                interrupted = True
            recorder.poll()
            recorder.diagnostics(time.monotonic())
    result = {
        "samples": stream.received,
        "lost": stream.lost,
        "log": str(args.log),
        "reconnects": conn.session.reconnects,
    }
    print(
        json.dumps(result)
        if args.json
        else f"recorded {stream.received} samples ({stream.lost} lost) to {args.log}"
    )
    return 130 if interrupted else 0
