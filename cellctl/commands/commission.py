"""``cellctl commission servo-lag | stiffness``: measure the cell before its first pass.

Each runs one PLC measurement (plc/README.md, "Commissioning"; the PLC moves the tool with its
safety checks, the supervisor keeps the heartbeat and records), fits the result, prints it with
the parameter values it proposes, and writes the measured values into the target's entry of
``config/cell.yaml`` (``--cell-config``) only when confirmed: at the prompt, or with ``--yes``.
Exit status 0 when measured (written or not), 1 when the PLC refused or ended the measurement
early, 2 for a user error.
"""

from __future__ import annotations

import argparse
import json
import sys
import time
from pathlib import Path
from typing import Any

from cellctl import commissioning
from cellctl.cellfile import set_target_fields
from cellctl.commands.passes import _sigterm_as_interrupt, add_log_options, metadata, open_sink
from cellctl.commissioning import CommissionError
from cellctl.config import DEFAULT_CELL_CONFIG
from cellctl.errors import UserError
from cellctl.stream import SampleStream
from cellctl.target import Connection, add_target_options, connect

ORDER = 40
RANGE_BELOW = 0.5  # proposed stiffness range: half the softest slope measured ...
RANGE_ABOVE = 1.5  # ... to 1.5 times the stiffest [-]


def register(sub: argparse._SubParsersAction[argparse.ArgumentParser]) -> None:
    p = sub.add_parser(
        "commission",
        help="measure the cell: servo lag, contact stiffness (into cell.yaml on confirmation)",
        description=__doc__,
        formatter_class=argparse.RawDescriptionHelpFormatter,
    )
    kinds = p.add_subparsers(dest="measurement", metavar="MEASUREMENT", required=True)
    lag = kinds.add_parser(
        "servo-lag",
        help="velocity steps in free space: transport delay and lag of the drives",
        description=(
            "From ARMED (or IDLE: armed first) with the tool in free space, the PLC commands small "
            "velocity steps along one axis (the first away from the surface, each pair back to "
            "the start); the commanded and measured velocity are fitted with a first- and a "
            "second-order lag plus a transport delay. Proposes fTauHat; writes servo_lag_s and "
            "delay_cycles into cell.yaml when confirmed."
        ),
    )
    lag.add_argument("--axis", choices=sorted(commissioning.AXES), default="z", help="(z)")
    lag.add_argument("--step-velocity", type=float, default=10.0, metavar="MM_PER_S",
                     help="height of the steps (default 10 mm/s)")  # fmt: skip
    lag.add_argument("--step-time", type=float, default=0.3, metavar="S",
                     help="each level held this long (default 0.3 s)")  # fmt: skip
    lag.add_argument("--pairs", type=int, default=3, metavar="N",
                     help="up/down step pairs (default 3)")  # fmt: skip
    _common(lag)
    lag.set_defaults(func=run_servo_lag)
    st = kinds.add_parser(
        "stiffness",
        help="guarded touch and stepwise penetration (Table I): contact stiffness k_e",
        description=(
            "From ARMED (or IDLE) with the tool a few mm above the workpiece, the PLC touches it "
            "slowly along -q1, then presses in steps of --force-step up to --force-max, resting "
            "at each; force over penetration is fitted (k_e, a knee) as `cellctl stiffness fit` "
            "does, and the tool retracts. Every sample goes to the MCAP log. Proposes the "
            "stiffness range of the parameter block; writes stiffness_range_n_per_m into "
            "cell.yaml when confirmed (the same range, half the softest to 1.5 times the "
            "stiffest slope measured)."
        ),
    )
    st.add_argument("--touch-speed", type=float, default=5.0, metavar="MM_PER_S",
                    help="guarded touch speed (default 5 mm/s)")  # fmt: skip
    st.add_argument("--touch-force", type=float, default=1.0, metavar="N",
                    help="touch detected above this force (default 1 N)")  # fmt: skip
    st.add_argument("--force-step", type=float, default=1.0, metavar="N",
                    help="force between two points (default 1 N)")  # fmt: skip
    st.add_argument("--force-max", type=float, default=20.0, metavar="N",
                    help="highest level (default 20 N)")  # fmt: skip
    st.add_argument("--dwell", type=float, default=0.4, metavar="S",
                    help="rest at each point (default 0.4 s)")  # fmt: skip
    st.add_argument("--depth-max", type=float, default=10.0, metavar="MM",
                    help="no deeper past the touch (default 10 mm)")  # fmt: skip
    _common(st)
    st.set_defaults(func=run_stiffness)


def _common(p: argparse.ArgumentParser) -> None:
    add_target_options(p)
    add_log_options(p)
    p.add_argument("--yes", action="store_true", help="write into cell.yaml without asking")
    p.add_argument("--json", action="store_true", help="print the result as one JSON object")


def _positive(args: argparse.Namespace, *names: str) -> None:
    for name in names:
        if getattr(args, name) <= 0:
            raise UserError(f"--{name.replace('_', '-')} must be > 0, got {getattr(args, name)}")


