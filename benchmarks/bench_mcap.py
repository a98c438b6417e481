"""Logbook speed: MCAP write and read+metrics throughput in samples/s, against the generic path.

Cases, all in one run so the ratios compare like with like:
- ``write``: ``LogWriter`` on 1 kHz pass rows in batches of ``--batch`` (as the stream hands them
  over), with the derived /cell/state and /cell/tool messages and 1 Hz diagnostics (goal
  >= 200 000 samples/s);
- ``read+metrics``: ``read_log`` plus ``replay.passes`` (goal >= 150 000 samples/s);
- ``generic write`` / ``generic read``: mcap's ``Writer`` with one protobuf message object per
  sample and mcap's reader with mcap-protobuf-support's decoder (on fewer samples: slower);
plus the file size per sample. Each rate is given per wall second and per CPU second of this
process (the second is the steadier figure on a machine shared with other work). Writes to a
temporary directory only.

    python benchmarks/bench_mcap.py [--samples 500000] [--batch 100] [--json]
"""

from __future__ import annotations

import argparse
import json
import sys
import tempfile
import time
from pathlib import Path
from typing import Any

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent.parent))

from mcap.reader import make_reader
from mcap.writer import CompressionType, Writer
from mcap_protobuf.decoder import DecoderFactory

from cellctl import replay
from cellctl.logbook import LogWriter, read_log
from cellctl.logbook.schema import SAMPLE_SCHEMA_DATA, SAMPLE_SCHEMA_NAME, sample_message_class
from cellctl.samples import SAMPLE_DTYPE
from tests.unit.logbook.synth import F_D_N, STATE_NAMES, pass_rows


def rows_for(n: int) -> np.ndarray:
    """``n`` rows of back-to-back synthetic passes (5 s each), cycles and times continuous."""
    one = pass_rows()
    reps = -(-n // one.size)
    rows = np.concatenate([one] * reps)[:n]
    rows["cycle"] = np.arange(n, dtype=np.uint32)
    rows["t_s"] = np.arange(n) * 1e-3
    return rows


class Timer:
    """Wall and CPU seconds of a block."""

    def __enter__(self) -> Timer:
        self.wall, self.cpu = time.perf_counter(), time.process_time()
        return self

    def __exit__(self, *exc: object) -> None:
        self.wall = time.perf_counter() - self.wall
        self.cpu = time.process_time() - self.cpu

    def rates(self, n: int) -> tuple[float, float]:
        return n / self.wall, n / max(self.cpu, 1e-9)


def bench_write(path: Path, rows: np.ndarray, batch: int) -> Timer:
    meta = {"params": {"fForceDesired": repr(F_D_N)}}
    with Timer() as timer, LogWriter(path, metadata=meta, state_names=STATE_NAMES) as w:
        receive_ns = time.time_ns()
        for k, i in enumerate(range(0, rows.size, batch)):
            w.write_samples(rows[i : i + batch], receive_ns + k * 100_000)
            if (i // 1000) != ((i + batch) // 1000):
                w.write_diagnostics({"rate_hz": 1000.0, "lost": 0}, t_s=float(rows["t_s"][i]))
    return timer


def bench_read_metrics(path: Path) -> tuple[Timer, int, int]:
    with Timer() as timer:
        log = read_log(path)
        results = replay.passes(log)
    return timer, log.samples.size, len(results)


def bench_generic(path: Path, rows: np.ndarray) -> tuple[Timer, Timer, int]:
    cls = sample_message_class()
    names = SAMPLE_DTYPE.names or ()
    with Timer() as write, path.open("wb") as fh:
        w = Writer(fh, compression=CompressionType.ZSTD)
        w.start()
        sid = w.register_schema(SAMPLE_SCHEMA_NAME, "protobuf", SAMPLE_SCHEMA_DATA)
        cid = w.register_channel("/cell/samples", "protobuf", sid)
        base = time.time_ns()
        for row in rows.tolist():
            msg = cls(**dict(zip(names, row, strict=True)))
            t = base + int(row[1] * 1e9)
            w.add_message(cid, t, msg.SerializeToString(), t)
        w.finish()
    with Timer() as read, path.open("rb") as fh:
        reader = make_reader(fh, decoder_factories=[DecoderFactory()])
        fz = [d.fn for _s, _c, _m, d in reader.iter_decoded_messages()]
    return write, read, len(fz)


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--samples", type=int, default=500_000)
    ap.add_argument("--batch", type=int, default=100, help="rows per write_samples call")
    ap.add_argument("--generic-samples", type=int, default=50_000)
    ap.add_argument("--json", action="store_true")
    args = ap.parse_args()
    rows = rows_for(args.samples)
    generic_rows = rows[: args.generic_samples]
    out: dict[str, Any] = {"samples": args.samples, "batch": args.batch}
    with tempfile.TemporaryDirectory() as tmp:
        path = Path(tmp) / "bench.mcap"
        write = bench_write(path, rows, args.batch)
        out["bytes_per_sample"] = path.stat().st_size / rows.size
        read, n_read, out["passes"] = bench_read_metrics(path)
        g_write, g_read, n_generic = bench_generic(Path(tmp) / "generic.mcap", generic_rows)
    cases = {
        "write": write.rates(rows.size),
        "read_metrics": read.rates(n_read),
        "generic_write": g_write.rates(generic_rows.size),
        "generic_read": g_read.rates(n_generic),
    }
    for case, (wall, cpu) in cases.items():
        out[f"{case}_samples_per_s"] = wall
        out[f"{case}_samples_per_cpu_s"] = cpu
    out["write_vs_generic"] = cases["write"][1] / cases["generic_write"][1]
    out["read_vs_generic"] = cases["read_metrics"][1] / cases["generic_read"][1]
    if args.json:
        print(json.dumps(out, indent=2))
        return 0
    goals = {"write": " (goal >= 200000)", "read_metrics": " (goal >= 150000)"}
    for case, (wall, cpu) in cases.items():
        label = case.replace("_metrics", "+metrics").replace("_", " ") + ":"
        print(f"{label:15s} {wall:>9.0f} samples/s, {cpu:>9.0f} per CPU s{goals.get(case, '')}")
    print(f"fast path vs generic (CPU): write {out['write_vs_generic']:.1f}x, "
          f"read {out['read_vs_generic']:.1f}x; {out['bytes_per_sample']:.1f} B/sample, "
          f"batches of {args.batch}, {out['passes']} passes")  # fmt: skip
    return 0


if __name__ == "__main__":
    sys.exit(main())
