"""``cellctl``: the supervisor's command line (thin: parse, call the supervisor, print).

Global options: ``--debug`` (tracebacks), ``--log-json`` (structlog JSON lines on stderr instead
of the console renderer). Exit status: 0 ok, 1 the operation failed (fault, reject, missed
target), 2 a user error (one line on stderr), 130 interrupted.
"""

from __future__ import annotations

import argparse
import logging
import sys
from collections.abc import Sequence

import structlog

from cellctl.commands import command_modules
from cellctl.errors import CellError
from drivers.ads_session import set_adslib_logging
from drivers.errors import DeviceError

EXIT_USER_ERROR = 2
EXIT_INTERRUPTED = 130


def build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(
        prog="cellctl",
        description="Supervisor of the force-controlled machining cell (TwinCAT 3 over ADS).",
    )
    parser.add_argument("--debug", action="store_true", help="show tracebacks and debug logs")
    parser.add_argument(
        "--log-json", action="store_true", help="log as JSON lines on stderr (for machines)"
    )
    sub = parser.add_subparsers(dest="command", metavar="COMMAND", required=True)
    for module in command_modules():
        module.register(sub)
    return parser


def configure_logging(*, debug: bool, log_json: bool) -> None:
    """structlog to stderr: a console renderer for people, JSON lines with ``--log-json``."""
    level = logging.DEBUG if debug else logging.INFO
    renderer: structlog.typing.Processor = (
        structlog.processors.JSONRenderer()
        if log_json
        else structlog.dev.ConsoleRenderer(colors=sys.stderr.isatty())
    )
    structlog.configure(
        processors=[
            structlog.contextvars.merge_contextvars,
            structlog.processors.add_log_level,
            structlog.processors.TimeStamper(fmt="iso", utc=True),
            renderer,
        ],
        wrapper_class=structlog.make_filtering_bound_logger(level),
        logger_factory=structlog.PrintLoggerFactory(file=sys.stderr),
        cache_logger_on_first_use=False,
    )


def main(argv: Sequence[str] | None = None) -> int:
    parser = build_parser()
    args = parser.parse_args(argv)
    configure_logging(debug=args.debug, log_json=args.log_json)
    set_adslib_logging(args.debug)
    try:
        status: int = args.func(args)
    except (CellError, DeviceError) as exc:
        if args.debug:
            raise
        print(f"cellctl: error: {exc}", file=sys.stderr)
        return EXIT_USER_ERROR
    except KeyboardInterrupt:
        print("cellctl: interrupted", file=sys.stderr)
        return EXIT_INTERRUPTED
    return status
