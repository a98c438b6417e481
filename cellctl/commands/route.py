"""``cellctl route add | check``: the ADS route between this machine and a target.

TwinCAT serves ADS only to the machines in its route table. ``route add`` asks the target's UDP
service (port 48899) to add a route back to this machine; the user name and password of the
target's Windows or TwinCAT/BSD account come from ``--user`` / ``CELLCTL_ROUTE_USER`` and
``CELLCTL_ROUTE_PASSWORD``, or a prompt, and are never stored. ``route check`` asks the target
who it is and then opens an ADS session to it over the route.
"""

from __future__ import annotations

import argparse
import getpass
import json
import os
import socket
import sys

from cellctl.errors import UserError
from cellctl.target import Target, TargetError, add_target_options, resolve
from drivers import ads_route
from drivers.ads_session import AdsSession
from drivers.errors import DeviceError

ORDER = 85
ENV_USER = "CELLCTL_ROUTE_USER"
ENV_PASSWORD = "CELLCTL_ROUTE_PASSWORD"
DEFAULT_USER = "Administrator"  # TwinCAT's factory account on a CX


def register(sub: argparse._SubParsersAction[argparse.ArgumentParser]) -> None:
    p = sub.add_parser("route", help="add or check the ADS route to a target")
    verbs = p.add_subparsers(dest="verb", metavar="VERB", required=True)
    add = verbs.add_parser("add", help="add a route on the target back to this machine")
    check = verbs.add_parser("check", help="is the target there, and does ADS reach it?")
    for verb in (add, check):
        add_target_options(verb)
        verb.add_argument("--udp-port", type=int, default=ads_route.UDP_PORT, metavar="PORT",
                          help="the target's UDP service (default 48899)")  # fmt: skip
        verb.add_argument("--json", action="store_true", help="print JSON")
    add.add_argument("--user", help=f"account on the target (default ${ENV_USER}, else "
                     f"{DEFAULT_USER})")  # fmt: skip
    add.add_argument("--local-net-id", help="this machine's AMS NetId (default: cell.yaml's "
                     "local_net_id, else this machine's IP + .1.1)")  # fmt: skip
    add.add_argument("--local-host", help="this machine's address as the target reaches it "
                     "(default: the address that routes to the target)")  # fmt: skip
    add.add_argument("--route-name", help="the route's name on the target (default: host name)")
    add.set_defaults(func=run_add)
    check.set_defaults(func=run_check)


def _real_target(args: argparse.Namespace) -> Target:
    target = resolve(args)
    if target.sim or target.address is None:
        raise UserError(
            "a simulated cell started by cellctl needs no route; name a real target "
            "(--target NAME) or a running simulated target (--ads NETID@HOST:PORT)"
        )
    return target


def _local_address(host: str) -> str:
    """The address of this machine on the way to ``host`` (no packet is sent)."""
    with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as sock:
        try:
            sock.connect((host, ads_route.UDP_PORT))
        except OSError as exc:
            raise UserError(f"no way to {host} from this machine ({exc})") from None
        return str(sock.getsockname()[0])


def _password() -> str:
    password = os.environ.get(ENV_PASSWORD)
    if password is not None:
        return password
    if not sys.stdin.isatty():
        raise UserError(f"no password: set {ENV_PASSWORD} or run on a terminal to be asked")
    return getpass.getpass("password of the target's account: ")


def run_add(args: argparse.Namespace) -> int:
    target = _real_target(args)
    assert target.address is not None
    host = target.address.host
    local_host = args.local_host or _local_address(host)
    local_net_id = args.local_net_id or target.local_net_id or f"{local_host}.1.1"
    user = args.user or os.environ.get(ENV_USER) or DEFAULT_USER
    try:
        ads_route.add_route(
            host,
            local_net_id=local_net_id,
            local_host=local_host,
            route_name=args.route_name or socket.gethostname(),
            user=user,
            password=_password(),
            port=args.udp_port,
        )
    except ValueError as exc:
        raise UserError(str(exc)) from None
    except DeviceError as exc:
        raise TargetError(f"route add on {target.name}: {exc}") from None
    result = {"target": target.name, "local_net_id": local_net_id, "local_host": local_host}
    print(json.dumps(result) if args.json else
          f"route added on {target.name}: {local_net_id} at {local_host}")  # fmt: skip
    return 0


def run_check(args: argparse.Namespace) -> int:
    target = _real_target(args)
    assert target.address is not None
    try:
        who = ads_route.identify(target.address.host, args.udp_port)
    except DeviceError as exc:
        raise TargetError(f"route check on {target.name}: {exc}") from None
    result: dict[str, object] = {
        "target": target.name,
        "net_id": who.net_id,
        "computer_name": who.computer_name,
        "twincat_version": who.twincat_version,
        "net_id_matches": who.net_id == target.address.net_id,
    }
    try:
        with AdsSession(target.address, local_net_id=target.local_net_id, load_symbols=False) as s:
            result["ads_state"] = s.read_state()[0]
        result["ads"] = True
    except DeviceError as exc:
        result["ads"] = False
        result["ads_error"] = str(exc)
    if args.json:
        print(json.dumps(result))
    else:
        print(f"{target.name}: {who.computer_name} (TwinCAT {who.twincat_version}), "
              f"NetId {who.net_id}" + ("" if result["net_id_matches"] else
              f" — not {target.address.net_id} as configured"))  # fmt: skip
        print("ADS: reachable" if result["ads"] else f"ADS: not reachable ({result['ads_error']})")
    return 0 if result["ads"] and result["net_id_matches"] else 1
