"""``python -m fakes.netft``: serve a fake Net F/T on loopback until SIGINT/SIGTERM.

    python -m fakes.netft [--host 127.0.0.1] [--rdt-port 0] [--http-port 0] [--rate-hz 1000]
                          [--load FX FY FZ | --plant [--tool-mass-kg M] [--contact-n FX FY FZ]]
                          [--drop K,K..] [--duplicate K,K..] [--reorder K,K..]
                          [--drop-rate P] [--duplicate-rate P] [--reorder-rate P] [--seed S]
                          [--saturate] [--status-word 0x80010000] [--start-sequence N]

Prints one line once both services accept requests:
``netft rdt HOST:PORT http HOST:PORT`` (port 0 picks free ports). Fault numbers K are datagram
numbers counted from 0 at each start request.
"""

from __future__ import annotations

import argparse
import signal
import sys
import threading
from collections.abc import Sequence

from fakes.netft.box import NetFtBox, WireFaults
from fakes.netft.server import NetFtServer
from fakes.netft.sources import FixedLoad, PlantSensor, Source


def _numbers(text: str) -> set[int]:
    try:
        return {int(t) for t in text.split(",") if t.strip()}
    except ValueError:
        raise argparse.ArgumentTypeError(
            f"expected datagram numbers like 3,10,11: {text!r}"
        ) from None


def _rate(text: str) -> float:
    value = float(text)
    if not 0.0 <= value <= 1.0:
        raise argparse.ArgumentTypeError(f"a probability is within 0..1, got {text}")
    return value


def build_parser() -> argparse.ArgumentParser:
    p = argparse.ArgumentParser(prog="python -m fakes.netft", description=__doc__.split("\n")[0])
    p.add_argument("--host", default="127.0.0.1")
    p.add_argument("--rdt-port", type=int, default=0)
    p.add_argument("--http-port", type=int, default=0)
    p.add_argument("--rate-hz", type=float, default=1000.0, help="RDT output rate")
    p.add_argument("--buffer-size", type=int, default=40, help="records per buffered datagram")
    src = p.add_mutually_exclusive_group()
    src.add_argument(
        "--load",
        type=float,
        nargs=3,
        metavar=("FX", "FY", "FZ"),
        help="a fixed force in N (default 0 0 0)",
    )
    src.add_argument("--plant", action="store_true", help="the plant's F/T sensor model")
    p.add_argument("--tool-mass-kg", type=float, default=0.0, help="with --plant")
    p.add_argument(
        "--contact-n",
        type=float,
        nargs=3,
        default=(0.0, 0.0, 0.0),
        metavar=("FX", "FY", "FZ"),
        help="contact force on the tool, with --plant",
    )
    p.add_argument("--drop", type=_numbers, default=set())
    p.add_argument("--duplicate", type=_numbers, default=set())
    p.add_argument("--reorder", type=_numbers, default=set())
    p.add_argument("--drop-rate", type=_rate, default=0.0)
    p.add_argument("--duplicate-rate", type=_rate, default=0.0)
    p.add_argument("--reorder-rate", type=_rate, default=0.0)
    p.add_argument("--seed", type=int, default=1)
    p.add_argument("--saturate", action="store_true", help="clip and flag saturation")
    p.add_argument("--status-word", type=lambda s: int(s, 0), default=None)
    p.add_argument("--start-sequence", type=int, default=0, help="first rdt_sequence")
    return p


def make_source(args: argparse.Namespace) -> Source:
    if args.plant:
        from fakes.plant import SensorParams

        contact = tuple(args.contact_n)
        params = SensorParams(sample_rate_hz=args.rate_hz, tool_mass_kg=args.tool_mass_kg)
        return PlantSensor(params, lambda: (contact[0], contact[1], contact[2]))
    fx, fy, fz = args.load or (0.0, 0.0, 0.0)
    return FixedLoad((fx, fy, fz))


def main(argv: Sequence[str] | None = None) -> int:
    args = build_parser().parse_args(argv)
    faults = WireFaults(
        drop=args.drop,
        duplicate=args.duplicate,
        reorder=args.reorder,
        drop_rate=args.drop_rate,
        duplicate_rate=args.duplicate_rate,
        reorder_rate=args.reorder_rate,
        seed=args.seed,
        saturate=args.saturate,
        status_word=args.status_word,
    )
    try:
        box = NetFtBox(
            make_source(args),
            rdt_rate_hz=args.rate_hz,
            buffer_size=args.buffer_size,
            initial_rdt_sequence=args.start_sequence,
            faults=faults,
        )
        server = NetFtServer(box, args.host, args.rdt_port, args.http_port)
    except (ValueError, OSError) as exc:
        print(f"fakes.netft: error: {exc}", file=sys.stderr)
        return 2
    stop = threading.Event()
    for sig in (signal.SIGINT, signal.SIGTERM):
        signal.signal(sig, lambda *_: stop.set())
    with server:
        (rh, rp), (hh, hp) = server.rdt_address, server.http_address
        print(f"netft rdt {rh}:{rp} http {hh}:{hp}", flush=True)
        stop.wait()
    return 0


if __name__ == "__main__":
    sys.exit(main())
