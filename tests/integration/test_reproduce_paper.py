"""The paper reproduced on the real PLC program (soft PLC + reference plants), issue 3's targets.

Runs what scripts/reproduce_paper.py runs: the six paper configurations on paper-cell and GUARDED
on fast-cell and paper-cell over k_e {1000, 3000, 19163} N/m x surface offset {-5, 0, +5} mm,
each on a cold-start PLC, and checks every target of issue 3 on the metrics of the records.
"""

from __future__ import annotations

import csv
import json
from pathlib import Path
from typing import Any

import numpy as np
import pytest

from scripts.cell_driver import (
    PRESETS_DIR,
    CellDriver,
    load_preset,
    new_cell,
    run_isolated,
)
from scripts.reproduce_paper import (
    Case,
    check_targets,
    guarded_cases,
    paper_cases,
    run_cases,
)
from scripts.reproduce_paper import main as reproduce_main

pytestmark = [pytest.mark.slow, pytest.mark.timeout(600)]

GUARDED_GRID = [(c.plant, c.stiffness_n_per_m, c.surface_offset_mm) for c in guarded_cases()]


@pytest.fixture(scope="module")
def rows() -> dict[str, dict[str, Any]]:
    results = run_cases(paper_cases() + guarded_cases(), jobs=2)
    return {r.case.run_id: r.row(log=None) for r in results}


def _row(
    rows: dict[str, dict[str, Any]],
    config: str,
    plant: str = "paper-cell",
    k: float = 19163.0,
    off: float = 0.0,
) -> dict[str, Any]:
    key = Case(config, "", plant, k, off, 0.0).run_id
    return rows[key]


def test_every_run_touches_and_every_target_is_met(rows: dict[str, dict[str, Any]]) -> None:
    assert len(rows) == 6 + 2 * 3 * 3
    assert check_targets(list(rows.values())) == []


def test_impedance_only_falls_slowly_and_spikes(rows: dict[str, dict[str, Any]]) -> None:
    e1a, e1b = _row(rows, "E1a"), _row(rows, "E1b")
    assert e1a["fault"] is None and e1b["fault"] is None
    assert e1a["peak_force_n"] >= 45.0
    assert 1.8 <= e1a["contact_time_s"] <= 2.8
    assert e1b["contact_time_s"] >= 4.5
    # The paper: the stiffer contact gain halves the spike but takes longer to reach 10 N.
    assert e1b["peak_force_n"] < e1a["peak_force_n"]


def test_modulated_approach_is_fast_and_stable_at_3000_but_rings_at_1000(
    rows: dict[str, dict[str, Any]],
) -> None:
    e2a, e2b = _row(rows, "E2a"), _row(rows, "E2b")
    assert e2a["peak_force_n"] < 40.0
    assert e2a["contact_time_s"] <= 1.2
    assert e2a["settle_after_contact_s"] is not None
    assert e2a["sustained_oscillation"] is False
    assert e2a["fault"] is None and e2b["fault"] is None  # ringing, not a force-limit retract
    settle = e2b["settle_after_contact_s"]
    assert e2b["liftoffs"] > 0 or e2b["sustained_oscillation"] or settle is None or settle > 2.0


def test_modulated_throughout_never_settles(rows: dict[str, dict[str, Any]]) -> None:
    for config in ("E3a", "E3b"):
        row = _row(rows, config)
        assert row["fault"] is None
        assert row["contact_time_s"] is not None
        assert row["settle_after_contact_s"] is None


@pytest.mark.parametrize(("plant", "k", "off"), GUARDED_GRID)
def test_guarded_beats_the_paper(
    rows: dict[str, dict[str, Any]], plant: str, k: float, off: float
) -> None:
    row = _row(rows, "GUARDED", plant, k, off)
    assert row["fault"] is None
    fast = plant == "fast-cell"
    assert row["peak_force_n"] <= ((11.5 if off == 0.0 else 12.5) if fast else 14.0)
    assert row["contact_time_s"] <= (1.0 if fast else 2.3)
    assert row["settle_after_contact_s"] is not None
    assert row["settle_after_contact_s"] <= (0.35 if fast else 1.0)
    if fast:
        assert row["liftoffs"] == 0
        assert row["sustained_oscillation"] is False


