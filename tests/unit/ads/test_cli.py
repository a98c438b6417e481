"""``python -m fakes`` user errors: one line on stderr, exit status 2, tracebacks with --debug."""

from __future__ import annotations

import re
import subprocess
import sys
from pathlib import Path

import pytest

from fakes.__main__ import main

REPO = Path(__file__).resolve().parents[3]


def _one_line_error(capsys: pytest.CaptureFixture[str], argv: list[str]) -> str:
    try:
        status = main(argv)
    except SystemExit as exc:  # argparse's own errors
        status = int(exc.code or 0)
    captured = capsys.readouterr()
    assert status == 2, captured.err
    lines = captured.err.strip().splitlines()
    assert len(lines) == 1, captured.err
    assert "Traceback" not in captured.err
    return lines[0]


@pytest.mark.parametrize(
    ("argv", "expected"),
    [
        (["serve", "--config", "/nonexistent/sim.yaml"], "cannot read"),
        (["serve"], "serve needs --config"),
        (["serve", "--bogus"], "unrecognized arguments: --bogus"),
        (["serve", "--port", "x"], "invalid int value"),
        (["serve", "--host", "0.0.0.0", "--project", "x.plcproj"], "--allow-remote"),
        (["serve", "--route", "no-at-sign", "--project", "x.plcproj"], "NAME=NETID@HOST"),
        (["serve", "--udp-port", "99999", "--project", "x.plcproj"], "ads.udp_port"),
        (["inject", "--port", "1", "delay"], "delay needs MS"),
        (["inject", "--port", "1", "delay", "soon"], "MS must be a number"),
        (["inject", "--port", "1", "stats"], "cannot reach a served cell"),
    ],
)
def test_user_errors_are_one_line_and_status_2(
    capsys: pytest.CaptureFixture[str], argv: list[str], expected: str
) -> None:
    assert expected in _one_line_error(capsys, argv)


def test_a_malformed_config_names_the_file_and_key(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    broken = tmp_path / "sim.yaml"
    broken.write_text((REPO / "config" / "sim.yaml").read_text() + "\n  : [unbalanced\n")
    assert str(broken) in _one_line_error(capsys, ["serve", "--config", str(broken)])
    bad_key = tmp_path / "sim2.yaml"
    text = (REPO / "config" / "sim.yaml").read_text().replace("port: 48898", "port: many")
    bad_key.write_text(text)
    assert "ads.port" in _one_line_error(capsys, ["serve", "--config", str(bad_key)])


def test_debug_shows_the_traceback() -> None:
    result = subprocess.run(
        [sys.executable, "-m", "fakes", "--debug", "serve", "--config", "/nonexistent.yaml"],
        capture_output=True, text=True, timeout=60, cwd=REPO,
    )  # fmt: skip
    assert result.returncode == 2
    assert "Traceback" in result.stderr
    assert result.stderr.strip().splitlines()[-1].startswith("serve: ")


def test_allow_remote_warns_and_keeps_the_listening_line() -> None:
    # Bound to loopback all the same (tests never listen beyond it): the flag alone warns.
    fixture = REPO / "tests" / "integration" / "ads" / "plc_fixture" / "AdsFixture.plcproj"
    proc = subprocess.Popen(
        [sys.executable, "-m", "fakes", "serve", "--project", str(fixture), "--port", "0",
         "--speed", "stepped", "--allow-remote", "--net-id", "5.3.3.3.1.1"],
        stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True, cwd=REPO,
    )  # fmt: skip
    try:
        assert proc.stdout is not None
        line = proc.stdout.readline().strip()
    finally:
        proc.terminate()
        _, err = proc.communicate(timeout=60)
    assert re.fullmatch(r"listening 127\.0\.0\.1:\d+ net-id 5\.3\.3\.3\.1\.1", line), line
    assert "WARNING: --allow-remote: listening on 127.0.0.1" in err


@pytest.mark.parametrize("value", ["abc", "-5", "1.5", "20000"])
def test_a_malformed_poll_window_is_told_before_the_program_loads(
    capsys: pytest.CaptureFixture[str], monkeypatch: pytest.MonkeyPatch, value: str
) -> None:
    monkeypatch.setenv("CELLCTL_ADS_POLL_US", value)
    line = _one_line_error(capsys, ["serve", "--project", "/nonexistent/x.plcproj"])
    assert "CELLCTL_ADS_POLL_US" in line and repr(value) in line and "0 to 10000" in line
