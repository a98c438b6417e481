"""The stiffness fit: the paper's Table I, a knee inside dense data, a contact log, bad CSVs."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from cellctl.errors import UserError
from cellctl.stiffness import contact_points, fit, fit_file
from tests.conftest import REPO
from tests.unit.logbook.conftest import write_rows

TABLE1 = REPO / "tests" / "fixtures" / "stiffness" / "table1.csv"


def test_table1_gives_the_papers_k_e_and_the_units_slip_intercept() -> None:
    r = fit_file(TABLE1)
    assert r.k_e_n_per_m == pytest.approx(19163, rel=0.01)
    assert r.k_e_std_n_per_m == pytest.approx(155.6, rel=0.01)  # standard error, 6 points
    assert r.intercept_n == pytest.approx(-53.6, abs=0.05)  # docs/control.md: N, not -53605
    assert r.points == 6
    # zero force at 2.8 mm, short of the first point: softer below it, 8 N / 3.2 mm = 2500 N/m
    assert r.knee is not None and r.knee.kind == "before the first point"
    assert r.knee.x_m == pytest.approx(0.0032)
    assert r.knee.stiffness_below_n_per_m == pytest.approx(2500.0)
    assert "k_e = 19163 N/m ± 156 N/m" in r.text()


def test_a_knee_inside_dense_data_is_found_and_k_e_is_the_slope_above_it() -> None:
    rng = np.random.default_rng(7)
    x = np.linspace(0.0002, 0.008, 2000)
    f = np.where(x < 0.0032, 2500 * x, 8.0 + 19163 * (x - 0.0032)) + rng.normal(0, 0.15, x.size)
    r = fit(x, f, "synthetic")
    assert r.knee is not None and r.knee.kind == "in data"
    assert r.knee.x_m == pytest.approx(0.0032, abs=0.0001)
    assert r.knee.stiffness_below_n_per_m == pytest.approx(2500, rel=0.05)
    assert r.k_e_n_per_m == pytest.approx(19163, rel=0.005)


def test_a_straight_spring_has_no_knee() -> None:
    rng = np.random.default_rng(8)
    x = np.linspace(0.0, 0.005, 500)
    f = 3000 * x + rng.normal(0, 0.15, x.size)
    r = fit(x, f, "line")
    assert r.knee is None
    assert r.k_e_n_per_m == pytest.approx(3000, rel=0.01)
    assert abs(r.intercept_n) < 3 * r.intercept_std_n + 1e-9


def test_a_contact_log(tmp_path: Path, rows: np.ndarray) -> None:
    # the synthetic pass presses with z = 0.09 - F/19163 while in contact
    # (it jumps to 20 N at first contact, so later penetrations are less than the first)
    x, f = contact_points(rows[:5000])
    assert np.all(f > 1.0)
    assert np.allclose(f, 20.0 + 19163 * x)
    r = fit_file(write_rows(tmp_path / "contact.mcap", rows[:5000]))
    assert r.k_e_n_per_m == pytest.approx(19163, rel=0.01)
    assert "contact samples" in r.source


@pytest.mark.parametrize(
    ("text", "match"),
    [
        ("t_s,fz\n0,1\n", "header must name force_n"),
        ("x_mm,force_n\n1,2\nfoo,3\n3,4\n", "row 3"),
        ("x_mm,force_n\n1,2\n2,4\n", "at least 3"),
        ("x_mm,force_n\n1,2\n1,4\n1,5\n", "same penetration"),
        ("", "empty"),
    ],
)
def test_bad_csvs_say_what_is_wrong(tmp_path: Path, text: str, match: str) -> None:
    path = tmp_path / "k.csv"
    path.write_text(text)
    with pytest.raises(UserError, match=match):
        fit_file(path)


def test_penetration_in_metres_is_accepted(tmp_path: Path) -> None:
    path = tmp_path / "m.csv"
    path.write_text("penetration_m,force_n\n0.001,3\n0.002,6\n0.003,9\n")
    assert fit_file(path).k_e_n_per_m == pytest.approx(3000)


def test_a_missing_file(tmp_path: Path) -> None:
    with pytest.raises(UserError, match="no such file"):
        fit_file(tmp_path / "none.csv")