def test_target_check_reports_a_miss() -> None:
    """The shared target check must fail a run that misses (it is what --check relies on)."""
    bad = {
        "config": "GUARDED",
        "plant": "fast-cell",
        "stiffness_n_per_m": 19163.0,
        "surface_offset_mm": 0.0,
        "contact_time_s": 1.2,
        "peak_force_n": 11.6,
        "settle_after_contact_s": 0.2,
        "liftoffs": 0,
        "sustained_oscillation": False,
        "log": None,
        "fault": None,
    }
    missed = check_targets([bad])
    assert len(missed) == 2
    assert any("peak" in m for m in missed) and any("contact" in m for m in missed)
    assert check_targets([{**bad, "contact_time_s": 0.9, "peak_force_n": 11.0}]) == []
    assert (
        len(
            check_targets(
                [{**bad, "contact_time_s": 0.9, "peak_force_n": 11.0, "fault": "FORCE_LIMIT"}]
            )
        )
        == 1
    )


def _every_preset_is_accepted_as_a_whole_block() -> None:
    names = sorted(p.stem for p in PRESETS_DIR.glob("*.yaml"))
    assert {"e1a", "e1b", "e2a", "e2b", "e3a", "e3b", "guarded-fast-cell"} <= set(names)
    drv = CellDriver(new_cell("paper-cell"))
    fields = {m.name for m in drv.cell.runtime.model.data_types["ST_Params"].members}
    for name in names:
        params = load_preset(name)
        assert set(params) <= fields, f"{name}: not ST_Params fields: {set(params) - fields}"
        drv.commit_params(params)  # raises with the PLC's reject reason
        for key, value in params.items():
            active = drv.read(f"GVL_Ads.stParamsActive.{key}")
            if isinstance(value, str):
                assert drv.enum_name("E_Strategy", int(active)) == value
            else:
                assert active == pytest.approx(value), f"{name}.{key}"


def test_every_preset_is_accepted_as_a_whole_block() -> None:
    run_isolated(_every_preset_is_accepted_as_a_whole_block)


