"""The simulated cell as a service: a stepped target + PLC clock + ADS server + control port.

``CellService`` owns the threads (clock, ADS transport) and tears them down on ``stop``. The
target is anything with an ``image`` (``PlcImage``) and ``step(cycles)``: the composed cell
(``fakes.cell.Cell``: soft PLC + plant + I/O map) or a bare soft PLC runtime. Each clock tick,
under the runtime lock, runs one PLC cycle (only while TwinCAT and the PLC are in RUN, as a
stopped PLC task does not execute) and then lets the ADS server sample notifications at the
cycle boundary.

Control commands (see ``fakes.ads.control``): drop, delay {ms}, step {cycles}, stats, state,
fail-write {count} and fail-rename {count} (the file service refuses the request after the next
``count``, see ``fakes.ads.files``), and the plant faults the target offers (freeze-sensor,
corrupt-sensor, drive-fault {axis}, shift-surface {mm}, estop, clear-faults), each mapped onto
the cell method of that name.
"""

from __future__ import annotations

import gc
import tempfile
import threading
from collections.abc import Callable
from dataclasses import asdict
from pathlib import Path
from typing import Any, Protocol

import structlog

from fakes.ads.clock import PERIOD_NS, CycleClock
from fakes.ads.constants import AdsState
from fakes.ads.control import PORT_CONTROL, ControlPort
from fakes.ads.notifications import Deferred
from fakes.ads.options import OptionsError, ServiceOptions
from fakes.ads.routes import Route, RouteTable
from fakes.ads.server import DEFAULT_NET_ID, AdsServer
from fakes.ads.transport import TransportLimits
from fakes.ads.udp import RouteService
from fakes.boot import report_load
from fakes.softplc.errors import PlcRuntimeError
from fakes.softplc.tables import PlcImage

log = structlog.get_logger(__name__)

__all__ = ["CellService", "CellTarget", "OptionsError", "RuntimeTarget", "ServiceOptions"]

DROP_AFTER_ANSWER_S = 0.05  # "drop" closes the sockets just after its own answer went out

# control command -> (cell method, argument name or None)
PLANT_FAULTS: dict[str, tuple[str, str | None]] = {
    "freeze-sensor": ("freeze_sensor", None),
    "corrupt-sensor": ("corrupt_sensor", None),
    "drive-fault": ("drive_fault", "axis"),
    "shift-surface": ("shift_surface", "mm"),
    "estop": ("estop", None),
    "clear-faults": ("clear_faults", None),
}


def _faults_of(target: object) -> object:
    """The object carrying a target's fault methods (``target.faults``, else the target)."""
    return getattr(target, "faults", target)


class SteppedTarget(Protocol):
    """What the service runs: a PLC image and a way to execute PLC cycles."""

    @property
    def image(self) -> PlcImage: ...

    def step(self, cycles: int = 1) -> None: ...


class RuntimeTarget:
    """A bare soft PLC runtime (``fakes.softplc`` ``Runtime``) as a stepped target."""

    def __init__(self, runtime: Any) -> None:
        self.runtime = runtime

    @property
    def image(self) -> PlcImage:
        image: PlcImage = self.runtime.image
        return image

    def step(self, cycles: int = 1) -> None:
        self.runtime.run(cycles)


class CellTarget:
    """The composed cell (soft PLC + plant + I/O map) as the service's stepped target."""

    def __init__(self, cell: Any) -> None:
        self.cell = cell

    @property
    def image(self) -> PlcImage:
        image: PlcImage = self.cell.runtime.image
        return image

    @property
    def faults(self) -> Any:
        """The cell carries the fault methods (freeze_sensor, estop, ...)."""
        return self.cell

    def step(self, cycles: int = 1) -> None:
        self.cell.step(cycles)


