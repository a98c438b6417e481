"""Fixtures: synthetic pass logs written with LogWriter."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from cellctl.logbook import LogWriter
from tests.unit.logbook.synth import F_D_N, STATE_NAMES, two_passes

RECEIVE_NS = 1_800_000_000_000_000_000  # a fixed "wall clock" for the first batch


def write_rows(path: Path, rows: np.ndarray, batch: int = 37, **metadata: dict[str, str]) -> Path:
    """Write ``rows`` in batches, with receive times 1 ms apart per batch (a stepped clock)."""
    meta = metadata or {"params": {"fForceDesired": repr(F_D_N)}, "plc": {"version": "1.2.3"}}
    with LogWriter(path, metadata=meta, state_names=STATE_NAMES) as w:
        w.write_event("info", "pass start", t_s=float(rows["t_s"][0]))
        for k, i in enumerate(range(0, rows.size, batch)):
            w.write_samples(rows[i : i + batch], RECEIVE_NS + k * 1_000_000)
            if k % 27 == 0:
                w.write_diagnostics({"rate_hz": 1000.0, "lost": 0, "target": "sim"},
                                    t_s=float(rows["t_s"][i]))  # fmt: skip
        w.write_event("warning", "pass end", "supervisor", t_s=float(rows["t_s"][-1]))
    return path


@pytest.fixture(scope="session")
def rows() -> np.ndarray:
    return two_passes()


@pytest.fixture(scope="session")
def pass_log(tmp_path_factory: pytest.TempPathFactory, rows: np.ndarray) -> Path:
    return write_rows(tmp_path_factory.mktemp("logs") / "pass.mcap", rows)
