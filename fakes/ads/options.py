"""Options of the served cell: the ``ads:`` and ``clock:`` sections of sim.yaml, and overrides.

``ads:`` keys: ``host`` (bind address; a non-loopback one also needs ``--allow-remote`` on the
command line, never the file), ``port`` (0 picks a free one), ``net_id``, ``udp_port`` (the
discovery/add-route service: 48899 by default, 0 a free port, ``off`` none; when ``port`` is 0
and no ``--udp-port`` is given on the command line, a free one, so parallel served cells do not
collide) and
``routes`` (a list of ``{name, net_id, host}``) and ``files`` (the directory behind the ADS file
service, relative to the sim.yaml; its ``boot/`` is the target's boot folder, ``fakes.boot``;
default: a temp dir per run). ``clock:`` has ``speed``. Pure validation: every
error names the source, the key and what is allowed.
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass, replace
from pathlib import Path
from typing import Any

from fakes.ads.clock import parse_speed
from fakes.ads.codec import parse_net_id
from fakes.ads.routes import Route, RouteError, is_loopback, parse_route
from fakes.ads.server import DEFAULT_NET_ID
from fakes.ads.udp import UDP_PORT

_ADS_KEYS = {"host", "port", "net_id", "udp_port", "routes", "files"}
_CLOCK_KEYS = {"speed"}
_ROUTE_KEYS = {"name", "net_id", "host"}


class OptionsError(ValueError):
    """An invalid ``ads:``/``clock:`` section or command-line option; the message says where."""


def _routes(value: object, source: str) -> tuple[Route, ...]:
    if not isinstance(value, list):
        raise OptionsError(f"{source}: ads.routes: must be a list of {{name, net_id, host}}")
    out: list[Route] = []
    for i, item in enumerate(value):
        where = f"{source}: ads.routes[{i}]"
        if not isinstance(item, Mapping):
            raise OptionsError(f"{where}: must be a mapping with keys {sorted(_ROUTE_KEYS)}")
        if set(item) != _ROUTE_KEYS:
            raise OptionsError(f"{where}: needs exactly the keys {sorted(_ROUTE_KEYS)}")
        try:
            out.append(Route.make(str(item["name"]), str(item["net_id"]), str(item["host"])))
        except RouteError as exc:
            raise OptionsError(f"{where}: {exc}") from exc
    return tuple(out)


@dataclass(frozen=True)
class ServiceOptions:
    """Where and how fast the service runs, and whom it serves."""

    host: str = "127.0.0.1"
    port: int = 0  # 0 picks a free port
    net_id: str = DEFAULT_NET_ID
    speed: float | None = 1.0  # x real time; inf = max; None = stepped
    udp_port: int | None = UDP_PORT  # None: no UDP service
    udp_port_given: bool = False  # False: a free UDP port when ``port`` is 0
    routes: tuple[Route, ...] = ()
    allow_remote: bool = False
    files: Path | None = None  # the file service's directory; None: a temp dir per run

    @property
    def effective_udp_port(self) -> int | None:
        if self.udp_port is not None and self.port == 0 and not self.udp_port_given:
            return 0
        return self.udp_port

    @classmethod
    def from_sections(
        cls, ads: Mapping[str, Any], clock: Mapping[str, Any], source: str = "sim.yaml"
    ) -> ServiceOptions:
        for section, allowed, values in (("ads", _ADS_KEYS, ads), ("clock", _CLOCK_KEYS, clock)):
            unknown = sorted(set(values) - allowed)
            if unknown:
                raise OptionsError(
                    f"{source}: {section}.{unknown[0]}: unknown key; allowed: {sorted(allowed)}"
                )
        options = cls()
        if ads.get("routes") is not None:
            options = replace(options, routes=_routes(ads["routes"], source))
        if ads.get("files") is not None:
            files = ads["files"]
            if not isinstance(files, str) or not files.strip():
                raise OptionsError(f"{source}: ads.files: must be a directory path, got {files!r}")
            path = Path(files).expanduser()
            options = replace(
                options, files=path if path.is_absolute() else Path(source).parent / path
            )
        options = options.override(
            host=ads.get("host"),
            port=ads.get("port"),
            net_id=ads.get("net_id"),
            speed=clock.get("speed"),
            udp_port=ads.get("udp_port"),
            source=source,
        )
        # Only a command-line --udp-port survives a --port 0 (which means: free ports only).
        return replace(options, udp_port_given=False)

    def override(
        self,
        host: object = None,
        port: object = None,
        net_id: object = None,
        speed: object = None,
        udp_port: object = None,
        routes: list[str] | None = None,
        allow_remote: bool | None = None,
        source: str = "command line",
    ) -> ServiceOptions:
        """A copy with the given (not None) values checked and applied."""
        new = self
        if host is not None:
            if not isinstance(host, str) or not host:
                raise OptionsError(f"{source}: ads.host: must be an address, got {host!r}")
            new = replace(new, host=host)
        if port is not None:
            new = replace(new, port=_port(port, "ads.port", source))
        if udp_port is not None:
            off = isinstance(udp_port, str) and udp_port.strip().lower() == "off"
            if isinstance(udp_port, str) and udp_port.strip().isdigit():
                udp_port = int(udp_port)
            value = None if off else _port(udp_port, "ads.udp_port", source, "or off")
            new = replace(new, udp_port=value, udp_port_given=True)
        if net_id is not None:
            try:
                parse_net_id(str(net_id))
            except ValueError as exc:
                raise OptionsError(f"{source}: ads.net_id: {exc}") from exc
            new = replace(new, net_id=str(net_id))
        if speed is not None:
            try:
                new = replace(new, speed=parse_speed(str(speed)))
            except ValueError as exc:
                raise OptionsError(
                    f"{source}: clock.speed: realtime, max, stepped or a factor > 0, got {speed!r}"
                ) from exc
        if routes:
            try:
                extra = tuple(parse_route(text) for text in routes)
            except RouteError as exc:
                raise OptionsError(f"{source}: {exc}") from exc
            new = replace(new, routes=new.routes + extra)
        if allow_remote is not None:
            new = replace(new, allow_remote=allow_remote)
        return new

    def check_bind(self) -> None:
        """Refuse a non-loopback bind address unless remote serving was asked for."""
        if not self.allow_remote and not is_loopback(self.host):
            raise OptionsError(
                f"ads.host {self.host} is not a loopback address: add --allow-remote to serve "
                "other machines (and configure routes), or bind 127.0.0.1"
            )


def _port(value: object, key: str, source: str, extra: str = "") -> int:
    if isinstance(value, bool) or not isinstance(value, int) or not 0 <= value <= 65535:
        allowed = f"0..65535 {extra}".strip()
        raise OptionsError(f"{source}: {key}: must be {allowed}, got {value!r}")
    return value
