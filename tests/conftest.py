"""Shared test fixtures and the hardware marker policy."""

from __future__ import annotations

import os
import signal
from pathlib import Path

import pytest

REPO = Path(__file__).resolve().parent.parent
PLC_PROJECT = REPO / "plc" / "CellCtl" / "CellPlc" / "CellPlc.plcproj"

# A shell starts a background job with SIGINT ignored, the commands the tests start inherit that,
# and a Python started with SIGINT ignored never raises KeyboardInterrupt: the Ctrl-C tests would
# then send a signal nobody hears. With a handler here, the children start with the default.
if signal.getsignal(signal.SIGINT) == signal.SIG_IGN:
    signal.signal(signal.SIGINT, signal.default_int_handler)


def pytest_collection_modifyitems(config: pytest.Config, items: list[pytest.Item]) -> None:
    if os.environ.get("CELLCTL_TARGET"):
        return
    skip = pytest.mark.skip(
        reason="needs a real target: set CELLCTL_TARGET=NAME, a target of config/cell.yaml"
    )
    for item in items:
        if "hardware" in item.keywords:
            item.add_marker(skip)
