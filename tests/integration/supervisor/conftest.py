"""The supervisor end to end: ``cellctl`` as a user runs it, against ``python -m fakes serve``.

Both are separate processes talking real ADS over TCP on loopback, exactly as the supervisor
talks to a CX5130. Every served cell gets its own AMS NetId.
"""

from __future__ import annotations

import itertools
import json
import os
import re
import subprocess
import sys
import time
from collections.abc import Iterator
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import pytest

REPO = Path(__file__).resolve().parents[3]
SIM_CONFIG = REPO / "config" / "sim.yaml"
START_TIMEOUT_S = 240.0  # a cold machine parses the PLC sources first
COMMAND_TIMEOUT_S = 120.0
_LISTENING = re.compile(r"^listening (\S+):(\d+) net-id (\S+)$")
_ids = itertools.count(1)


SIM_PRESET = "guarded-paper-cell"  # sim.yaml composes the paper cell (servo lag 60 ms)
HARDWARE_PRESET = "low-force"


@dataclass
class ServedCell:
    """A running ``python -m fakes serve``."""

    process: subprocess.Popen[str]
    host: str
    port: int
    net_id: str
    preset: str = SIM_PRESET

    @property
    def ads(self) -> str:
        return f"{self.net_id}@{self.host}:{self.port}"

    @property
    def args(self) -> list[str]:
        """How ``cellctl`` names this target."""
        return ["--ads", self.ads]

    def inject(self, command: str, *arg: str) -> dict[str, Any]:
        out = subprocess.run(
            [sys.executable, "-m", "fakes", "inject", "--port", str(self.port),
             "--net-id", self.net_id, command, *arg],
            capture_output=True, text=True, timeout=COMMAND_TIMEOUT_S, check=True,
        )  # fmt: skip
        result: dict[str, Any] = json.loads(out.stdout)
        return result

    def stop(self) -> None:
        if self.process.poll() is None:
            self.process.terminate()
            try:
                self.process.wait(10)
            except subprocess.TimeoutExpired:
                self.process.kill()
                self.process.wait()


def serve(*extra: str, config: Path = SIM_CONFIG) -> ServedCell:
    net_id = f"10.{os.getpid() % 250}.{next(_ids)}.7.1.1"
    args = ["--config", str(config)] if "--project" not in extra else []
    process = subprocess.Popen(
        [sys.executable, "-m", "fakes", "serve", *args, "--port", "0", "--net-id", net_id, *extra],
        stdout=subprocess.PIPE, stderr=subprocess.DEVNULL, text=True, cwd=REPO,
    )  # fmt: skip
    assert process.stdout is not None
    deadline = time.monotonic() + START_TIMEOUT_S
    line = ""
    while time.monotonic() < deadline and process.poll() is None:
        line = process.stdout.readline().strip()
        if line:
            break
    m = _LISTENING.match(line)
    if m is None:
        process.kill()
        raise RuntimeError(f"python -m fakes serve did not start: {line!r}")
    return ServedCell(process, m.group(1), int(m.group(2)), m.group(3))


@dataclass
class ConfiguredCell:
    """A target of config/cell.yaml (a real CX5130 for ``pytest -m hardware``)."""

    name: str
    preset: str = HARDWARE_PRESET

    @property
    def args(self) -> list[str]:
        return ["--target", self.name]


Cell = ServedCell | ConfiguredCell


@pytest.fixture(
    scope="module", params=["sim", pytest.param("hardware", marks=pytest.mark.hardware)]
)
def module_cell(request: pytest.FixtureRequest) -> Iterator[Cell]:
    """The cell a test module runs against: the simulated cell in real time, and a real one
    when CELLCTL_TARGET names it (``pytest -m hardware``)."""
    if request.param == "hardware":
        yield ConfiguredCell(os.environ["CELLCTL_TARGET"])
        return
    served = serve("--speed", "realtime")
    try:
        yield served
    finally:
        served.stop()


