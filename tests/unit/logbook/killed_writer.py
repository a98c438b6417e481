"""A writer that logs 1 kHz rows for ``SECONDS`` of PLC time, says so, and waits to be killed.

Run as ``python -m tests.unit.logbook.killed_writer PATH SECONDS``; prints the PLC time of the
last row written, then ``ready``, and sleeps (bounded) without closing the log.
"""

from __future__ import annotations

import sys
import time

import numpy as np

from cellctl.logbook import LogWriter
from tests.unit.logbook.synth import STATE_NAMES, two_passes


def main() -> None:
    path, seconds = sys.argv[1], float(sys.argv[2])
    rows = two_passes()
    rows = rows[rows["t_s"] < seconds]
    w = LogWriter(path, metadata={"plc": {"version": "1.2.3"}}, state_names=STATE_NAMES)
    for i in range(0, rows.size, 20):
        w.write_samples(rows[i : i + 20], time.time_ns())
    w.write_event("info", "still running", t_s=float(rows["t_s"][-1]))
    print(float(np.max(rows["t_s"])), flush=True)
    print("ready", flush=True)
    time.sleep(60)  # the test kills this process long before


if __name__ == "__main__":
    main()
