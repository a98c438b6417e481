"""ADS fake target throughput: pyads round trips by handle, and loss-free notification rate.

Run: ``python benchmarks/bench_ads.py [--seconds S] [--compare-seconds S]``. Prints one line per
figure.

0. Against ``pyads.testserver`` (``--compare``, on by default): the served cell (``python -m
   fakes serve --speed realtime``, its PLC at 1 kHz) and pyads' test server (AdvancedHandler with
   50 UDINTs), each in its own process, read by one pyads client process in the same run, in
   turns of 0.25 s (so that the machine's load, shared with others, falls on both alike): reads
   by handle and sum reads of 50 variables per second and their ratio (goals >= 1.5 and >= 1.0);
   then the PLC's on-time cycles with 10 clients reading as fast as they can (goal >= 99.9 %)
   beside those of a bare paced thread in another process meanwhile (the machine's own share),
   the PLC's late cycles that began late apart from those that ran long, and its cycle rate
   while one connection asks for 10 000 subscriptions. Also the servers' CPU time per request
   (beyond the fake's idle PLC work), which a loaded machine disturbs less than the rates, and
   the load average. The fake answers these reads with its native front end
   (``fakes.ads.native``) where it is built, polling for a client's next request;
   ``CELLCTL_ADS_POLL_US=0`` measures it without polling, ``CELLCTL_ADS_NATIVE=0`` its Python
   path.

1. Round trips: an in-process server on the double image (stepped clock, so the PLC never holds
   the lock), pyads reading one UDINT by handle in a loop; also writes by handle and sum reads.
2. Notifications: ``python -m fakes serve --speed N`` in a subprocess serving the fixture ST
   project or the composed cell (config/sim.yaml), pyads subscribed to the cycle counter in
   server-cycle mode (every cycle); for each speed the delivered samples per second and the count
   lost (gaps in the counter).
"""

from __future__ import annotations

import argparse
import ctypes
import itertools
import os
import re
import select
import struct
import subprocess
import sys
import threading
import time
from pathlib import Path
from typing import Any

import pyads

REPO = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(REPO))

from fakes.serve import CellService  # noqa: E402
from tests.integration.ads.conftest import DoubleTarget  # noqa: E402

FIXTURE = REPO / "tests" / "integration" / "ads" / "plc_fixture" / "AdsFixture.plcproj"
STALL_NS = 500_000  # a wake-up or cycle this late was held off its core (or the GIL)
QUIET_VARIABLE = "GVL_Ads.nSampleBufferSize"  # set once at start: on-change never fires
START_TIMEOUT_S = 180.0  # a cold soft PLC parse cache costs ~40 s for the cell


def bench_round_trips(seconds: float) -> None:
    service = CellService(DoubleTarget(), net_id="5.77.0.1.1.1", speed=None)
    with service:
        host, port = service.address
        plc = pyads.Connection(service.server.net_id_text, 851, f"{host}:{port}")
        plc.open()
        try:
            handle = plc.get_handle("GVL_Test.nCounter")
            udint = pyads.PLCTYPE_UDINT
            names = ["GVL_Test.nCounter", "GVL_Test.fValue", "GVL_Test.bFlag", "GVL_IO.nInput"]
            for label, op in (
                ("read by handle", lambda: plc.read_by_name("", udint, handle=handle)),
                ("write by handle", lambda: plc.write_by_name("", 7, udint, handle=handle)),
                ("sum read of 4 names", lambda: plc.read_list_by_name(names)),
            ):
                op()
                count = 0
                start = time.perf_counter()
                while time.perf_counter() - start < seconds:
                    op()
                    count += 1
                elapsed = time.perf_counter() - start
                print(f"pyads {label}: {count / elapsed:,.0f} round trips/s "
                      f"({1e6 * elapsed / count:.0f} us each)")  # fmt: skip
            plc.release_handle(handle)
        finally:
            plc.close()


# what to serve -> the UDINT that counts PLC cycles in it
TARGETS = {
    "fixture": (["--project", str(FIXTURE)], "GVL_Fx.nCounter"),
    "cell": (["--config", str(REPO / "config" / "sim.yaml")], "GVL_Ads.stStatus.nCycleCount"),
}


