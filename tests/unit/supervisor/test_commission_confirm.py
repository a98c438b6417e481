"""``cellctl commission``: the measured values reach cell.yaml only when confirmed (prompt or
--yes); without a terminal nothing is written; an --ads target names no entry to write into."""

from __future__ import annotations

import argparse
import io
from pathlib import Path
from types import SimpleNamespace

import pytest

from cellctl.commands.commission import _finish
from cellctl.config import DEFAULT_SIM_CONFIG

CELL = f"targets:\n  sim:\n    sim: true\n    sim_config: {DEFAULT_SIM_CONFIG}\n"


class Terminal(io.StringIO):
    def isatty(self) -> bool:
        return True


def _run(tmp_path: Path, monkeypatch: pytest.MonkeyPatch, answer: str | None, *, yes: bool = False,
         named: bool = True) -> tuple[int, str, str]:  # fmt: skip
    cell = tmp_path / "cell.yaml"
    cell.write_text(CELL)
    stdin: io.StringIO = Terminal(answer) if answer is not None else io.StringIO("")
    monkeypatch.setattr("sys.stdin", stdin)
    args = argparse.Namespace(cell_config=str(cell), yes=yes, json=False)
    target = SimpleNamespace(name="sim", config=object() if named else None)
    status = _finish(args, SimpleNamespace(target=target), {"servo_lag_s": 0.0213},  # type: ignore[arg-type]
                     {}, ["measured"])  # fmt: skip
    return status, cell.read_text(), cell.name


@pytest.mark.parametrize(("answer", "yes", "written"),
                         [("y\n", False, True), ("n\n", False, False), ("\n", False, False),
                          (None, False, False), (None, True, True)])  # fmt: skip
def test_written_only_when_confirmed(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch, capsys: pytest.CaptureFixture[str],
    answer: str | None, yes: bool, written: bool,
) -> None:  # fmt: skip
    status, text, _ = _run(tmp_path, monkeypatch, answer, yes=yes)
    assert status == 0
    assert ("servo_lag_s: 0.0213" in text) is written
    out, err = capsys.readouterr()
    assert ("\nwritten into" in out) is written
    assert ("[y/N]" in err) is (answer is not None)


def test_an_ads_target_is_not_written(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch, capsys: pytest.CaptureFixture[str]
) -> None:
    status, text, _ = _run(tmp_path, monkeypatch, None, yes=True, named=False)
    assert status == 0 and text == CELL
    assert "not written: --ads names no target" in capsys.readouterr().out
