"""Commands on logs and measurements: ``replay``, ``log info``, ``log recover``, ``stiffness fit``.

None of them talks to a cell: they read MCAP logs (and CSV files for the stiffness fit) and
print, with ``--json`` for scripts. ``replay --live`` serves the log on a Foxglove WebSocket.
"""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path
from typing import Any

import numpy as np

ORDER = 50


def _print_json(value: Any) -> None:
    json.dump(value, sys.stdout, indent=2)
    sys.stdout.write("\n")


def _replay(args: argparse.Namespace) -> int:
    from cellctl import replay
    from cellctl.logbook import read_log, sample_gaps

    path = Path(args.file)
    log = read_log(path, allow_partial=args.recover)
    # a sensor log (cellctl sensor stream --log) has Net F/T records and no PLC samples
    results = replay.passes(log, args.force) if log.samples.size else []
    _gaps, lost = sample_gaps(log.samples["cycle"])
    rows = [p.row() for p in results]
    if args.plot:
        replay.plot_passes(log, results, Path(args.plot), path.name)
    if args.csv:
        replay.write_csv(log, Path(args.csv))
    if args.json:
        _print_json({"file": str(path), "samples": int(log.samples.size), "lost_samples": lost,
                     "wrench_records": int(log.wrench.size), "complete": log.complete,
                     "passes": rows})  # fmt: skip
    else:
        print(f"{path}: {log.samples.size} samples, {lost} lost, {len(rows)} pass(es)"
              + ("" if log.complete else " (truncated file: complete chunks only)"))  # fmt: skip
        for r in rows:
            print(
                f"pass {r['pass']}: start {r['start_t_s']:.3f} s, {r['duration_s']:.3f} s, "
                f"{r['samples']} samples, {r['lost_samples']} lost, "
                f"ended in {r['end_state'] or 'log end'}"
            )
            for key in ("contact_time_s", "peak_force_n", "settle_after_contact_s", "liftoffs",
                        "sustained_oscillation"):  # fmt: skip
                print(f"  {key} = {r[key]}")
        if log.samples.size and not rows:
            print("no pass in the log (no APPROACH sample)")
        if log.wrench.size:
            w = log.wrench
            print(f"{w.size} Net F/T records on /sensor/wrench over {np.ptp(w['t_s']):.3f} s, "
                  f"mean Fx {w['fx'].mean():.3f} Fy {w['fy'].mean():.3f} "
                  f"Fz {w['fz'].mean():.3f} N")  # fmt: skip
    if args.live:
        from cellctl.live import replay_live

        replay_live(log, port=args.port, speed=args.speed, wait_s=args.wait)
    return 0


def _info(args: argparse.Namespace) -> int:
    from cellctl.logbook import log_info

    info = log_info(args.file)
    if args.json:
        _print_json(info)
        return 0
    state = "complete" if info["complete"] else "PARTIAL (its writer did not close it)"
    print(f"{info['file']}: {state}, {info['chunks']} chunks")
    print(
        f"samples: {info['samples']}, duration {info['duration_s']:.3f} s, "
        f"lost {info['lost_samples']}"
    )
    if info["wrench_records"]:
        print(f"Net F/T records (/sensor/wrench): {info['wrench_records']}")
    for gap in info["gaps"][:20]:
        print(f"  gap after cycle {gap['after_cycle']}: {gap['missing']} missing")
    for topic, count in info["channels"].items():
        print(f"  {topic}: {count} messages")
    for name, entries in info["metadata"].items():
        print(f"metadata {name}: " + ", ".join(f"{k}={v}" for k, v in entries.items()))
    if not info["complete"]:
        print(f"run `cellctl log recover {info['file']}` to rebuild a complete file")
    return 0


def _recover(args: argparse.Namespace) -> int:
    from cellctl.logbook import recover

    result = recover(args.file, args.output)
    if args.json:
        _print_json(result)
    else:
        print(
            f"recovered {result['samples']} samples in {result['chunks']} chunks into "
            f"{result['output']} (last sample at {result['last_t_s']} s; "
            f"{result['dropped_bytes']} bytes of an unfinished chunk dropped)"
        )
    return 0


def _stiffness(args: argparse.Namespace) -> int:
    from cellctl.stiffness import fit_file

    result = fit_file(args.file)
    if args.json:
        _print_json(result.as_dict())
    else:
        print(result.text())
    return 0


def _positive(text: str) -> float:
    try:
        value = float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"{text!r} is not a number") from None
    if value <= 0:
        raise argparse.ArgumentTypeError("must be > 0")
    return value


def register(sub: argparse._SubParsersAction[argparse.ArgumentParser]) -> None:
    p = sub.add_parser(
        "replay",
        help="metrics per pass of a log, a figure, a CSV, the live view",
        description="Split an MCAP log into passes and print their contact metrics.",
    )
    p.add_argument("file", metavar="FILE", help="MCAP log written by cellctl")
    p.add_argument("--json", action="store_true", help="print the result as JSON")
    p.add_argument("--plot", metavar="PNG", help="write a velocity/position/force figure")
    p.add_argument("--csv", metavar="OUT", help="write every sample as CSV")
    p.add_argument("--force", type=_positive, metavar="N", help="F_d [N] if the log has no params")
    p.add_argument("--recover", action="store_true", help="read a truncated log's complete chunks")
    p.add_argument("--live", action="store_true", help="serve the log on a Foxglove WebSocket")
    p.add_argument("--port", type=int, default=8765, help="live view port on 127.0.0.1 (0: any)")
    p.add_argument("--speed", type=_positive, default=1.0, help="live replay speed (x real time)")
    p.add_argument(
        "--wait", type=float, default=60.0, metavar="S",
        help="with --live: wait up to S s for Foxglove to subscribe before playing",
    )  # fmt: skip
    p.set_defaults(func=_replay)

    log = sub.add_parser("log", help="inspect or recover an MCAP log")
    log_sub = log.add_subparsers(dest="log_command", metavar="ACTION", required=True)
    i = log_sub.add_parser("info", help="channels, counts, duration, metadata, gaps")
    i.add_argument("file", metavar="FILE")
    i.add_argument("--json", action="store_true", help="print the result as JSON")
    i.set_defaults(func=_info)
    r = log_sub.add_parser("recover", help="rebuild a valid log from a killed writer's file")
    r.add_argument("file", metavar="FILE", help="the .partial file (or a truncated log)")
    r.add_argument("-o", "--output", metavar="OUT", help="output (default: FILE without .partial)")
    r.add_argument("--json", action="store_true", help="print the result as JSON")
    r.set_defaults(func=_recover)

    st = sub.add_parser("stiffness", help="fit the contact stiffness k_e")
    st_sub = st.add_subparsers(dest="stiffness_command", metavar="ACTION", required=True)
    f = st_sub.add_parser(
        "fit", help="k_e from a CSV (x_mm|penetration_m, force_n) or a contact log"
    )
    f.add_argument("file", metavar="FILE")
    f.add_argument("--json", action="store_true", help="print the result as JSON")
    f.set_defaults(func=_stiffness)
