"""The supervisor's sample stream: the highest rate it reads without losing a sample.

Run: ``python benchmarks/bench_stream.py [--seconds S] [--speeds 1,10,20,40,60,max]``. For each
speed it serves a target (``python -m fakes serve --speed N``, its own process), reads the PLC's
sample ring with the supervisor's own stream (``cellctl.stream`` over ``drivers.ads_session``, real
pyads over TCP on loopback) for S seconds and prints the samples per second received, the count
lost and the PLC's own rate. Two targets: the composed cell (PLC program + plant, whose own speed
caps the rate), and the cell's sample ring alone (tests/fixtures/st/sample_ring: the same ST_Sample
and FB_SampleRecorder fed with made-up samples), which cycles faster than any real or simulated
cell. The last line of each names the highest rate with nothing lost. Figures depend on the
machine's load: compare the rows of one run.
"""

from __future__ import annotations

import argparse
import os
import sys
import time
from pathlib import Path

REPO = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(REPO))

from cellctl.contract import CellClient  # noqa: E402
from cellctl.passrun import Recorder  # noqa: E402
from cellctl.stream import SampleStream  # noqa: E402
from drivers.ads_session import AdsSession, parse_address  # noqa: E402
from tests.integration.supervisor.conftest import serve  # noqa: E402

RING_PROJECT = REPO / "tests" / "fixtures" / "st" / "sample_ring" / "SampleRing.plcproj"


def measure(speed: str, seconds: float, *target: str) -> tuple[float, int, float]:
    """(received samples/s, lost, PLC samples/s) against a target served at ``speed``."""
    cell = serve("--speed", speed, *target)
    try:
        with AdsSession(parse_address(cell.ads)) as session:
            client = CellClient(session, session.types)
            stream = SampleStream(session, session.types)
            recorder = Recorder(client, stream, None, heartbeat_period_s=None, keep=False)
            stream.start()
            first = int(session.read("GVL_Ads.nSampleCount"))
            start = time.perf_counter()
            while time.perf_counter() - start < seconds:
                recorder.poll()
                recorder.sleep()
            recorder.poll()
            wall = time.perf_counter() - start
            produced = int(session.read("GVL_Ads.nSampleCount")) - first
        return stream.received / wall, stream.lost, produced / wall
    finally:
        cell.stop()


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("--seconds", type=float, default=5.0)
    parser.add_argument("--speeds", default="1,10,20,40,60,max")
    args = parser.parse_args()
    print(f"stream benchmark, pid {os.getpid()}, {args.seconds:g} s per speed")
    for label, target in (
        ("composed cell", ()),
        ("sample ring alone", ("--project", str(RING_PROJECT))),
    ):
        best = 0.0
        for speed in args.speeds.split(","):
            received, lost, produced = measure(speed, args.seconds, *target)
            print(
                f"{label}, speed {speed:>5}: received {received:9.0f} samples/s, lost {lost}, "
                f"PLC wrote {produced:9.0f} samples/s"
            )
            if lost == 0:
                best = max(best, received)
        print(f"{label}: highest lossless rate {best:.0f} samples/s (goal >= 20000)")


if __name__ == "__main__":
    main()
