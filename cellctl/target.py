"""Which cell the supervisor talks to, and the connection to it (ADS over TCP, always).

- ``--ads NETID@HOST[:PORT]``: that target directly;
- ``--target NAME``: a target of ``config/cell.yaml`` (NetId, host, local NetId, servo lag,
  stiffness range);
- ``--target sim`` (the default when neither is given and cell.yaml names no default): the
  simulated cell, started as a child process (``python -m fakes serve --port 0``) and stopped at
  the end. The supervisor talks ADS to it exactly as to a CX5130 and never imports ``fakes``.

At connect the PLC program's version (``GVL_Ads.sVersion``) is compared with the ``plc/`` sources
of this installation; a mismatch is refused unless ``--allow-version-mismatch`` is given.
"""

from __future__ import annotations

import argparse
import contextlib
import dataclasses
import os
import random
import re
import signal
import subprocess
import sys
import threading
from collections.abc import Iterator
from dataclasses import dataclass
from pathlib import Path
from typing import IO

import structlog

from cellctl.config import TargetConfig, load_cell_config, sim_target
from cellctl.contract import CellClient
from cellctl.declarations import load_declarations, plc_version
from cellctl.errors import CellError, UserError
from drivers.ads_session import AdsAddress, AdsSession, parse_address
from drivers.errors import DeviceError

log = structlog.get_logger(__name__)

REPO = Path(__file__).resolve().parent.parent
DEFAULT_SIM_CONFIG = REPO / "config" / "sim.yaml"
SIM_START_TIMEOUT_S = 240.0  # a fresh machine parses the PLC sources first (tens of seconds)
SIM_STOP_TIMEOUT_S = 10.0
SIM_ORPHAN_GRACE_S = 10.0
_LISTENING = re.compile(r"^listening (\S+):(\d+) net-id (\S+)\s*$")


class TargetError(CellError):
    """The target cannot be reached or is not the expected PLC program."""


@dataclass
class Target:
    """A resolved target: its configuration (physics for the pre-checks) and, once known, where
    it listens. ``config`` is None for a bare ``--ads`` address (no physics known)."""

    name: str
    address: AdsAddress | None  # None for a simulated cell until it listens
    config: TargetConfig | None = None
    sim_speed: str | None = None

    @property
    def sim(self) -> bool:
        return self.config is not None and self.config.sim

    @property
    def sim_config(self) -> Path:
        if self.config is not None and self.config.sim_config is not None:
            return self.config.sim_config
        return DEFAULT_SIM_CONFIG

    @property
    def local_net_id(self) -> str | None:
        return self.config.local_net_id if self.config is not None else None


def add_target_options(parser: argparse.ArgumentParser) -> None:
    """The options every command that talks to a cell takes."""
    group = parser.add_argument_group("target")
    where = group.add_mutually_exclusive_group()
    where.add_argument(
        "--target", metavar="NAME", help="a target of config/cell.yaml, or 'sim' (the default)"
    )
    where.add_argument("--ads", metavar="NETID@HOST[:PORT]", help="an ADS target directly")
    group.add_argument("--cell-config", type=Path, metavar="FILE", help="instead of cell.yaml")
    group.add_argument(
        "--sim-config", type=Path, metavar="FILE", help=f"for --target sim ({DEFAULT_SIM_CONFIG})"
    )
    group.add_argument(
        "--speed", help="for --target sim: realtime | N (x real time) | max (default realtime)"
    )
    group.add_argument(
        "--allow-version-mismatch",
        action="store_true",
        help="talk to a PLC program whose sVersion differs from plc/",
    )


def resolve(args: argparse.Namespace) -> Target:
    """The target the arguments name (``--ads``, ``--target``, cell.yaml's default, or sim)."""
    speed = getattr(args, "speed", None)
    if getattr(args, "ads", None):
        try:
            address = parse_address(args.ads)
        except ValueError as exc:
            raise UserError(str(exc)) from None
        return Target(str(address), address)
    cell = load_cell_config(getattr(args, "cell_config", None))
    name = getattr(args, "target", None) or cell.default_target_name
    config = cell.target(name)
    sim_file = getattr(args, "sim_config", None)
    if config.sim:
        path = Path(sim_file) if sim_file else (config.sim_config or DEFAULT_SIM_CONFIG)
        if not path.is_file():
            raise UserError(f"--sim-config {path}: no such file")
        if sim_file:  # servo lag and stiffness range of the plant that file composes
            config = dataclasses.replace(sim_target(name, path), preset=config.preset)
        return Target(name, None, config, sim_speed=speed)
    if sim_file or speed:
        raise UserError(f"--sim-config and --speed are for a simulated target, not {name!r}")
    assert config.net_id is not None and config.host is not None
    return Target(name, AdsAddress(config.net_id, config.host, config.port), config)


