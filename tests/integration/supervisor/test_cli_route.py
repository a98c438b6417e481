"""``cellctl route add | check`` against the simulated target's UDP service (TwinCAT's format)."""

from __future__ import annotations

import json
import os
import subprocess
import sys
from collections.abc import Iterator

import pytest

from tests.integration.supervisor.conftest import REPO, ServedCell, cellctl, one_line_error, serve

USER, PASSWORD = "Administrator", "route-test-secret"  # what the served target accepts


@pytest.fixture
def guarded() -> Iterator[ServedCell]:
    """A served cell whose add-route service knows credentials (given by environment only).
    One per test: once a route is added, the target serves only routed clients."""
    env = {"CELLCTL_SIM_ROUTE_USER": USER, "CELLCTL_SIM_ROUTE_PASSWORD": PASSWORD}
    old = {k: os.environ.get(k) for k in env}
    os.environ.update(env)
    try:
        cell = serve("--speed", "realtime")
    finally:
        for k, v in old.items():
            if v is None:
                os.environ.pop(k, None)
            else:
                os.environ[k] = v
    try:
        yield cell
    finally:
        cell.stop()


def udp_port(cell: ServedCell) -> str:
    return str(cell.inject("stats")["udp"][1])  # [host, port] of the served UDP service


def route(cell: ServedCell, *args: str, password: str | None) -> subprocess.CompletedProcess[str]:
    env = {k: v for k, v in os.environ.items() if not k.startswith("CELLCTL_")}
    if password is not None:
        env["CELLCTL_ROUTE_PASSWORD"] = password
    return subprocess.run(
        [sys.executable, "-m", "cellctl", "route", *args, "--ads", cell.ads,
         "--udp-port", udp_port(cell), "--json"],
        capture_output=True, text=True, timeout=60, cwd=REPO, env=env, stdin=subprocess.DEVNULL,
    )  # fmt: skip


def test_check_names_the_target_and_reaches_it_over_ads(guarded: ServedCell) -> None:
    out = route(guarded, "check", password=None)
    assert out.returncode == 0, out.stderr
    r = json.loads(out.stdout)
    assert r["net_id"] == guarded.net_id and r["net_id_matches"] is True
    assert r["computer_name"] and r["twincat_version"].startswith("3.1")
    assert r["ads"] is True


def test_add_with_the_right_credentials_and_a_refusal_in_words(guarded: ServedCell) -> None:
    ok = route(guarded, "add", "--user", USER, "--local-net-id", "127.0.0.1.1.1",
               "--route-name", "cellctl-test", password=PASSWORD)  # fmt: skip
    assert ok.returncode == 0, ok.stderr
    assert json.loads(ok.stdout)["local_net_id"] == "127.0.0.1.1.1"
    bad = route(guarded, "add", "--user", USER, "--local-net-id", "127.0.0.1.1.1",
                password="wrong")  # fmt: skip
    assert bad.returncode == 2
    assert "refused the route: ADS error 0x704" in one_line_error(bad.stderr)
    missing = route(guarded, "add", password=None)  # no password, no terminal to ask on
    assert missing.returncode == 2
    assert "CELLCTL_ROUTE_PASSWORD" in one_line_error(missing.stderr)


def test_a_simulated_cell_of_its_own_needs_no_route() -> None:
    out = cellctl("route", "add", "--target", "sim")
    assert out.returncode == 2 and "needs no route" in one_line_error(out.stderr)
