"""``python -m fakes``: serve the simulated cell over ADS, or inject faults into a served one.

    python -m fakes serve --config config/sim.yaml [--host H] [--port P] [--net-id N]
                          [--speed realtime|N|max|stepped] [--project PLCPROJ] [--files DIR]
                          [--route NAME=NETID@HOST]... [--udp-port P|off] [--allow-remote]
    python -m fakes inject --port P [--host H] [--net-id N] COMMAND [ARG]

``serve`` prints exactly one line, ``listening HOST:PORT net-id NETID``, once it accepts
connections (``--port 0`` picks a free port), then runs until SIGINT/SIGTERM. ``--project``
serves a soft PLC project alone (no plant, no I/O map). The ADS file service of port 10000 keeps
its files under ``--files DIR`` (a temp dir per run by default); ``DIR/boot`` is the target's boot
folder (``fakes.boot``): seeded with the configured project's tree when it holds no project,
booted instead of the configured project when it does. A TwinCAT restart over ADS (system port
10000: write_control RECONFIG, then RESET) compiles and runs the boot folder's sources, as
``cellctl deploy`` does it; sources that do not load are refused and the old program runs on.
``inject`` sends one control command (drop, delay MS, freeze-sensor, corrupt-sensor, drive-fault
AXIS, shift-surface MM, estop, clear-faults, step N, stats, overruns, state, fail-write N,
fail-rename N) and prints its JSON answer; ``overruns`` lists the PLC task's latest late cycles
as [due, began, ended] on the machine's monotonic clock (ns).

Routes (``--route``, ``ads.routes``) make the target serve the listed clients only, as a TwinCAT
router does; without any, loopback clients are served. Binding another address than loopback
needs ``--allow-remote`` and prints a warning. The UDP service (discovery, add-route with the
credentials of ``CELLCTL_SIM_ROUTE_USER``/``CELLCTL_SIM_ROUTE_PASSWORD``) listens on
``--udp-port`` (48899; a free port when ``--port 0``); its address is in ``inject stats``.

User errors (a missing or malformed file, a bad option) end in one line on stderr and exit
status 2; ``--debug`` adds the traceback.
"""

from __future__ import annotations

import argparse
import gc
import json
import signal
import sys
import threading
import traceback
from pathlib import Path
from typing import Any, NoReturn, TextIO, cast

from fakes.ads.control import ControlClient, ControlError
from fakes.ads.priority import NICE_STEPS, raise_nice
from fakes.ads.server import DEFAULT_NET_ID
from fakes.serve import CellTarget, OptionsError, ServiceOptions
from fakes.softplc.errors import PlcLoadError

SWITCH_INTERVAL_S = 0.0002

# command -> name of its single argument (None: takes none)
INJECT_ARGS: dict[str, str | None] = {
    "drop": None,
    "delay": "ms",
    "freeze-sensor": None,
    "corrupt-sensor": None,
    "drive-fault": "axis",
    "shift-surface": "mm",
    "estop": None,
    "clear-faults": None,
    "step": "cycles",
    "stats": None,
    "overruns": None,
    "state": None,
    "fail-write": "count",
    "fail-rename": "count",
}


class UserError(Exception):
    """A mistake on the command line or in a file it names: one line, exit status 2."""


class _Parser(argparse.ArgumentParser):
    """argparse, but a usage error is one line (and still exit status 2)."""

    def error(self, message: str) -> NoReturn:
        self.exit(2, f"{self.prog}: {message} (see {self.prog} --help)\n")


def _one_line(message: str) -> str:
    """A multi-line message (YAML's, with its caret lines) joined into one line."""
    parts = [line.strip() for line in message.splitlines()]
    return "; ".join(p for p in parts if p and set(p) != {"^"})


def _options(config: Path | None) -> ServiceOptions:
    """The ``ads:``/``clock:`` sections of the sim.yaml (defaults without one)."""
    if config is None:
        return ServiceOptions()
    from fakes.config import ConfigError, load_sim

    try:
        sim = load_sim(config)
    except OSError as exc:
        raise UserError(f"cannot read {config}: {exc.strerror or exc}") from exc
    except ConfigError as exc:
        raise UserError(str(exc)) from exc
    try:
        return ServiceOptions.from_sections(sim.ads, sim.clock, str(config))
    except OptionsError as exc:
        raise UserError(str(exc)) from exc


def _configured_project(args: argparse.Namespace) -> Path:
    """The .plcproj the command line or the sim.yaml names."""
    if args.project is not None:
        return Path(args.project)
    if args.config is None:
        raise UserError("serve needs --config config/sim.yaml (or --project PLCPROJ)")
    from fakes.config import ConfigError, load_sim

    try:
        return load_sim(args.config).plc_project
    except ConfigError as exc:
        raise UserError(str(exc)) from exc