def _serve(target: list[str], speed: str, net_id: str) -> tuple[subprocess.Popen[str], int]:
    proc = subprocess.Popen(
        [sys.executable, "-m", "fakes", "serve", *target, "--port", "0",
         "--net-id", net_id, "--speed", speed],
        stdout=subprocess.PIPE, stderr=subprocess.DEVNULL, text=True, cwd=REPO,
        env={**os.environ, "PYTHONUNBUFFERED": "1"},
    )  # fmt: skip
    assert proc.stdout is not None
    ready, _, _ = select.select([proc.stdout], [], [], START_TIMEOUT_S)
    match = re.match(r"listening [\d.]+:(\d+) ", proc.stdout.readline()) if ready else None
    if match is None:
        proc.kill()
        raise RuntimeError("the served cell did not start")
    return proc, int(match.group(1))


def bench_notifications(seconds: float, speeds: list[str], target_name: str, run: int) -> None:
    target, counter = TARGETS[target_name]
    for n, speed in enumerate(speeds):
        net_id = f"5.77.{run}.{n + 1}.1.1"
        proc, port = _serve(target, speed, net_id)
        try:
            plc = pyads.Connection(net_id, 851, f"127.0.0.1:{port}")
            plc.open()
            values: list[int] = []
            lock = threading.Lock()

            def on_sample(
                notification: object,
                _name: str,
                conn: pyads.Connection = plc,
                out: list[int] = values,
                guard: threading.Lock = lock,
            ) -> None:
                _, _, value = conn.parse_notification(notification, pyads.PLCTYPE_UDINT)
                with guard:
                    out.append(value)

            attr = pyads.NotificationAttrib(
                ctypes.sizeof(pyads.PLCTYPE_UDINT), pyads.ADSTRANS_SERVERCYCLE, 10, 0
            )
            handles = plc.add_device_notification(counter, attr, on_sample)
            assert handles is not None
            time.sleep(seconds)
            plc.del_device_notification(*handles)
            plc.close()
        finally:
            proc.terminate()
            proc.wait(10)
        with lock:
            got = list(values)
        lost = sum(b - a - 1 for a, b in itertools.pairwise(got) if b - a > 1)
        rate = len(got) / seconds
        print(f"notifications, {target_name} at speed {speed}: {rate:,.0f} samples/s, {lost} lost")


_TESTSERVER = """
import sys, time, pyads
from pyads.testserver import AdsTestServer, AdvancedHandler, PLCVariable
handler = AdvancedHandler()
for i in range(50):
    handler.add_variable(PLCVariable(f"GVL.v{i}", i, pyads.constants.ADST_UINT32, "UDINT"))
server = AdsTestServer(handler=handler, ip_address="127.0.0.1", port=0, logging=False)
server.start()
print("listening 127.0.0.1:%d" % server.server.getsockname()[1], flush=True)
sys.stdin.read()
"""


_RATES = """
import os, sys, time, pyads
seconds, window_s = float(sys.argv[1]), float(sys.argv[2])
targets = []  # (net id, port, handle name, sum-read names, server pid)
for spec in sys.argv[3:]:
    net_id, port, handle_name, names, pid = spec.split(";")
    plc = pyads.Connection(net_id, 851, "127.0.0.1:" + port)
    plc.open()
    targets.append((plc, handle_name, names.split(","), int(pid)))
tick_s = 1 / os.sysconf("SC_CLK_TCK")

def cpu_s(pid):
    with open(f"/proc/{pid}/stat") as f:
        fields = f.read().rsplit(")", 1)[1].split()
    return (int(fields[11]) + int(fields[12])) * tick_s  # utime + stime

idle = []  # each server's own work (the fake's PLC), CPU seconds per second
for _, _, _, pid in targets:
    cpu0, t0 = cpu_s(pid), time.perf_counter()
    time.sleep(1.0)
    idle.append((cpu_s(pid) - cpu0) / (time.perf_counter() - t0))
ops = []
for plc, handle_name, names, _ in targets:
    handle = plc.get_handle(handle_name)
    ops.append((
        lambda plc=plc, handle=handle: plc.read_by_name("", pyads.PLCTYPE_UDINT, handle=handle),
        lambda plc=plc, names=names: plc.read_list_by_name(names),
    ))
# Windows alternate between the servers (and which goes first), so that a change in the
# machine's load falls on both alike.
count = [[0, 0] for _ in targets]
busy_s = [[0.0, 0.0] for _ in targets]
cpu = [[0.0, 0.0] for _ in targets]
turns = [[[], []] for _ in targets]  # the rate of every turn
rounds = max(1, round(seconds / window_s))
for r in range(rounds):
    for kind in (0, 1):
        order = range(len(targets)) if r % 2 == 0 else reversed(range(len(targets)))
        for i in order:
            op, pid = ops[i][kind], targets[i][3]
            op()
            n, start, cpu0 = 0, time.perf_counter(), cpu_s(pid)
            while time.perf_counter() - start < window_s:
                op()
                n += 1
            elapsed = time.perf_counter() - start
            count[i][kind] += n
            turns[i][kind].append(n / elapsed)
            busy_s[i][kind] += elapsed
            cpu[i][kind] += cpu_s(pid) - cpu0 - idle[i] * elapsed
# per server: reads by handle/s, sum reads/s, and its CPU per request of each kind (us)
for i in range(len(targets)):
    rates = [count[i][k] / busy_s[i][k] for k in (0, 1)]
    print(*rates, *(1e6 * cpu[i][k] / count[i][k] for k in (0, 1)))
# the median over rounds of the first target's rate over the second's in the same round
ratios = [sorted(a / b for a, b in zip(turns[0][k], turns[1][k])) for k in (0, 1)]
print(*(r[len(r) // 2] for r in ratios))
"""

