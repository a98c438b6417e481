"""The fake target's AMS route table: which clients (source NetId and host) it serves.

Like a TwinCAT router: with routes configured, a frame from a source NetId that has no route,
or from another host than its route names, is not served and its connection is closed. Without
routes only loopback clients are served (the simulated cell on a developer's machine).

Routes come from ``ads.routes`` in sim.yaml (``{name, net_id, host}``), from
``serve --route NAME=NETID@HOST`` and from the UDP add-route service (``fakes.ads.udp``); they
live in memory only. ``host`` is an IP address or a name resolved once, when the route is made.
Touches the resolver (``getaddrinfo``) for host names; nothing else.
"""

from __future__ import annotations

import ipaddress
import socket
import threading
from collections.abc import Callable
from dataclasses import dataclass

from fakes.ads.codec import format_net_id, parse_net_id

MAX_ROUTES = 64


class RouteError(ValueError):
    """A route is malformed or its host cannot be resolved; the message says which."""


def is_loopback(host: str) -> bool:
    """True for 127.0.0.0/8, ::1 and IPv4-mapped loopback; False for names and others."""
    try:
        address = ipaddress.ip_address(host)
    except ValueError:
        return host == "localhost"
    if isinstance(address, ipaddress.IPv6Address) and address.ipv4_mapped is not None:
        return address.ipv4_mapped.is_loopback
    return address.is_loopback


def _addresses(host: str) -> frozenset[str]:
    try:
        return frozenset({str(ipaddress.ip_address(host))})
    except ValueError:
        pass
    try:
        infos = socket.getaddrinfo(host, None, proto=socket.IPPROTO_TCP)
    except OSError as exc:
        raise RouteError(f"route host {host!r} cannot be resolved: {exc}") from exc
    return frozenset(str(info[4][0]) for info in infos)


def _peer_address(peer_host: str) -> str:
    try:
        address = ipaddress.ip_address(peer_host)
    except ValueError:
        return peer_host
    if isinstance(address, ipaddress.IPv6Address) and address.ipv4_mapped is not None:
        return str(address.ipv4_mapped)
    return str(address)


@dataclass(frozen=True)
class Route:
    name: str
    net_id: bytes
    host: str
    addresses: frozenset[str]

    @classmethod
    def make(cls, name: str, net_id: str, host: str) -> Route:
        if not name or not host:
            raise RouteError(f"a route needs a name and a host, got name={name!r} host={host!r}")
        try:
            raw = parse_net_id(net_id)
        except ValueError as exc:
            raise RouteError(f"route {name!r}: {exc}") from exc
        return cls(name, raw, host, _addresses(host))

    def describe(self) -> dict[str, str]:
        return {"name": self.name, "net_id": format_net_id(self.net_id), "host": self.host}


def parse_route(text: str) -> Route:
    """``NAME=NETID@HOST`` (the ``serve --route`` syntax)."""
    name, sep, rest = text.partition("=")
    net_id, at, host = rest.partition("@")
    if not sep or not at:
        raise RouteError(f"--route wants NAME=NETID@HOST, got {text!r}")
    return Route.make(name.strip(), net_id.strip(), host.strip())


class RouteTable:
    """Routes by source NetId; thread-safe (the UDP service adds while clients are served)."""

    def __init__(self, routes: list[Route] | None = None) -> None:
        self._lock = threading.Lock()
        self._routes: dict[bytes, Route] = {}
        self._listeners: list[Callable[[], None]] = []
        for route in routes or []:
            self.add(route)

    def add(self, route: Route) -> None:
        """Add or replace the route of ``route.net_id``; RouteError beyond ``MAX_ROUTES``."""
        with self._lock:
            if route.net_id not in self._routes and len(self._routes) >= MAX_ROUTES:
                raise RouteError(f"the route table is full ({MAX_ROUTES} routes)")
            self._routes[route.net_id] = route
        for listener in self._listeners:
            listener()

    def on_change(self, listener: Callable[[], None]) -> None:
        """``listener()`` runs after every added or replaced route."""
        self._listeners.append(listener)

    def routes(self) -> list[Route]:
        with self._lock:
            return list(self._routes.values())

    def __len__(self) -> int:
        return len(self._routes)

    def allows(self, source_net_id: bytes, peer_host: str, peer_is_loopback: bool) -> bool:
        """Whether a frame from ``source_net_id`` arriving from ``peer_host`` is served."""
        if not self._routes:
            return peer_is_loopback
        route = self._routes.get(source_net_id)
        return route is not None and _peer_address(peer_host) in route.addresses