def run_servo_lag(args: argparse.Namespace) -> int:
    _sigterm_as_interrupt()  # a service manager's stop ends it safely, as Ctrl-C
    _positive(args, "step_velocity", "step_time", "pairs")
    setup = {"fStepVelocity": args.step_velocity / 1e3, "fStepTime": args.step_time,
             "nStepPairs": args.pairs}  # fmt: skip
    with connect(args) as conn:
        meta = metadata(conn, args, {"command": "commission servo-lag"})
        with open_sink(conn, args, meta) as sink:
            stream = SampleStream(conn.session, conn.session.types)
            try:
                report = commissioning.servo_lag(
                    conn.client, stream, axis=args.axis, setup=setup, sink=sink
                )
            except CommissionError as exc:
                return _failed(exc, sink)
        tau = round(report.fit.best.tau_s, 4)
        values = {"servo_lag_s": tau, "delay_cycles": report.fit.best.delay_cycles}
        result: dict[str, Any] = {"axis": args.axis, **report.fit.as_dict()}
        result["proposed"] = {"fTauHat": tau}
        text = [f"servo lag, axis {args.axis}:", *_indented(report.fit.text()),
                f"proposed: fTauHat = {tau:g}  (cellctl params set fTauHat={tau:g})"]  # fmt: skip
        return _finish(args, conn, values, result, text)


def run_stiffness(args: argparse.Namespace) -> int:
    _sigterm_as_interrupt()  # a service manager's stop ends it safely, as Ctrl-C
    _positive(args, "touch_speed", "touch_force", "force_step", "force_max", "dwell", "depth_max")
    setup = {"fTouchSpeed": args.touch_speed / 1e3, "fTouchForce": args.touch_force,
             "fForceStep": args.force_step, "fForceMax": args.force_max,
             "fDwellTime": args.dwell, "fDepthMax": args.depth_max / 1e3}  # fmt: skip
    if args.log is None:  # the measurement is always logged
        stamp = time.strftime("%Y%m%dT%H%M%SZ", time.gmtime())
        args.log = Path("out") / f"commission-stiffness-{stamp}.mcap"
    with connect(args) as conn:
        meta = metadata(conn, args, {"command": "commission stiffness"})
        with open_sink(conn, args, meta) as sink:
            stream = SampleStream(conn.session, conn.session.types)
            try:
                report = commissioning.stiffness(conn.client, stream, setup=setup, sink=sink)
            except CommissionError as exc:
                return _failed(exc, sink)
        k = report.fit.k_e_n_per_m
        low, high = report.range_n_per_m
        # one range for both: the estimator's clip and the stability pre-check of cell.yaml,
        # with a margin around the slopes this workpiece showed
        k_min, k_max = float(round(RANGE_BELOW * low)), float(round(RANGE_ABOVE * high))
        values = {"stiffness_range_n_per_m": [k_min, k_max]}
        proposed = {"fStiffnessMin": k_min, "fStiffnessInit": float(round(k)),
                    "fStiffnessMax": k_max}  # fmt: skip
        result: dict[str, Any] = {
            "stiffness_n_per_m": k,
            "stiffness_std_n_per_m": report.fit.k_e_std_n_per_m,
            "intercept_n": report.fit.intercept_n,
            "knee": None if report.fit.knee is None else vars(report.fit.knee),
            "points": [
                [float(x), float(f)] for x, f in zip(report.depth_m, report.force_n, strict=True)
            ],
            "range_n_per_m": [low, high],
            "proposed": proposed,
            "log": str(args.log),
        }
        sets = " ".join(f"{name}={value:g}" for name, value in proposed.items())
        text = ["contact stiffness:", *_indented(report.fit.text()),
                f"proposed: {sets}  (cellctl params set {sets})", f"log: {args.log}"]  # fmt: skip
        return _finish(args, conn, values, result, text)


def _indented(text: str) -> list[str]:
    return [f"  {line}" for line in text.splitlines()]


def _failed(exc: CommissionError, sink: Any) -> int:
    if sink is not None:
        sink.write_event("error", str(exc))
    print(f"cellctl: {exc}", file=sys.stderr)
    return 1


def _finish(
    args: argparse.Namespace,
    conn: Connection,
    values: dict[str, Any],
    result: dict[str, Any],
    text: list[str],
) -> int:
    """Print the result, ask (or --yes) and write the values into the target's cell.yaml entry."""
    file = Path(args.cell_config) if args.cell_config else DEFAULT_CELL_CONFIG
    name = conn.target.name if conn.target.config is not None else None
    shown = ", ".join(f"{k}: {v}" for k, v in values.items())
    if not args.json:
        print("\n".join(text))
    written = False
    note = ""
    if name is None:
        note = f"not written: --ads names no target of {file} (measured: {shown})"
    elif _confirm(args, f"write {shown} into {file} (targets.{name})?"):
        set_target_fields(file, name, values)
        written = True
        note = f"written into {file} (targets.{name}): {shown}"
    else:
        note = f"not written into {file} (give --yes, or answer y)"
    result["cell_config"] = {"file": str(file), "target": name, "values": values,
                             "written": written}  # fmt: skip
    if args.json:
        print(json.dumps(result))
    else:
        print(note)
    return 0


def _confirm(args: argparse.Namespace, question: str) -> bool:
    if args.yes:
        return True
    if not sys.stdin.isatty():
        return False
    sys.stderr.write(f"{question} [y/N] ")
    sys.stderr.flush()
    return sys.stdin.readline().strip().lower() in ("y", "yes")