Target = tuple[str, int, str, list[str], int]  # net id, port, handle name, sum names, pid


def _rates(targets: list[Target], seconds: float, window_s: float = 0.25) -> list[list[float]]:
    """Per target: reads by handle/s and sum reads/s of one pyads client in its own process,
    in windows of ``window_s`` taking turns between the targets, and the server's CPU time
    per request of each kind (us, beyond what it spends idle); last, the median over the rounds
    of the first target's rate over the second's, of each kind."""
    specs = [
        f"{net_id};{port};{handle};{','.join(names)};{pid}"
        for net_id, port, handle, names, pid in targets
    ]
    out = subprocess.run(
        [sys.executable, "-c", _RATES, str(seconds), str(window_s), *specs],
        capture_output=True, text=True, timeout=seconds * 4 + 120, check=True,
    ).stdout  # fmt: skip
    return [[float(x) for x in line.split()] for line in out.splitlines()]


def bench_compare(seconds: float) -> None:
    net_id = "5.77.9.1.1.1"
    proc, port = _serve(TARGETS["cell"][0], "realtime", net_id)
    ts = subprocess.Popen(
        [sys.executable, "-c", _TESTSERVER], stdin=subprocess.PIPE, stdout=subprocess.PIPE,
        stderr=subprocess.DEVNULL, text=True,
    )  # fmt: skip
    assert ts.stdout is not None and ts.stdin is not None
    try:
        ts_port = int(ts.stdout.readline().split(":")[1])
        plc = pyads.Connection(net_id, 851, f"127.0.0.1:{port}")
        plc.open()
        names = _cell_names(plc, 50)
        plc.close()
        ref_names = [f"GVL.v{i}" for i in range(50)]
        fake, ref, medians = _rates(
            [
                (net_id, port, TARGETS["cell"][1], names, proc.pid),
                ("5.77.9.2.1.1", ts_port, "GVL.v0", ref_names, ts.pid),
            ],
            seconds,
        )
        ts.stdin.close()
        ts.wait(10)
        load = os.getloadavg()[0]
        on_time = _on_time_with_clients(net_id, port, 10, seconds)
        subscribed_hz = _rate_with_subscriptions(net_id, port, 10_000, 3.0)
    finally:
        if ts.poll() is None:
            ts.kill()
        proc.terminate()
        proc.wait(10)
    print(f"(load average {load:.1f} on {os.cpu_count()} cores; each server read in turns "
          f"of 0.25 s for {seconds:g} s per kind; then 10 clients for {seconds:g} s)")  # fmt: skip
    print(f"read by handle: fake {fake[0]:,.0f}/s, pyads.testserver {ref[0]:,.0f}/s, "
          f"ratio {fake[0] / ref[0]:.2f} (goal >= 1.5; median of the rounds' ratios "
          f"{medians[0]:.2f})")  # fmt: skip
    print(f"sum read of 50: fake {fake[1]:,.0f}/s, pyads.testserver {ref[1]:,.0f}/s, "
          f"ratio {fake[1] / ref[1]:.2f} (goal >= 1.0; median of the rounds' ratios "
          f"{medians[1]:.2f})")  # fmt: skip
    print(f"server CPU per read by handle: fake {fake[2]:.0f} us, "
          f"pyads.testserver {ref[2]:.0f} us; per sum read of 50: fake "
          f"{fake[3]:.0f} us, pyads.testserver {ref[3]:.0f} us")  # fmt: skip
    print(f"PLC cycles on time with 10 clients reading flat out: {on_time:.3%} (goal >= 99.9 %; "
          f"load average {os.getloadavg()[0]:.1f})")  # fmt: skip
    print(f"PLC rate while one client asks for 10 000 subscriptions: {subscribed_hz:,.0f} Hz")


