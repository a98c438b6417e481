"""Shared test fixtures and the hardware marker policy."""

from __future__ import annotations

import os
from pathlib import Path

import pytest

REPO = Path(__file__).resolve().parent.parent
PLC_PROJECT = REPO / "plc" / "CellCtl" / "CellPlc" / "CellPlc.plcproj"


def pytest_collection_modifyitems(config: pytest.Config, items: list[pytest.Item]) -> None:
    if os.environ.get("CELLCTL_TARGET"):
        return
    skip = pytest.mark.skip(
        reason="needs a real target: set CELLCTL_TARGET=NAME, a target of config/cell.yaml"
    )
    for item in items:
        if "hardware" in item.keywords:
            item.add_marker(skip)
