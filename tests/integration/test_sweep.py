"""scripts/sweep.py: the grid file, a few representative cases of the robust grid end to end.

The full grid (config/sweeps/robust.yaml, ~360 runs) is the script's job; here two cases run
through the real CLI on the simulated cell (soft PLC + plant), one that meets its targets and
one with a target no run can meet, and the grid loader's errors are checked.
"""

from __future__ import annotations

import csv
import json
from pathlib import Path

import pytest

from scripts import sweep
from scripts.sweep_grid import GridError, load_grid
from scripts.sweep_run import COLUMNS

REPO = Path(__file__).resolve().parent.parent.parent
ROBUST = REPO / "config" / "sweeps" / "robust.yaml"


def test_the_shipped_grid_expands_as_the_issue_states() -> None:
    cases = load_grid(ROBUST)
    names = [c.name for c in cases]
    assert len(names) == len(set(names))
    by_group: dict[str, int] = {}
    for c in cases:
        by_group[c.name.split("/")[0]] = by_group.get(c.name.split("/")[0], 0) + 1
    # fast cell: offsets x 5 stiffnesses x 3 seeds for each plant change
    for group in ("lag-10ms", "lag-20ms", "lag-40ms", "accel-2", "accel-3", "second-order"):
        assert by_group[group] == 45
    assert by_group["tool-2kg"] == 45
    accel2 = next(c for c in cases if c.name.startswith("accel-2/"))
    assert accel2.plant_overrides == {"drive": {"accel_limit_m_per_s2": 2.0}}
    assert accel2.params == {"fAccelMax": 2.0}
    assert accel2.targets["contact_time_s"] == 1.2
    assert accel2.targets["peak_force_n"] == 12.5
    stiff = next(c for c in cases if c.name.startswith("stiff-100k/"))
    assert "contact_time_s" not in stiff.targets  # null drops a default target
    assert stiff.scenario["stiffness_n_per_m"] == 100000


def _grid(tmp_path: Path, text: str) -> Path:
    path = tmp_path / "grid.yaml"
    path.write_text(text)
    return path


@pytest.mark.parametrize(
    ("text", "message"),
    [
        ("cases: []", "'cases' must be a non-empty list"),
        ("cases: [{plant: fast-cell}]", "every case needs a 'name'"),
        ("cases: [{name: a, plant: no-such-cell, preset: e1a}]", "plant: no plant 'no-such-cell'"),
        ("cases: [{name: a, plant: fast-cell, preset: e1a, scenario: {stifness: 1}}]", "stifness"),
        ("cases: [{name: a, plant: fast-cell, preset: e1a, targets: {peak_force_n: x}}]", "number"),
        ("cases: [{name: a, plant: fast-cell, preset: e1a, matrix: {seed: 3}}]", "non-empty list"),
        ("defaults: {plant: fast-cell, preset: e1a}\ncases: [{name: a}, {name: a}]", "unique"),
    ],
)
def test_a_bad_grid_is_one_clear_error(tmp_path: Path, text: str, message: str) -> None:
    with pytest.raises(GridError, match=message):
        load_grid(_grid(tmp_path, text))


def test_the_cli_refuses_a_bad_grid_with_status_2(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    code = sweep.main([str(_grid(tmp_path, "cases: 3")), "--out", str(tmp_path / "out")])
    err = capsys.readouterr().err.strip().splitlines()
    assert code == 2
    assert len(err) == 1 and err[0].startswith("sweep: ") and "cases" in err[0]


@pytest.mark.slow
@pytest.mark.timeout(300)
def test_representative_cases_run_end_to_end(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    grid = _grid(
        tmp_path,
        """
defaults:
  plant: fast-cell
  preset: guarded-fast-cell
  duration_s: 2.0
  targets: {peak_force_n: 12.5, contact_time_s: 1.0, settle_after_contact_s: 0.35,
            liftoffs: 0, no_oscillation: true, no_fault: true}
cases:
  - name: lag-40ms-tool-2kg
    plant_overrides: {drive: {tau_s: 0.040}, sensor: {tool_mass_kg: 2.0}}
    scenario: {surface_offset_mm: -5, stiffness_n_per_m: 50000, seed: 2}
    params: {fToolMass: 2.0}
  - name: impossible
    scenario: {stiffness_n_per_m: 3000}
    targets: {peak_force_n: 1.0}
""",
    )
    out = tmp_path / "out"
    code = sweep.main([str(grid), "--out", str(out), "--json"])
    captured = capsys.readouterr()
    rows = json.loads(captured.out)
    assert code == 1  # the impossible target is missed
    assert [r["name"] for r in rows] == ["lag-40ms-tool-2kg", "impossible"]
    robust, impossible = rows
    assert robust["missed"] == [], robust
    assert robust["fault"] is None
    assert robust["peak_force_n"] <= 12.5
    # the PLC identified the 40 ms lag during the approach (fTauHat is 20 ms)
    assert robust["lag_estimate_s"] == pytest.approx(0.040, abs=0.004)
    assert 0.0 <= robust["lag2_estimate_s2"] < 0.01 * 0.040**2  # a first-order drive
    assert impossible["missed"] and impossible["missed"][0].startswith("peak_force_n")
    assert "MISSED impossible" in captured.err and "wall time" in captured.err
    assert "CPU time" in captured.err and "load average" in captured.err
    with Path(robust["log"]).open() as fh:
        reader = csv.reader(fh)
        assert tuple(next(reader)) == COLUMNS
        first = next(reader)
        assert first[0] == "0.000" and first[-1] == "APPROACH"
        states = {row[-1] for row in reader}
    assert {"APPROACH", "CONTACT"} <= states


@pytest.mark.slow
@pytest.mark.timeout(300)
def test_a_worker_runs_each_case_on_a_cold_start(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    # one worker: the second case runs on the first one's runtime after Runtime.reset(); its
    # log is byte for byte what the same case gives as a worker's first case (a loaded program)
    text = """
defaults: {plant: fast-cell, preset: guarded-fast-cell, duration_s: 0.8}
cases:
  - name: first
    scenario: {surface_offset_mm: 5, stiffness_n_per_m: 3000, seed: 1}
  - name: second
    plant_overrides: {drive: {model: second-order, damping_ratio: 0.7}}
    scenario: {surface_offset_mm: 5, stiffness_n_per_m: 50000, seed: 2}
"""
    both, alone = tmp_path / "both", tmp_path / "alone"
    assert sweep.main([str(_grid(tmp_path, text)), "--out", str(both), "--jobs", "1"]) == 0
    only = ["--only", "second", "--jobs", "1"]
    assert sweep.main([str(_grid(tmp_path, text)), "--out", str(alone), *only]) == 0
    capsys.readouterr()
    second = (both / "second.csv").read_bytes()
    assert second == (alone / "second.csv").read_bytes()
    assert b"CONTACT" in second  # the case reached the surface within its 0.8 s