class CellService:
    """Composes target, clock and ADS server; ``start``/``stop`` or use as a context manager."""

    @classmethod
    def with_options(
        cls,
        target: SteppedTarget,
        options: ServiceOptions,
        files_root: Path | None = None,
        reload: Callable[[], SteppedTarget] | None = None,
    ) -> CellService:
        return cls(
            target,
            net_id=options.net_id,
            host=options.host,
            port=options.port,
            speed=options.speed,
            files_root=files_root,
            reload=reload,
            routes=list(options.routes),
            udp_port=options.effective_udp_port,
            allow_remote=options.allow_remote,
        )

    def __init__(
        self,
        target: SteppedTarget,
        net_id: str = DEFAULT_NET_ID,
        host: str = "127.0.0.1",
        port: int = 0,
        speed: float | None = 1.0,
        period_ns: int = PERIOD_NS,
        fault_target: object | None = None,
        files_root: Path | None = None,
        reload: Callable[[], SteppedTarget] | None = None,
        routes: list[Route] | None = None,
        udp_port: int | None = None,
        allow_remote: bool = False,
        limits: TransportLimits | None = None,
    ) -> None:
        self.target = target
        self.period_ns = period_ns
        self._files_tmp: tempfile.TemporaryDirectory[str] | None = None
        if files_root is None:
            self._files_tmp = tempfile.TemporaryDirectory(prefix="cellctl-ads-files-")
            files_root = Path(self._files_tmp.name)
        self.files_root = files_root
        self.server = AdsServer(
            target.image,
            net_id=net_id,
            host=host,
            port=port,
            files_root=files_root,
            limits=limits,
            routes=RouteTable(routes),
            allow_remote=allow_remote,
        )
        self._udp_bind = None if udp_port is None else (host, udp_port)
        self.udp: RouteService | None = None
        self.server.system.on_transition(self._system_changed)
        self.clock = CycleClock(
            self._cycle, self.server.lock, speed=speed, period_ns=period_ns,
            gate=self.server.gate, backup=True,
        )  # fmt: skip
        self.control = ControlPort()
        self.server.add_port(PORT_CONTROL, self.control, locked=False, loopback_only=True)
        self._explicit_faults = fault_target
        self._fault_target = fault_target if fault_target is not None else _faults_of(target)
        self._service_cycles = 0
        self._reload = reload
        self._reload_thread: threading.Thread | None = None
        self.reloads = 0
        self.reload_error: str | None = None
        self.plc_error: str | None = None  # the last PLC exception (the task stopped)
        self._register_commands()

    # --- lifecycle ------------------------------------------------------------------------

    def start(self) -> CellService:
        if self._udp_bind is not None:
            host, udp_port = self._udp_bind
            self.udp = RouteService(host, udp_port, self.server.net_id, self.server.routes)
        self.server.start()
        if self.udp is not None:
            self.udp.start()
        self.clock.start()
        return self

    def stop(self) -> None:
        self.clock.stop()
        if self.udp is not None:
            self.udp.stop()
        if self._reload_thread is not None:
            self._reload_thread.join(30.0)
        self.server.stop()
        if self._files_tmp is not None:
            self._files_tmp.cleanup()

    def __enter__(self) -> CellService:
        return self.start()

    def __exit__(self, *exc: object) -> None:
        self.stop()

    @property
    def address(self) -> tuple[str, int]:
        return self.server.address

    def listening_line(self) -> str:
        host, port = self.address
        return f"listening {host}:{port} net-id {self.server.net_id_text}"

    # --- the cycle ------------------------------------------------------------------------

    def _cycle(self) -> Deferred | None:
        if self.server.plc_running:
            try:
                self.target.step(1)
            except PlcRuntimeError as exc:
                # As on TwinCAT: an exception in the task stops the PLC; ADS stays up so the
                # supervisor sees it (port 851 reads STOP) and can restart it (write_control RUN).
                self.plc_error = str(exc)
                self.server.plc.state = AdsState.STOP
                log.error("PLC exception, PLC stopped", error=self.plc_error)
        self._service_cycles += 1
        # Notification time runs with the service's clock, so subscriptions keep their cadence
        # (and their stamps advance) even while the PLC application is stopped.
        return self.server.after_cycle(self._service_cycles * self.period_ns)

    def advance(self, cycles: int) -> None:
        """Run ``cycles`` PLC cycles now (stepped mode)."""
        self.clock.advance(cycles)

    # --- TwinCAT restart: reload the program ----------------------------------------------

    def _system_changed(self, old: AdsState, new: AdsState) -> None:
        # CONFIG -> RUN is TwinCAT's restart, which loads the boot project: the fake reloads its
        # program (fakes.boot). Loading takes a while, so it runs beside the clock; until it is
        # done the system reads INIT and port 851 does not exist, as on a target that starts.
        if self._reload is None or old != AdsState.CONFIG or new != AdsState.RUN:
            return
        self.server.system.state = AdsState.INIT
        self._reload_thread = threading.Thread(target=self._do_reload, name="plc-reload")
        self._reload_thread.daemon = True
        self._reload_thread.start()

    def _do_reload(self) -> None:
        assert self._reload is not None
        try:
            target = self._reload()
        except Exception as exc:
            # A program that does not load is refused: the old one runs on (from where it
            # paused), and the reason is left in the boot-data folder for the deploy to read.
            log.error("loading the boot project failed, the old program runs on", error=str(exc))
            report_load(self.files_root, str(exc))
            with self.server.lock:
                self.reload_error = str(exc)
                self.server.system.state = AdsState.RUN
            return
        report_load(self.files_root, None)
        with self.server.lock:
            self.target = target
            if self._explicit_faults is None:
                self._fault_target = _faults_of(target)
            self.server.load(target.image)
        # `serve` freezes the loaded program out of the cyclic collector; the old program's
        # cycles are collected once now, while the system still reads INIT, then frozen again.
        if gc.get_freeze_count():
            gc.unfreeze()
            gc.collect()
            gc.freeze()
        with self.server.lock:
            self.server.system.state = AdsState.RUN
            self.reloads += 1
            self.reload_error = None

    # --- control commands -----------------------------------------------------------------

    def stats(self) -> dict[str, Any]:
        return {
            "clock": asdict(self.clock.stats),
            "server": asdict(self.server.stats),
            "native_requests": self.server.native_requests,  # answered without the interpreter
            "native_polls": list(self.server.native_polls),  # polls for a next request, hits
            "transport": asdict(self.server.transport_stats),
            "notifications": asdict(self.server.plc.notifications.stats),
            "connections": self.server.connection_count(),
            "buffered_input_bytes": self.server.buffered_input_bytes,
            "handles": self.server.plc.handle_count(),
            "subscriptions": len(self.server.plc.notifications),
            "routes": [r.describe() for r in self.server.routes.routes()],
            "udp": None if self.udp is None else list(self.udp.address),
            "service_cycles": self._service_cycles,
            "gate_waits": self.server.gate.waits,  # requests that waited for an overdue cycle
            "backup_cycles": self.clock.backup_cycles,  # run by the clock's backup thread
            "reloads": self.reloads,
            "reload_error": self.reload_error,
            "plc_error": self.plc_error,
        }

    def _register_commands(self) -> None:
        register = self.control.register
        register("drop", self._cmd_drop)
        register("delay", self._cmd_delay)
        register("step", self._cmd_step)
        register("stats", lambda _: self.stats())
        register("overruns", lambda _: [list(o) for o in self.clock.overrun_log])
        register("state", self._cmd_state)
        register("fail-write", self._file_fault("write"))
        register("fail-rename", self._file_fault("rename"))
        for name, (method, arg) in PLANT_FAULTS.items():
            if callable(getattr(self._fault_target, method, None)):
                register(name, self._fault(method, arg))

    def _cmd_drop(self, _: dict[str, Any]) -> int:
        count = self.server.connection_count()
        timer = threading.Timer(DROP_AFTER_ANSWER_S, self.server.drop_connections)
        timer.daemon = True
        timer.start()
        return count

    def _cmd_delay(self, command: dict[str, Any]) -> float:
        delay_ms = float(command["ms"])
        if not 0 <= delay_ms <= 60_000:
            raise ValueError(f"delay must be 0..60000 ms, got {delay_ms}")
        self.server.answer_delay_s = delay_ms / 1000.0
        return delay_ms

    def _cmd_step(self, command: dict[str, Any]) -> int:
        cycles = int(command.get("cycles", 1))
        if not self.clock.stepped:
            raise ValueError("step needs the stepped clock (--speed stepped)")
        if not 0 <= cycles <= 10_000_000:
            raise ValueError(f"cycles must be 0..10000000, got {cycles}")
        self.advance(cycles)
        return self._service_cycles

    def _cmd_state(self, _: dict[str, Any]) -> dict[str, Any]:
        return {
            "system": self.server.system.state.name,
            "plc": self.server.plc.state.name,
            "cycles": self._service_cycles,
        }

    def _file_fault(self, op: str) -> Callable[[dict[str, Any]], Any]:
        def run(command: dict[str, Any]) -> int:
            count = int(command.get("count", 0))
            files = self.server.files
            if files is None:
                raise ValueError("this target has no file service")
            with self.server.lock:
                files.fail_after(op, count)
            return count

        return run

    def _fault(self, method: str, arg: str | None) -> Callable[[dict[str, Any]], Any]:
        def run(command: dict[str, Any]) -> Any:
            func = getattr(self._fault_target, method)
            with self.server.lock:
                if arg is None:
                    return func()
                return func(float(command[arg]) if arg == "mm" else int(command[arg]))

        return run
