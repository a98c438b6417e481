"""``cellctl status`` and the requests: arm, disarm, tare, hold, resume, retract, stop, reset."""

from __future__ import annotations

import argparse
import json
import sys
import time
from typing import Any

from cellctl.contract import ContractError
from cellctl.progress import status_line
from cellctl.target import add_target_options, connect

ORDER = 10
WATCH_PERIOD_S = 0.2

# status field -> name printed (the subset an operator reads at a glance)
STATUS_FIELDS = {
    "eState": "state",
    "eFault": "fault",
    "bReady": "ready",
    "bContact": "contact",
    "fForceNormal": "force_normal_n",
    "fPosX": "x_m",
    "fPosY": "y_m",
    "fPosZ": "z_m",
    "fStiffness": "stiffness_n_per_m",
    "fTauEstimate": "tau_estimate_s",
    "nCycleCount": "cycle_count",
}

# request -> what it does (plc/README.md, "Requests")
REQUESTS = {
    "arm": "IDLE -> ARMED: enable the drives and tare the sensor",
    "disarm": "ARMED -> IDLE: disable the drives",
    "tare": "IDLE/ARMED: take a new sensor bias (tool in free space)",
    "hold": "pause the pass (free space: stop; contact: keep the force, freeze the path)",
    "resume": "continue a held pass",
    "retract": "move away to the retract height, then IDLE",
    "stop": "any state but FAULT -> IDLE at once (velocity 0, drives disabled)",
    "reset": "FAULT -> IDLE once every fault condition has cleared",
}


def register(sub: argparse._SubParsersAction[argparse.ArgumentParser]) -> None:
    p = sub.add_parser(
        "status",
        help="state, fault, ready, contact, force, position, stiffness estimate, cycle count",
        description="Read the PLC's stStatus once, or keep showing it with --watch.",
    )
    add_target_options(p)
    p.add_argument("--watch", action="store_true", help="keep showing it until Ctrl-C")
    p.add_argument("--json", action="store_true", help="print one JSON object (per line: --watch)")
    p.set_defaults(func=run_status)
    for name, text in REQUESTS.items():
        r = sub.add_parser(name, help=text, description=f"Request {name.upper()}: {text}.")
        add_target_options(r)
        r.add_argument("--json", action="store_true", help="print the outcome as JSON")
        r.set_defaults(func=run_request, request=name.upper())


def brief(status: dict[str, Any]) -> dict[str, Any]:
    return {out: status.get(key) for key, out in STATUS_FIELDS.items()}


def run_status(args: argparse.Namespace) -> int:
    with connect(args) as conn:
        started = time.monotonic()
        while True:
            status = conn.client.status()
            if args.json:
                print(json.dumps(brief(status)), flush=True)
            else:
                print(
                    status_line(status, None, time.monotonic() - started)
                    + f"  ready {status['bReady']}  cycle {status['nCycleCount']}",
                    flush=True,
                )
            if not args.watch:
                return 0
            try:
                time.sleep(WATCH_PERIOD_S)
            except KeyboardInterrupt:
                return 0


def run_request(args: argparse.Namespace) -> int:
    with connect(args) as conn:
        try:
            conn.client.request(args.request)
        except ContractError as exc:
            if args.json:
                print(
                    json.dumps({"request": args.request, "accepted": False, "reason": exc.reason})
                )
            print(f"cellctl: {exc}", file=sys.stderr)
            return 1
        state = conn.client.state()
        if args.json:
            print(json.dumps({"request": args.request, "accepted": True, "state": state}))
        else:
            print(f"{args.request} accepted; state {state}")
        return 0
