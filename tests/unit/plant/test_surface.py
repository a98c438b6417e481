"""Planar contact surface: spring along the normal, Table I knee, Coulomb friction."""

from __future__ import annotations

import math

import pytest

from fakes.plant.surface import Surface, SurfaceParams

K_E = 19163.0


def test_no_force_in_free_space_or_at_the_surface() -> None:
    s = Surface(SurfaceParams(stiffness_n_per_m=K_E))
    assert s.force((0.0, 0.0, 0.001), (0.0, 0.0, -0.01)) == (0.0, 0.0, 0.0)
    assert s.force((0.0, 0.0, 0.0), (0.0, 0.0, -0.01)) == (0.0, 0.0, 0.0)
    assert s.normal_force_n == 0.0


def test_linear_spring_pushes_along_the_outward_normal() -> None:
    s = Surface(SurfaceParams(stiffness_n_per_m=K_E))
    fx, fy, fz = s.force((0.1, -0.2, -0.0005), (0.0, 0.0, 0.0))
    assert (fx, fy) == (0.0, 0.0)
    assert fz == pytest.approx(K_E * 0.0005)
    assert s.penetration_m == pytest.approx(0.0005)


def test_table1_knee_is_soft_first_then_stiff_and_continuous() -> None:
    s = Surface(SurfaceParams(stiffness_n_per_m=K_E, knee_stiffness_n_per_m=2500.0))
    assert s.normal_force(0.002) == pytest.approx(5.0)
    at_knee = s.normal_force(0.0032)
    assert at_knee == pytest.approx(8.0)
    assert s.normal_force(0.0032 + 1e-9) == pytest.approx(at_knee, abs=1e-4)
    assert s.normal_force(0.005) == pytest.approx(8.0 + K_E * 0.0018)
    # Above the knee it matches the paper's least-squares line F = 19163 x - 53.6 N within 0.3 N.
    assert s.normal_force(0.005) == pytest.approx(K_E * 0.005 - 53.6, abs=0.3)


def test_tilted_surface_and_shift_along_its_normal() -> None:
    s = Surface(SurfaceParams(normal=(1.0, 0.0, 1.0), stiffness_n_per_m=1000.0))
    q = 1.0 / math.sqrt(2.0)
    assert s.normal == pytest.approx((q, 0.0, q))
    f = s.force((-0.001, 0.0, -0.001), (0.0, 0.0, 0.0))
    depth = 0.002 * q
    assert f == pytest.approx((1000.0 * depth * q, 0.0, 1000.0 * depth * q))
    s.shift(0.005)
    assert s.point_m == pytest.approx((0.005 * q, 0.0, 0.005 * q))
    assert s.distance_m(0.0, 0.0, 0.0) == pytest.approx(-0.005)


def test_friction_opposes_tangential_motion_with_mu_times_normal_force() -> None:
    s = Surface(SurfaceParams(stiffness_n_per_m=10000.0, friction_mu=0.3))
    fx, fy, fz = s.force((0.0, 0.0, -0.001), (0.02, 0.0, -0.003))
    assert fz == pytest.approx(10.0)
    assert fx == pytest.approx(-3.0)
    assert fy == 0.0
    fx, fy, _ = s.force((0.0, 0.0, -0.001), (0.01, -0.01, 0.0))
    assert math.hypot(fx, fy) == pytest.approx(3.0)
    assert fx < 0.0 < fy


def test_friction_vanishes_at_rest_and_off_contact() -> None:
    s = Surface(SurfaceParams(stiffness_n_per_m=10000.0, friction_mu=0.3))
    assert s.force((0.0, 0.0, -0.001), (0.0, 0.0, 0.0)) == pytest.approx((0.0, 0.0, 10.0))
    # Below the regularisation speed the friction grows linearly with speed.
    fx, _, _ = s.force((0.0, 0.0, -0.001), (0.5e-4, 0.0, 0.0))
    assert fx == pytest.approx(-1.5)
    assert s.force((0.0, 0.0, 0.001), (0.02, 0.0, 0.0)) == (0.0, 0.0, 0.0)


def test_invalid_surface_is_refused() -> None:
    with pytest.raises(ValueError, match="normal"):
        Surface(SurfaceParams(normal=(0.0, 0.0, 0.0)))
    with pytest.raises(ValueError, match="stiffness"):
        Surface(SurfaceParams(stiffness_n_per_m=-1.0))
