"""ADS fake target throughput: pyads round trips by handle, and loss-free notification rate.

Run: ``python benchmarks/bench_ads.py [--seconds S]``. Prints one line per figure.

1. Round trips: an in-process server on the double image (stepped clock, so the PLC never holds
   the lock), pyads reading one UDINT by handle in a loop; also writes by handle and sum reads.
2. Notifications: ``python -m fakes serve --speed N`` in a subprocess serving the fixture ST
   project or the composed cell (config/sim.yaml), pyads subscribed to the cycle counter in
   server-cycle mode (every cycle); for each speed the delivered samples per second and the count
   lost (gaps in the counter).
"""

from __future__ import annotations

import argparse
import ctypes
import itertools
import os
import re
import select
import subprocess
import sys
import threading
import time
from pathlib import Path

import pyads

REPO = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(REPO))

from fakes.serve import CellService  # noqa: E402
from tests.integration.ads.conftest import DoubleTarget  # noqa: E402

FIXTURE = REPO / "tests" / "integration" / "ads" / "plc_fixture" / "AdsFixture.plcproj"
START_TIMEOUT_S = 180.0  # a cold soft PLC parse cache costs ~40 s for the cell


def bench_round_trips(seconds: float) -> None:
    service = CellService(DoubleTarget(), net_id="5.77.0.1.1.1", speed=None)
    with service:
        host, port = service.address
        plc = pyads.Connection(service.server.net_id_text, 851, f"{host}:{port}")
        plc.open()
        try:
            handle = plc.get_handle("GVL_Test.nCounter")
            udint = pyads.PLCTYPE_UDINT
            names = ["GVL_Test.nCounter", "GVL_Test.fValue", "GVL_Test.bFlag", "GVL_IO.nInput"]
            for label, op in (
                ("read by handle", lambda: plc.read_by_name("", udint, handle=handle)),
                ("write by handle", lambda: plc.write_by_name("", 7, udint, handle=handle)),
                ("sum read of 4 names", lambda: plc.read_list_by_name(names)),
            ):
                op()
                count = 0
                start = time.perf_counter()
                while time.perf_counter() - start < seconds:
                    op()
                    count += 1
                elapsed = time.perf_counter() - start
                print(f"pyads {label}: {count / elapsed:,.0f} round trips/s "
                      f"({1e6 * elapsed / count:.0f} us each)")  # fmt: skip
            plc.release_handle(handle)
        finally:
            plc.close()


# what to serve -> the UDINT that counts PLC cycles in it
TARGETS = {
    "fixture": (["--project", str(FIXTURE)], "GVL_Fx.nCounter"),
    "cell": (["--config", str(REPO / "config" / "sim.yaml")], "GVL_Ads.stStatus.nCycleCount"),
}


def _serve(target: list[str], speed: str, net_id: str) -> tuple[subprocess.Popen[str], int]:
    proc = subprocess.Popen(
        [sys.executable, "-m", "fakes", "serve", *target, "--port", "0",
         "--net-id", net_id, "--speed", speed],
        stdout=subprocess.PIPE, stderr=subprocess.DEVNULL, text=True, cwd=REPO,
        env={**os.environ, "PYTHONUNBUFFERED": "1"},
    )  # fmt: skip
    assert proc.stdout is not None
    ready, _, _ = select.select([proc.stdout], [], [], START_TIMEOUT_S)
    match = re.match(r"listening [\d.]+:(\d+) ", proc.stdout.readline()) if ready else None
    if match is None:
        proc.kill()
        raise RuntimeError("the served cell did not start")
    return proc, int(match.group(1))


def bench_notifications(seconds: float, speeds: list[str], target_name: str, run: int) -> None:
    target, counter = TARGETS[target_name]
    for n, speed in enumerate(speeds):
        net_id = f"5.77.{run}.{n + 1}.1.1"
        proc, port = _serve(target, speed, net_id)
        try:
            plc = pyads.Connection(net_id, 851, f"127.0.0.1:{port}")
            plc.open()
            values: list[int] = []
            lock = threading.Lock()

            def on_sample(
                notification: object,
                _name: str,
                conn: pyads.Connection = plc,
                out: list[int] = values,
                guard: threading.Lock = lock,
            ) -> None:
                _, _, value = conn.parse_notification(notification, pyads.PLCTYPE_UDINT)
                with guard:
                    out.append(value)

            attr = pyads.NotificationAttrib(
                ctypes.sizeof(pyads.PLCTYPE_UDINT), pyads.ADSTRANS_SERVERCYCLE, 10, 0
            )
            handles = plc.add_device_notification(counter, attr, on_sample)
            assert handles is not None
            time.sleep(seconds)
            plc.del_device_notification(*handles)
            plc.close()
        finally:
            proc.terminate()
            proc.wait(10)
        with lock:
            got = list(values)
        lost = sum(b - a - 1 for a, b in itertools.pairwise(got) if b - a > 1)
        rate = len(got) / seconds
        print(f"notifications, {target_name} at speed {speed}: {rate:,.0f} samples/s, {lost} lost")


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("--seconds", type=float, default=3.0)
    parser.add_argument("--speeds", default="realtime,5,max")
    parser.add_argument("--targets", default="fixture,cell", help="fixture (small ST) and/or cell")
    args = parser.parse_args()
    bench_round_trips(args.seconds)
    for run, name in enumerate(args.targets.split(","), start=1):
        bench_notifications(args.seconds, args.speeds.split(","), name, run)


if __name__ == "__main__":
    main()
