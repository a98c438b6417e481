"""The Node.js ``ads-client`` from npm (behind Node-RED's ADS nodes) against the served soft PLC.

At connect it reads the system state, subscribes to the PLC state (0xF100) and to the symbol
version (0xF008), reads the upload info; then the check reads a struct by name (symbol and
data-type info, then the bytes) and subscribes to a counter. ``.ci/run`` installs the client
(``npm ci`` in ``tests/integration/ads/node``); under CI a missing client fails the test.
"""

from __future__ import annotations

import json
import os
import shutil
import subprocess
from pathlib import Path

import pytest

from fakes.serve import CellService, RuntimeTarget
from fakes.softplc.runtime import load_project
from tests.integration.ads.conftest import next_net_id

NODE_DIR = Path(__file__).parent / "node"
FIXTURE = Path(__file__).parent / "plc_fixture" / "AdsFixture.plcproj"
CHECK_TIMEOUT_S = 90.0


def _node() -> str:
    node = shutil.which("node")
    installed = (NODE_DIR / "node_modules" / "ads-client" / "package.json").exists()
    if node is None or not installed:
        missing = "node" if node is None else "ads-client (npm ci in tests/integration/ads/node)"
        if os.environ.get("CI") == "true":
            pytest.fail(f"{missing} is missing under CI: .ci/run must install it")
        pytest.skip(f"{missing} is not installed")
    return node


def test_ads_client_connects_reads_a_struct_and_subscribes() -> None:
    node = _node()
    target = RuntimeTarget(load_project(FIXTURE))
    with CellService(target, net_id=next_net_id(), speed=1.0) as service:
        _, port = service.address
        result = subprocess.run(
            [node, str(NODE_DIR / "ads_client_check.js"), service.server.net_id_text, str(port)],
            capture_output=True, text=True, timeout=CHECK_TIMEOUT_S,
        )  # fmt: skip
    assert result.returncode == 0, result.stderr
    seen = json.loads(result.stdout.strip().splitlines()[-1])
    assert seen["connected"] is True
    assert seen["adsState"] == 5  # RUN
    pose = seen["pose"]
    assert set(pose) == {"nCycle", "fX", "fZ", "bValid", "nMode"}
    assert pose["bValid"] is True and pose["nCycle"] > 0
    counts = seen["counts"]
    assert len(counts) == 3 and counts == sorted(counts) and len(set(counts)) == 3