def _cell_names(plc: pyads.Connection, count: int) -> list[str]:
    """``count`` scalar variables of the cell: the members of its status block."""
    names: list[str] = []
    for symbol in plc.get_all_symbols():
        if symbol.symbol_type in ("UDINT", "DINT", "LREAL", "REAL", "BOOL", "UINT", "INT"):
            names.append(symbol.name)
    for member in _members(plc, "GVL_Ads.stStatus") + _members(plc, "GVL_Ads.stParams"):
        if len(names) >= count:
            break
        names.append(member)
    if len(names) < count:
        raise RuntimeError(f"the cell offers {len(names)} scalar variables, not {count}")
    return names[:count]


def _members(plc: pyads.Connection, name: str) -> list[str]:
    from fakes.ads.entries import decode_datatype_entry

    type_name = str(plc.get_symbol(name).symbol_type)
    raw = plc.read_write(
        0xF011, 0, ctypes.c_ubyte * 65536, type_name, pyads.PLCTYPE_STRING, check_length=False
    )
    entry, _ = decode_datatype_entry(bytes(raw))
    return [f"{name}.{m.name}" for m in entry.sub_items if m.size <= 8 and not m.sub_items]


def _control(port: int, net_id: str, cmd: str) -> Any:
    from fakes.ads.control import ControlClient

    with ControlClient("127.0.0.1", port, net_id) as control:
        return control.call(cmd)


_READER = """
import sys, time, pyads
net_id, port, name, seconds = sys.argv[1], sys.argv[2], sys.argv[3], float(sys.argv[4])
plc = pyads.Connection(net_id, 851, "127.0.0.1:" + port)
plc.open()
handle = plc.get_handle(name)
count, end = 0, time.monotonic() + seconds
while time.monotonic() < end:
    plc.read_by_name("", pyads.PLCTYPE_UDINT, handle=handle)
    count += 1
print(count)
"""


_PACED = """
import os, sys, time
# The PLC clock's pacing and priority, without its work or an interpreter shared with others.
seconds, stall_ns, period_ns = float(sys.argv[1]), int(sys.argv[2]), 1_000_000
try:
    os.sched_setscheduler(0, os.SCHED_FIFO, os.sched_param(1))
except OSError:
    pass
start, k, late, stalls = time.monotonic_ns(), 0, 0, 0
while k * period_ns < seconds * 1e9:
    due = start + k * period_ns
    now = time.monotonic_ns()
    if now < due:
        time.sleep((due - now) / 1e9)
    woke = time.monotonic_ns()
    stalls += woke - due >= stall_ns  # the machine held a real-time thread off its core
    k += 1
    late += woke > start + k * period_ns
print(k, late, stalls)
"""


def _on_time_with_clients(net_id: str, port: int, clients: int, seconds: float) -> float:
    """Share of PLC cycles on time while ``clients`` processes read by handle flat out; also
    the share of a bare paced thread in another process at the same time (the machine's own
    lateness, which no server design removes)."""
    stats = _control(port, net_id, "stats")
    before, waits_before = stats["clock"], stats["gate_waits"]
    backup_before = stats["backup_cycles"]
    native_before, python_before = stats["native_requests"], stats["server"]["requests"]
    polls_before = stats["native_polls"]
    start_ns = time.monotonic_ns()
    paced = subprocess.Popen(
        [sys.executable, "-c", _PACED, str(seconds), str(STALL_NS)],
        stdout=subprocess.PIPE,
        text=True,
    )
    readers = [
        subprocess.Popen(
            [sys.executable, "-c", _READER, net_id, str(port), TARGETS["cell"][1], str(seconds)],
            stdout=subprocess.PIPE,
            stderr=subprocess.DEVNULL,
            text=True,
        )
        for _ in range(clients)
    ]
    reads = sum(int(r.communicate(timeout=seconds + 60)[0] or 0) for r in readers)
    stats = _control(port, net_id, "stats")
    after, waits = stats["clock"], stats["gate_waits"] - waits_before
    backup = stats["backup_cycles"] - backup_before
    native = stats["native_requests"] - native_before
    in_python = stats["server"]["requests"] - python_before
    polls = [a - b for a, b in zip(stats["native_polls"], polls_before, strict=True)]
    overruns = _control(port, net_id, "overruns")
    bare = paced.communicate(timeout=seconds + 60)[0].split()
    bare_cycles, bare_late = int(bare[0]), int(bare[1])
    stalls = int(bare[2])
    cycles = after["cycles"] - before["cycles"]
    late = after["overruns"] - before["overruns"]
    # The PLC's late cycles that began 0.5 ms or more after their time (held off the core or
    # the interpreter lock), the others ran long.
    recent = [o for o in overruns if o[0] >= start_ns][-late:] if late else []
    held_off = sum(1 for due, began, _ in recent if began - due >= STALL_NS)
    print(f"  ({clients} clients: {reads / seconds:,.0f} reads/s together, {native:,} "
          f"answered natively ({polls[1]:,} while polling, {polls[0]:,} polls), "
          f"{in_python:,} in Python; {cycles} cycles, {late} late, {backup} run by the "
          f"backup thread, {waits} requests waited for an overdue cycle; a bare paced "
          f"thread meanwhile: {bare_cycles} cycles, "
          f"{bare_late} late, {1 - bare_late / max(bare_cycles, 1):.3%} on time, "
          f"woken 0.5 ms late or more {stalls} times; of the PLC's {len(recent)} late cycles "
          f"logged, {held_off} began 0.5 ms late or more, {len(recent) - held_off} ran "
          f"long)")  # fmt: skip
    return 1.0 - late / max(cycles, 1)