@pytest.fixture
def cell(module_cell: Cell) -> Iterator[Cell]:
    """The module's cell, handed to the next test IDLE: a test that ends with the simulated
    cell in FAULT (a supervisor starved past the heartbeat timeout correctly loses its pass)
    would otherwise fail the tests after it. A real cell's fault is left for its operator."""
    yield module_cell
    if isinstance(module_cell, ServedCell) and module_cell.process.poll() is None:
        back_to_idle(module_cell)


RESET_TIMEOUT_S = 30.0  # a retract under way ends first; the PLC's reset takes 0.1 s


def back_to_idle(cell: ServedCell | ConfiguredCell) -> dict[str, Any]:
    """Bring the cell to IDLE as an operator would, through the contract: a fault is reset
    (``cellctl reset``, accepted only once its condition has cleared), any other state is
    stopped (``cellctl stop``). Raises AssertionError, with the PLC's answer, when it stays."""
    s = status(cell)
    if s["state"] == "IDLE":
        return s
    if s["state"] not in ("FAULT", "ARMED"):  # motion: let the pass or retract end first
        s = wait_for_state(cell, ("IDLE", "FAULT", "ARMED"), RESET_TIMEOUT_S)
    if s["state"] != "IDLE":
        out = cellctl("reset" if s["state"] == "FAULT" else "stop", *cell.args)
        if out.returncode != 0:
            raise AssertionError(
                f"the cell stays in {s['state']} (fault {s['fault']}): {out.stderr.strip()}"
            )
        s = wait_for_state(cell, ("IDLE",), RESET_TIMEOUT_S)
    if s["state"] != "IDLE":
        raise AssertionError(f"the cell did not come back to IDLE: {s['state']}, {s['fault']}")
    return s


def cellctl(*args: str, timeout: float = COMMAND_TIMEOUT_S) -> subprocess.CompletedProcess[str]:
    """``cellctl ARGS`` as a user runs it (the console script's module)."""
    return subprocess.run(
        [sys.executable, "-m", "cellctl", *args],
        capture_output=True, text=True, timeout=timeout, cwd=REPO,
    )  # fmt: skip


def start_cellctl(*args: str) -> subprocess.Popen[str]:
    return subprocess.Popen(
        [sys.executable, "-m", "cellctl", *args],
        stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True, cwd=REPO,
    )  # fmt: skip


def status(cell: ServedCell | ConfiguredCell) -> dict[str, Any]:
    out = cellctl("status", "--json", *cell.args)
    assert out.returncode == 0, out.stderr
    result: dict[str, Any] = json.loads(out.stdout)
    return result


def wait_for_state(
    cell: ServedCell | ConfiguredCell, states: tuple[str, ...], timeout_s: float
) -> dict[str, Any]:
    deadline = time.monotonic() + timeout_s
    while True:
        s = status(cell)
        if s["state"] in states or time.monotonic() > deadline:
            return s
        time.sleep(0.2)


def wait_for_line(process: subprocess.Popen[str], pattern: str, timeout_s: float) -> list[str]:
    """Read the child's stderr until a line matches (the lines so far)."""
    assert process.stderr is not None
    seen: list[str] = []
    deadline = time.monotonic() + timeout_s
    while time.monotonic() < deadline:
        line = process.stderr.readline()
        if not line:
            break
        seen.append(line)
        if re.search(pattern, line):
            return seen
    raise AssertionError(f"no line matching {pattern!r} in {''.join(seen)[-2000:]}")


def one_line_error(stderr: str) -> str:
    """The user-facing error: exactly one line, no traceback."""
    lines = [ln for ln in stderr.splitlines() if ln.strip()]
    errors = [ln for ln in lines if ln.startswith("cellctl: error:")]
    assert "Traceback" not in stderr, stderr
    assert len(errors) == 1, stderr
    return errors[0]