# ---- the simulated cell as a child process -------------------------------------------------------
class SimulatedCell:
    """``python -m fakes serve`` as a child process, with its own NetId, stopped on exit."""

    def __init__(self, config: Path, speed: str | None = None) -> None:
        self.config = config
        self.speed = speed
        self.net_id = f"10.{os.getpid() % 250}.{random.randrange(250)}.{random.randrange(250)}.1.1"
        self.process: subprocess.Popen[str] | None = None
        self.address: AdsAddress | None = None
        self._stderr_tail: list[str] = []

    def __enter__(self) -> SimulatedCell:
        self.start()
        return self

    def __exit__(self, *exc: object) -> None:
        self.stop()

    def start(self) -> AdsAddress:
        command = [sys.executable, "-m", "fakes", "serve", "--config", str(self.config)]
        # The child outlives a killed supervisor by SIM_ORPHAN_GRACE_S, so that the PLC's own
        # heartbeat check retracts the tool before the simulated cell stops.
        command += ["--port", "0", "--net-id", self.net_id]
        command += ["--exit-with-stdin", str(SIM_ORPHAN_GRACE_S)]
        if self.speed:
            command += ["--speed", self.speed]
        log.info("starting the simulated cell", config=str(self.config), speed=self.speed)
        self.process = subprocess.Popen(
            command,
            stdin=subprocess.PIPE,
            stdout=subprocess.PIPE,
            stderr=subprocess.PIPE,
            text=True,
            start_new_session=True,  # Ctrl-C reaches the supervisor only; it stops the child
        )
        assert self.process.stdout is not None and self.process.stderr is not None
        threading.Thread(target=self._drain, args=(self.process.stderr,), daemon=True).start()
        line = _read_line(self.process.stdout, SIM_START_TIMEOUT_S)
        m = _LISTENING.match(line or "")
        if m is None:
            self.stop()
            tail = " | ".join(self._stderr_tail[-3:]) or "no output"
            raise TargetError(f"the simulated cell did not start ({tail})")
        self.address = AdsAddress(m.group(3), m.group(1), int(m.group(2)))
        log.info("simulated cell listening", address=str(self.address))
        return self.address

    def _drain(self, stream: IO[str]) -> None:
        for text in stream:
            self._stderr_tail = [*self._stderr_tail[-19:], text.strip()]

    def stop(self) -> None:
        p, self.process = self.process, None
        if p is None or p.poll() is not None:
            return
        p.send_signal(signal.SIGTERM)
        try:
            p.wait(SIM_STOP_TIMEOUT_S)
        except subprocess.TimeoutExpired:
            p.kill()
            p.wait()


def _read_line(stream: IO[str], timeout_s: float) -> str | None:
    """One line from a child's stdout, or None after ``timeout_s`` or at its end."""
    box: list[str] = []
    reader = threading.Thread(target=lambda: box.append(stream.readline()), daemon=True)
    reader.start()
    reader.join(timeout_s)
    return box[0] if box else None


# ---- connecting ----------------------------------------------------------------------------------
def resolve_started(args: argparse.Namespace, stack: contextlib.ExitStack) -> Target:
    """Resolve the target; a simulated one is started now and stopped when ``stack`` closes."""
    target = resolve(args)
    if target.sim:
        sim = stack.enter_context(SimulatedCell(target.sim_config, target.sim_speed))
        target.address = sim.address
    return target


@dataclass
class Connection:
    """An open session to the cell's PLC and the contract client over it."""

    target: Target
    session: AdsSession
    client: CellClient
    plc_version: str


@contextlib.contextmanager
def connect(args: argparse.Namespace) -> Iterator[Connection]:
    """Resolve, start the simulated cell if needed, open the session, check the version."""
    with contextlib.ExitStack() as stack:
        target = resolve_started(args, stack)
        assert target.address is not None
        try:
            session = stack.enter_context(
                AdsSession(target.address, local_net_id=target.local_net_id)
            )
        except DeviceError as exc:
            raise TargetError(f"target {target.name}: {exc}") from exc
        # The wire layout is the target's; the meaning of enum members (their declared
        # comments, for messages in words) comes from the plc/ declarations.
        declared = load_declarations()
        for name, enum in session.types.enums.items():
            if name in declared.enums:
                enum.comments.update(declared.enums[name].comments)
        client = CellClient(session, session.types)
        version = client.version()
        wanted = plc_version()
        if version != wanted:
            if not getattr(args, "allow_version_mismatch", False):
                raise TargetError(
                    f"target {target.name} runs PLC program version {version!r}, plc/ here is "
                    f"{wanted!r}: deploy plc/ first, or pass --allow-version-mismatch"
                )
            log.warning("PLC version mismatch allowed", target=version, expected=wanted)
        yield Connection(target, session, client, version)
