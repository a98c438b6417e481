"""The logbook read by @mcap/core, the TypeScript MCAP reader Foxglove itself uses (via node).

Needs ``node`` and ``npm ci`` in tests/unit/logbook/js (``.ci/run`` does it); skipped, and said
so, when either is missing, except under CI, where a missing reader fails the test.
"""

from __future__ import annotations

import json
import os
import shutil
import subprocess
from pathlib import Path
from typing import Any

import pytest

from cellctl.logbook import log_info

JS = Path(__file__).resolve().parent / "js"
NODE = shutil.which("node")


@pytest.fixture(autouse=True)
def _reader_installed() -> None:
    if NODE is None or not (JS / "node_modules" / "@mcap" / "core").is_dir():
        missing = "node" if NODE is None else "@mcap/core (npm ci in tests/unit/logbook/js)"
        if os.environ.get("CI") == "true":
            pytest.fail(f"{missing} is missing under CI: .ci/run must install it")
        pytest.skip(f"{missing} is not installed")


def _read(*args: str | Path) -> dict[str, Any]:
    assert NODE is not None
    out = subprocess.run(
        [NODE, str(JS / "read.mjs"), *map(str, args)],
        capture_output=True, text=True, timeout=120, check=True,
    )  # fmt: skip
    return dict(json.loads(out.stdout))


def test_indexed_reader_sees_every_message_in_log_time_order(pass_log: Path) -> None:
    info = log_info(pass_log)
    got = _read(pass_log)
    assert got["topics"] == {k: v for k, v in info["channels"].items() if v}
    assert got["chunks"] == info["chunks"]
    assert got["messageCount"] == sum(info["channels"].values())
    assert got["logTimeOrdered"] is True
    assert got["schemas"]["/cell/samples"] == ["cellctl.Sample", "protobuf", "protobuf"]
    assert got["schemas"]["/cell/events"] == ["foxglove.Log", "protobuf", "protobuf"]
    assert got["schemas"]["/cell/tool"] == ["foxglove.FrameTransform", "protobuf", "protobuf"]
    assert {"params", "plc", "cellctl.state_names"} <= set(got["metadata"])


def test_stream_reader_reads_the_complete_chunks_of_a_cut_file(
    pass_log: Path, tmp_path: Path
) -> None:
    data = pass_log.read_bytes()
    cut = tmp_path / "cut.mcap.partial"
    cut.write_bytes(data[: len(data) // 2])
    got = _read("--stream", cut)
    assert got["error"] is None and got["done"] is False
    assert got["topics"]["/cell/samples"] == log_info(cut)["samples"] > 0