def _build_target(args: argparse.Namespace, project: Path) -> Any:
    """The stepped target running ``project``: the composed cell, or the bare soft PLC with
    --project."""
    from fakes.softplc.runtime import load_project

    if args.project is not None:
        from fakes.serve import RuntimeTarget

        return RuntimeTarget(load_project(project))
    from fakes.cell import Cell
    from fakes.config import load_sim

    # The cell runs the tasks sim.yaml names (not the test task), whichever folder it boots.
    runtime = load_project(project, tasks=load_sim(args.config).plc_tasks)
    return CellTarget(Cell.from_config(args.config, runtime=runtime))


def _reload_target(files_root: Path, old: Any) -> Any:
    """A TwinCAT restart: the boot folder's program is loaded afresh (``fakes.boot``), the
    machine stays where it is.

    For the composed cell the new runtime is linked to the same plant (axes keep their
    positions, the surface its shift), as a restarted CX5130 finds its drives as they were.
    """
    from fakes.boot import boot_project
    from fakes.softplc.runtime import load_project

    if isinstance(old, CellTarget):
        from fakes.cell import Cell

        cell = old.cell
        runtime = load_project(boot_project(files_root), tasks=cell.config.plc_tasks)
        return CellTarget(Cell(runtime, cell.plant, cell.io_map, config=cell.config))
    from fakes.serve import RuntimeTarget

    return RuntimeTarget(load_project(boot_project(files_root)))


class _CurrentStderr:
    """Whatever ``sys.stderr`` is when a line is written (not when logging was set up)."""

    def write(self, text: str) -> int:
        return sys.stderr.write(text)

    def flush(self) -> None:
        sys.stderr.flush()


def _log_to_stderr() -> None:
    # stdout carries exactly one line, the listening line, which callers parse.
    import structlog

    structlog.configure(logger_factory=structlog.PrintLoggerFactory(cast(TextIO, _CurrentStderr())))


def serve(args: argparse.Namespace) -> int:
    from fakes.ads.native import poll_window_ns
    from fakes.serve import CellService

    try:
        options = _options(args.config).override(
            args.host,
            args.port,
            args.net_id,
            args.speed,
            udp_port=args.udp_port,
            routes=args.route,
            allow_remote=args.allow_remote or None,
        )
        options.check_bind()
        poll_window_ns()  # a malformed CELLCTL_ADS_POLL_US is told before the program loads
    except (OptionsError, ValueError) as exc:
        raise UserError(str(exc)) from exc
    if options.allow_remote:
        print(
            f"serve: WARNING: --allow-remote: listening on {options.host}, other machines are "
            f"served as the routes allow ({len(options.routes)} configured)",
            file=sys.stderr,
        )
    from fakes.boot import BootFolderError, boot_dir, find_project, seed

    files_root: Path | None = args.files or options.files
    try:
        configured = _configured_project(args)
        booted = find_project(boot_dir(files_root)) if files_root is not None else None
        target = _build_target(args, booted or configured)
    except (OSError, ValueError, PlcLoadError) as exc:
        # Load errors (fakes.softplc, fakes.config) say file:line and what is wrong.
        where = f" (the boot project in {boot_dir(files_root)})" if booted and files_root else ""
        raise UserError(f"{exc}{where}") from exc
    _log_to_stderr()
    service = CellService.with_options(
        target,
        options,
        files_root=files_root,
        reload=lambda: _reload_target(service.files_root, service.target),
    )
    if booted is None:
        try:
            seed(service.files_root, configured)
        except (OSError, BootFolderError) as exc:
            service.stop()
            raise UserError(f"cannot seed the boot folder: {exc}") from exc
    # The PLC clock thread must get the interpreter soon after its sleep ends, not after a busy
    # ADS reader thread's full 5 ms default slice: that lateness would be an overrun.
    sys.setswitchinterval(SWITCH_INTERVAL_S)
    # The loaded program (millions of objects) is left out of the cyclic collector: its full
    # passes over them held the interpreter, and so the PLC, for 0.3-0.6 s.
    gc.freeze()
    stop = threading.Event()
    for signum in (signal.SIGINT, signal.SIGTERM):
        signal.signal(signum, lambda *_: stop.set())
    if args.exit_with_stdin is not None:
        _stop_when_stdin_closes(stop, args.exit_with_stdin)
    try:
        service.start()
    except OSError as exc:
        service.stop()
        where = f"{options.host}:{options.port} (or UDP {options.effective_udp_port})"
        raise UserError(f"cannot listen on {where}: {exc}") from exc
    try:
        print(service.listening_line(), flush=True)
        # This thread too takes the interpreter lock (each second): above the clients, as the
        # ADS threads, so that the OS does not preempt it while the PLC thread waits for it.
        raise_nice(NICE_STEPS)
        while not stop.wait(1.0):
            if service.clock.error is not None:
                print(f"PLC clock stopped: {service.clock.error!r}", file=sys.stderr)
                return 1
    finally:
        service.stop()
    return 0