def _rate_with_subscriptions(net_id: str, port: int, requests: int, seconds: float) -> float:
    """The PLC's cycle rate while one connection holds what it got of ``requests``
    subscriptions (on-change, on a variable that stays put), asked 500 per sum command."""
    from fakes.ads.codec import ReadWriteRequest, decode_data_response
    from fakes.ads.constants import ADSIGRP_SUMUP_ADDDEVNOTE, Command
    from tests.integration.ads.rawclient import RawClient

    client = RawClient(("127.0.0.1", port), net_id)
    symbol = _symbol_address(client)
    accepted = refused = 0
    for start in range(0, requests, 500):
        count = min(500, requests - start)
        # ig, io, length 4, on change (4), max delay 0, cycle time 0
        note = struct.pack("<IIIIII16s", *symbol, 4, 4, 0, 0, bytes(16))
        request = ReadWriteRequest(ADSIGRP_SUMUP_ADDDEVNOTE, count, 8 * count, note * count)
        code, data = decode_data_response(client.request(851, Command.READ_WRITE, request).data)
        results = (
            [struct.unpack_from("<I", data, 8 * k)[0] for k in range(count)] if not code else []
        )
        accepted += sum(1 for r in results if r == 0)
        refused += count - sum(1 for r in results if r == 0)
    before = _control(port, net_id, "stats")["service_cycles"]
    start_s = time.monotonic()
    time.sleep(seconds)
    cycles = _control(port, net_id, "stats")["service_cycles"] - before
    elapsed_s = time.monotonic() - start_s
    client.close()
    print(f"  ({accepted} subscriptions accepted, {refused} refused)")
    return cycles / elapsed_s


def _symbol_address(client: Any) -> tuple[int, int]:
    """(index group, offset) of ``QUIET_VARIABLE`` from its symbol entry."""
    from fakes.ads.codec import ReadWriteRequest, decode_data_response
    from fakes.ads.constants import ADSIGRP_SYM_INFOBYNAMEEX, Command
    from fakes.ads.entries import decode_symbol_entry

    request = ReadWriteRequest(ADSIGRP_SYM_INFOBYNAMEEX, 0, 4096, QUIET_VARIABLE.encode() + b"\0")
    _, data = decode_data_response(client.request(851, Command.READ_WRITE, request).data)
    symbol, _ = decode_symbol_entry(data)
    return symbol.index_group, symbol.index_offset


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("--seconds", type=float, default=3.0)
    parser.add_argument(
        "--compare-seconds", type=float, default=8.0, help="per kind and server, in 0.25 s turns"
    )
    parser.add_argument("--no-compare", action="store_true", help="skip the pyads.testserver part")
    parser.add_argument("--speeds", default="realtime,5,max")
    parser.add_argument("--targets", default="fixture,cell", help="fixture (small ST) and/or cell")
    args = parser.parse_args()
    if not args.no_compare:
        bench_compare(args.compare_seconds)
    bench_round_trips(args.seconds)
    for run, name in enumerate(args.targets.split(","), start=1):
        bench_notifications(args.seconds, args.speeds.split(","), name, run)


if __name__ == "__main__":
    main()
