"""``python -m fakes.softplc PROJECT.plcproj --cycles N --watch NAME... --json``."""

from __future__ import annotations

import argparse
import json
import sys

from fakes.softplc.errors import PlcLoadError, PlcRuntimeError
from fakes.softplc.runtime import load_project


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(prog="python -m fakes.softplc", description=__doc__)
    ap.add_argument("project", help="the .plcproj to load")
    ap.add_argument("--cycles", type=int, default=1, help="base ticks to run (default 1)")
    ap.add_argument(
        "--watch",
        nargs="*",
        default=[],
        metavar="NAME",
        help="full paths to print after the run (MAIN.stPoint.fZ, MAIN.aBuf[-2])",
    )
    ap.add_argument("--json", action="store_true", help="print one JSON object {NAME: value}")
    ap.add_argument("--dump-python", action="store_true", help="print the generated Python")
    args = ap.parse_args(argv)
    try:
        rt = load_project(args.project)
    except PlcLoadError as exc:
        print(f"load error: {exc}", file=sys.stderr)
        return 2
    if args.dump_python:
        print(rt.source)
        return 0
    try:
        rt.run(args.cycles)
    except PlcRuntimeError as exc:
        print(f"runtime error after {rt.cycle_count} cycles: {exc}", file=sys.stderr)
        return 3
    values = {}
    for name in args.watch:
        try:
            values[name] = rt.read(name)
        except (KeyError, TypeError) as exc:
            print(f"watch {name}: {exc}", file=sys.stderr)
            return 4
    if args.json:
        print(json.dumps(values))
    else:
        for k, v in values.items():
            print(f"{k} = {v!r}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