def _stop_when_stdin_closes(stop: threading.Event, grace_s: float) -> None:
    """Stop ``grace_s`` after standard input closes (the parent that started us has exited,
    perhaps killed): the PLC keeps running meanwhile, so its heartbeat check can retract."""

    def watch() -> None:
        while sys.stdin.read(4096):
            pass
        stop.wait(grace_s)
        stop.set()

    threading.Thread(target=watch, name="stdin-watch", daemon=True).start()


def inject(args: argparse.Namespace) -> int:
    wanted = INJECT_ARGS[args.command]
    arguments: dict[str, Any] = {}
    if wanted is not None:
        if args.arg is None:
            raise UserError(f"{args.command} needs {wanted.upper()}")
        try:
            arguments[wanted] = float(args.arg) if wanted in ("ms", "mm") else int(args.arg)
        except ValueError as exc:
            kind = "a number" if wanted in ("ms", "mm") else "an integer"
            raise UserError(f"{args.command}: {wanted.upper()} must be {kind}") from exc
    elif args.arg is not None:
        raise UserError(f"{args.command} takes no argument, got {args.arg!r}")
    net_id = args.net_id or _options(args.config).net_id
    try:
        client = ControlClient(args.host, args.port, net_id)
    except OSError as exc:
        raise UserError(
            f"cannot reach a served cell at {args.host}:{args.port} ({exc.strerror or exc}); "
            "check --port against the serve line 'listening HOST:PORT'"
        ) from exc
    try:
        with client:
            print(json.dumps(client.call(args.command, **arguments)))
    except (ControlError, OSError) as exc:
        print(f"inject {args.command}: {exc}", file=sys.stderr)
        return 1
    return 0


def main(argv: list[str] | None = None) -> int:
    parser = _Parser(prog="python -m fakes", description=__doc__.split("\n")[0])
    parser.add_argument("--debug", action="store_true", help="show tracebacks of errors")
    sub = parser.add_subparsers(dest="action", required=True, parser_class=_Parser)
    p_serve = sub.add_parser("serve", help="serve the simulated cell over ADS")
    p_serve.add_argument("--debug", action="store_true", default=argparse.SUPPRESS)
    p_serve.add_argument("--config", type=Path, help="config/sim.yaml")
    p_serve.add_argument("--project", type=Path, help="serve this .plcproj alone (no plant)")
    p_serve.add_argument(
        "--files",
        type=Path,
        help="directory behind the ADS file service; DIR/boot is the boot folder the target "
        "boots and deploys replace (default: a temp dir per run)",
    )
    p_serve.add_argument("--host", help="bind address (default 127.0.0.1)")
    p_serve.add_argument("--port", type=int, help="TCP port (0 picks a free one)")
    p_serve.add_argument("--net-id", help=f"AMS NetId of the target (default {DEFAULT_NET_ID})")
    p_serve.add_argument(
        "--speed", help="realtime | N | max | stepped (default: clock.speed, else realtime)"
    )
    p_serve.add_argument(
        "--route",
        action="append",
        metavar="NAME=NETID@HOST",
        help="serve this client (repeatable); with routes, clients without one are refused",
    )
    p_serve.add_argument(
        "--udp-port", help="discovery/add-route UDP port (48899; 0 a free one; off: none)"
    )
    p_serve.add_argument(
        "--allow-remote",
        action="store_true",
        help="allow --host to be a non-loopback address (serves other machines)",
    )
    p_serve.add_argument(
        "--exit-with-stdin",
        type=float,
        metavar="GRACE_S",
        help="stop GRACE_S seconds after standard input closes (for a parent process)",
    )
    p_inject = sub.add_parser("inject", help="send a fault/control command to a served cell")
    p_inject.add_argument("--debug", action="store_true", default=argparse.SUPPRESS)
    p_inject.add_argument("--port", type=int, required=True, help="the served cell's TCP port")
    p_inject.add_argument("--host", default="127.0.0.1")
    p_inject.add_argument("--net-id", help="the served cell's AMS NetId")
    p_inject.add_argument("--config", type=Path, help="read the NetId from this sim.yaml")
    p_inject.add_argument("command", choices=sorted(INJECT_ARGS))
    p_inject.add_argument("arg", nargs="?")
    args = parser.parse_args(argv)
    try:
        return serve(args) if args.action == "serve" else inject(args)
    except UserError as exc:
        if args.debug:
            traceback.print_exc()
        print(f"{args.action}: {_one_line(str(exc))}", file=sys.stderr)
        return 2


if __name__ == "__main__":
    sys.exit(main())
