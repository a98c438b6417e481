"""Wireshark's AMS dissector finds no malformed frame in a captured pyads session."""

from __future__ import annotations

import ctypes
import os
import shutil
import subprocess
import time
from pathlib import Path
from typing import NoReturn

import pyads
import pytest

from fakes.ads.constants import AdsState
from fakes.serve import CellService
from tests.integration.ads.conftest import connect

TSHARK = shutil.which("tshark")
CAPTURE_START_S = 10.0
CAPTURE_SETTLE_S = 1.0

UNDER_CI = os.environ.get("CI") == "true"


def _cannot_run(reason: str) -> NoReturn:
    """Skip on a developer's machine; under CI a check that cannot run is a failure."""
    if UNDER_CI:
        pytest.fail(f"{reason} (CI must run this check)")
    pytest.skip(reason)


def _start_capture(port: int, path: Path) -> subprocess.Popen[bytes]:
    assert TSHARK is not None
    proc = subprocess.Popen(
        [TSHARK, "-i", "lo", "-f", f"tcp port {port}", "-w", str(path)],
        stdout=subprocess.DEVNULL,
        stderr=subprocess.PIPE,
    )
    assert proc.stderr is not None
    deadline = time.monotonic() + CAPTURE_START_S
    seen = b""
    while time.monotonic() < deadline:
        line = proc.stderr.readline()
        seen += line
        if b"Capturing on" in line:
            time.sleep(CAPTURE_SETTLE_S)  # the message comes just before the capture is live
            return proc
        if not line and proc.poll() is not None:
            break
    proc.kill()
    _cannot_run(f"cannot capture on loopback here: {seen.decode(errors='replace').strip()}")


def _session(service: CellService) -> None:
    plc = connect(service)
    system = connect(service, 10000)
    try:
        plc.read_device_info()
        plc.read_state()
        plc.write_by_name("GVL_Test.fValue", 1.5, pyads.PLCTYPE_LREAL)
        plc.read_by_name("GVL_Test.fValue")
        handle = plc.get_handle("GVL_Test.nCounter")
        plc.read_by_name("", pyads.PLCTYPE_UDINT, handle=handle)
        plc.release_handle(handle)
        plc.read_list_by_name(["GVL_Test.fValue", "GVL_Test.nCounter"])
        plc.write_list_by_name({"GVL_Test.fValue": 2.0, "GVL_Test.bFlag": True})
        plc.get_all_symbols()
        with pytest.raises(pyads.ADSError):
            plc.read_by_name("GVL_Test.nMissing", pyads.PLCTYPE_INT)
        attr = pyads.NotificationAttrib(
            ctypes.sizeof(pyads.PLCTYPE_UDINT), pyads.ADSTRANS_SERVERCYCLE, 2, 1
        )
        handles = plc.add_device_notification("GVL_Test.nCounter", attr, lambda *_: None)
        assert handles is not None
        service.advance(50)
        time.sleep(0.2)
        plc.del_device_notification(*handles)
        # The file service: open (write), write, close, then delete.
        handle = system.read_write(
            120, (2 << 16) | 0x42, pyads.PLCTYPE_UDINT, "capture.bin", pyads.PLCTYPE_STRING
        )
        system.read_write(123, handle, None, [1, 2, 3, 4], pyads.PLCTYPE_BYTE * 4)
        system.read_write(121, handle, None, None, None)
        system.read_write(131, 2 << 16, None, "capture.bin", pyads.PLCTYPE_STRING)
        system.write_control(AdsState.RECONFIG, 0, 0, pyads.PLCTYPE_INT)
        with pytest.raises(pyads.ADSError):
            plc.read_state()
        system.write_control(AdsState.RESET, 0, 0, pyads.PLCTYPE_INT)
        system.read_state()
    finally:
        system.close()
        plc.close()


def test_captured_session_has_no_malformed_frames(served: CellService, tmp_path: Path) -> None:
    if TSHARK is None:
        _cannot_run("tshark is not installed (apt-get install tshark); .ci/run installs it")
    assert TSHARK is not None
    _, port = served.address
    capture = tmp_path / "ads.pcapng"
    proc = _start_capture(port, capture)
    try:
        _session(served)
        time.sleep(0.5)  # let the last segments reach the capture
    finally:
        proc.terminate()
        proc.wait(10)
    decode = ["-d", f"tcp.port=={port},ams"]
    frames = subprocess.run(
        [TSHARK, "-r", str(capture), *decode, "-Y", "ams", "-T", "fields", "-e", "ams.cmdid"],
        capture_output=True, text=True, check=True,
    ).stdout.split()  # fmt: skip
    assert {"1", "2", "3", "4", "5", "6", "7", "8", "9"} <= set(frames)
    malformed = subprocess.run(
        [TSHARK, "-r", str(capture), *decode, "-Y", "_ws.malformed"],
        capture_output=True, text=True, check=True,
    ).stdout  # fmt: skip
    assert malformed == ""
