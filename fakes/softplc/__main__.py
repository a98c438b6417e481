"""``python -m fakes.softplc PROJECT.plcproj [--cycles N --watch NAME... --json | --tcunit]``.

Runs a TwinCAT project for some cycles and prints variables, or (``--tcunit``) runs its TcUnit
suites to the end: prints the failures and ``tests: N, passed: P, failed: F, skipped: S``,
optionally writes JUnit XML (``--junit FILE``), and exits 1 when a test failed. User errors (a
missing file, a bad option, a project that does not load) end in one line on stderr and exit
status 2; ``--debug`` adds the traceback.
"""

from __future__ import annotations

import argparse
import json
import sys
import traceback
from pathlib import Path
from typing import NoReturn

from fakes.softplc.errors import PlcLoadError, PlcRuntimeError

PROG = "python -m fakes.softplc"
DEFAULT_MAX_CYCLES = 20_000


class _UsageError(Exception):
    pass


class _Parser(argparse.ArgumentParser):
    def error(self, message: str) -> NoReturn:  # one line, not argparse's usage block
        raise _UsageError(f"{message} (see --help)")


def _positive(text: str) -> int:
    try:
        n = int(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"{text!r} is not a whole number") from None
    if n <= 0:
        raise argparse.ArgumentTypeError(f"{text} is not positive")
    return n


def _parser() -> _Parser:
    ap = _Parser(prog=PROG, description=__doc__, formatter_class=argparse.RawTextHelpFormatter)
    ap.add_argument("project", help="the .plcproj to load")
    ap.add_argument("--cycles", type=_positive, default=1, help="base ticks to run (default 1)")
    ap.add_argument(
        "--watch",
        nargs="*",
        default=[],
        metavar="NAME",
        help="full paths to print after the run (MAIN.stPoint.fZ, MAIN.aBuf[-2])",
    )
    ap.add_argument("--json", action="store_true", help="print one JSON object {NAME: value}")
    ap.add_argument("--dump-python", action="store_true", help="print the generated Python")
    ap.add_argument("--tcunit", action="store_true", help="run the project's TcUnit suites")
    ap.add_argument("--junit", type=Path, metavar="FILE", help="with --tcunit: write JUnit XML")
    ap.add_argument(
        "--max-cycles",
        type=_positive,
        metavar="N",
        help="with --tcunit: the cycle budget for every test to finish (default 20000)",
    )
    ap.add_argument(
        "--backend",
        choices=("python", "native"),
        help="the generated Python module, or it compiled by Cython (cached; the first load "
        "compiles for minutes); default: $SOFTPLC_BACKEND, else python",
    )
    ap.add_argument("--debug", action="store_true", help="show tracebacks of errors")
    return ap


def _check(args: argparse.Namespace) -> None:
    if not args.tcunit and (args.junit is not None or args.max_cycles is not None):
        raise _UsageError("--junit and --max-cycles go with --tcunit (see --help)")
    if args.tcunit and (args.watch or args.json or args.dump_python):
        raise _UsageError("--tcunit does not take --watch, --json or --dump-python")
    if not Path(args.project).is_file():
        raise _UsageError(f"{args.project}: no such file (give the path of a .plcproj)")
    if args.junit is not None and not args.junit.parent.is_dir():
        raise _UsageError(f"--junit {args.junit}: the folder {args.junit.parent} does not exist")


def _run(args: argparse.Namespace) -> int:
    from fakes.softplc.runtime import load_project

    try:
        rt = load_project(args.project, backend=args.backend)
    except PlcLoadError as exc:
        raise _UsageError(f"load error: {exc}") from exc
    if args.tcunit:
        from fakes.softplc.tcunit_run import run_and_report

        try:
            result, lines = run_and_report(rt, args.max_cycles or DEFAULT_MAX_CYCLES, args.junit)
        except PlcRuntimeError as exc:  # outside a suite (a suite's own error fails its tests)
            print(f"runtime error after {rt.cycle_count} cycles: {exc}", file=sys.stderr)
            return 3
        print("\n".join(lines))
        return 0 if result.ok else 1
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


def main(argv: list[str] | None = None) -> int:
    argv = sys.argv[1:] if argv is None else argv
    debug = "--debug" in argv
    try:
        args = _parser().parse_args(argv)
        _check(args)
        return _run(args)
    except _UsageError as exc:
        if debug:
            traceback.print_exc()
        print(f"{PROG}: {exc}", file=sys.stderr)
        return 2
    except OSError as exc:  # e.g. the JUnit file cannot be written
        if debug:
            traceback.print_exc()
        print(f"{PROG}: {exc}", file=sys.stderr)
        return 2


if __name__ == "__main__":
    sys.exit(main())