def test_script_writes_the_logs_figures_and_json_the_issue_names(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    assert reproduce_main(["--out", str(tmp_path), "--json", "--only", "paper"]) == 0
    rows = json.loads(capsys.readouterr().out)
    assert [r["config"] for r in rows] == ["E1a", "E1b", "E2a", "E2b", "E3a", "E3b"]
    keys = {
        "config", "plant", "stiffness_n_per_m", "surface_offset_mm", "contact_time_s",
        "peak_force_n", "settle_after_contact_s", "liftoffs", "sustained_oscillation", "log",
    }  # fmt: skip
    for row in rows:
        assert keys <= set(row)
        log = Path(row["log"])
        assert log.parent == tmp_path and log.with_suffix(".png").stat().st_size > 10_000
        with log.open() as fh:
            reader = csv.reader(fh)
            assert next(reader) == ["t_s", "z_m", "vz_m_per_s", "fz_n", "state"]
            body = list(reader)
        t = np.array([float(r[0]) for r in body])
        f = np.array([float(r[3]) for r in body])
        assert body[0][4] == "APPROACH" and t[0] == 0.0
        # The printed metrics are those of the written log, by the definitions of docs/metrics.md
        # computed here sample by sample (not by cellctl.metrics, which printed them).
        expected = _metrics_by_definition(t, f, force_desired_n=10.0)
        assert row["contact_time_s"] == pytest.approx(expected["contact_time_s"], abs=1e-9)
        assert row["peak_force_n"] == pytest.approx(expected["peak_force_n"], abs=1e-3)
        assert row["settle_after_contact_s"] == pytest.approx(
            expected["settle_after_contact_s"], abs=1e-9
        )
        assert row["liftoffs"] == expected["liftoffs"]
        assert row["sustained_oscillation"] == expected["sustained_oscillation"]


def _metrics_by_definition(t: np.ndarray, f: np.ndarray, force_desired_n: float) -> dict[str, Any]:
    """docs/metrics.md, written out loop by loop on a 1 kHz record that starts with the approach:
    contact at the first sample > 1 N; peak the maximum from there; settled from the first sample
    after the last one outside 10 +- 1 N (None if the last is outside); a lift-off is a run of at
    least 5 samples (5 ms) below 0.5 N after contact; oscillation is a peak-to-peak above 2 N over
    the samples of the last second (None if contact falls inside it)."""
    contact = next((i for i in range(len(f)) if f[i] > 1.0), None)
    if contact is None:
        return dict.fromkeys(
            ("contact_time_s", "peak_force_n", "settle_after_contact_s", "liftoffs",
             "sustained_oscillation"),
        )  # fmt: skip
    out_of_band = [i for i in range(len(f)) if abs(f[i] - force_desired_n) > 1.0]
    settled = 0 if not out_of_band else out_of_band[-1] + 1
    liftoffs, run = 0, 0
    for i in range(contact, len(f)):
        run = run + 1 if f[i] < 0.5 else 0
        liftoffs += run == 5
    window = [f[i] for i in range(len(f)) if t[i] >= t[-1] - 1.0 - 1e-9]
    return {
        "contact_time_s": float(t[contact]),
        "peak_force_n": float(max(f[contact:])),
        "settle_after_contact_s": (
            None if settled >= len(f) else float(t[settled]) - float(t[contact])
        ),
        "liftoffs": liftoffs,
        "sustained_oscillation": (
            None if t[contact] > t[-1] - 1.0 + 1e-9 else max(window) - min(window) > 2.0
        ),
    }


def test_presets_extend_and_fail_clearly(tmp_path: Path) -> None:
    (tmp_path / "base.yaml").write_text("params: {fKv: 50.0, fKp: 625.0}\n")
    (tmp_path / "child.yaml").write_text("extends: base\nparams: {fKp: 100.0, fOmega: 10.0}\n")
    (tmp_path / "loop.yaml").write_text("extends: loop\nparams: {}\n")
    assert load_preset("child", tmp_path) == {"fKv": 50.0, "fKp": 100.0, "fOmega": 10.0}
    with pytest.raises(ValueError, match="loops"):
        load_preset("loop", tmp_path)
    with pytest.raises(FileNotFoundError, match="no preset 'absent'"):
        load_preset("absent", tmp_path)
    # The shipped paper presets share the paper's parameters through paper-common.
    assert load_preset("e2b")["fOmega"] == load_preset("e3a")["fOmega"] == 10.0


def _paper_row(config: str, **metrics: Any) -> dict[str, Any]:
    row: dict[str, Any] = {
        "config": config, "plant": "paper-cell", "stiffness_n_per_m": 19163.0,
        "surface_offset_mm": 0.0, "contact_time_s": 1.0, "peak_force_n": 20.0,
        "settle_after_contact_s": 0.5, "liftoffs": 0, "sustained_oscillation": False,
        "log": None, "fault": None,
    }  # fmt: skip
    row.update(metrics)
    return row


@pytest.mark.parametrize(
    ("good", "bad"),
    [
        (
            _paper_row("E1a", contact_time_s=2.3, peak_force_n=60.0),
            _paper_row("E1a", contact_time_s=2.3, peak_force_n=30.0),
        ),
        (_paper_row("E1b", contact_time_s=5.2), _paper_row("E1b", contact_time_s=3.0)),
        (_paper_row("E2a"), _paper_row("E2a", sustained_oscillation=True)),
        (_paper_row("E2b", liftoffs=1), _paper_row("E2b", settle_after_contact_s=1.0)),
        (_paper_row("E3a", settle_after_contact_s=None), _paper_row("E3a")),
        (_paper_row("E3b", settle_after_contact_s=None), _paper_row("E3b", contact_time_s=None)),
    ],
)
def test_target_check_per_paper_configuration(good: dict[str, Any], bad: dict[str, Any]) -> None:
    assert check_targets([good]) == []
    assert len(check_targets([bad])) == 1
