"""A rigid planar workpiece surface: contact spring along its normal, Coulomb friction. No I/O.

The surface is the plane through ``point_m`` with outward unit normal ``q1`` (pointing into free
space). A tool tip at ``x`` penetrates by ``d = -q1·(x - point)`` when ``d > 0``; the reaction on
the tool is then ``F_n = k(d)`` along ``+q1`` (it pushes the tool out), with ``k(d)`` linear, or
with the knee of the paper's Table I (a softer first ``knee_depth_m``, then ``stiffness_n_per_m``;
the force is continuous at the knee). There is no force when the tool is in free space: the
contact cannot pull.

Friction: for tangential tool motion the surface adds ``-μ F_n`` along the tangential velocity.
The drives are stiff velocity servos, so friction does not change the motion; the force/torque
sensor sees it. Near zero tangential speed the direction is regularised over
``friction_velocity_m_per_s`` so that a tool at rest reads no spurious friction.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

Vec3 = tuple[float, float, float]


@dataclass(frozen=True, slots=True)
class SurfaceParams:
    """The true surface of the workpiece (not the one the controller expects)."""

    normal: Vec3 = (0.0, 0.0, 1.0)  # outward normal q1 (normalised on construction)
    point_m: Vec3 = (0.0, 0.0, 0.0)  # a point of the plane
    stiffness_n_per_m: float = 19163.0  # contact stiffness k_e
    knee_stiffness_n_per_m: float | None = None  # Table I: 2500 N/m for the first 3.2 mm
    knee_depth_m: float = 0.0032
    friction_mu: float = 0.0  # Coulomb friction coefficient
    friction_velocity_m_per_s: float = 1e-4  # below it the friction force scales with speed


class Surface:
    """Computes the contact force on the tool for a tool-tip position and velocity."""

    def __init__(self, params: SurfaceParams) -> None:
        nx, ny, nz = params.normal
        norm = math.sqrt(nx * nx + ny * ny + nz * nz)
        if norm < 1e-9:
            raise ValueError("surface normal must not be the zero vector")
        if params.stiffness_n_per_m <= 0.0:
            raise ValueError(f"stiffness_n_per_m must be > 0, got {params.stiffness_n_per_m}")
        self.params = params
        self.normal: Vec3 = (nx / norm, ny / norm, nz / norm)
        self.point_m: Vec3 = params.point_m
        self.stiffness_n_per_m = params.stiffness_n_per_m
        self.friction_mu = params.friction_mu
        self._knee_k = params.knee_stiffness_n_per_m
        self._knee_d = params.knee_depth_m
        self._v_eps = params.friction_velocity_m_per_s
        self.normal_force_n = 0.0  # last computed compressive normal force (>= 0)
        self.penetration_m = 0.0  # last computed penetration (> 0 in contact)

    def shift(self, offset_m: float) -> None:
        """Move the surface along its normal (positive: towards free space, i.e. up for +z)."""
        px, py, pz = self.point_m
        nx, ny, nz = self.normal
        self.point_m = (px + nx * offset_m, py + ny * offset_m, pz + nz * offset_m)

    def distance_m(self, x: float, y: float, z: float) -> float:
        """Signed distance of a point to the plane, > 0 in free space (Γ of docs/control.md)."""
        nx, ny, nz = self.normal
        px, py, pz = self.point_m
        return nx * (x - px) + ny * (y - py) + nz * (z - pz)

    def normal_force(self, penetration_m: float) -> float:
        """Compressive normal force for a penetration depth [N]; 0 when not penetrating."""
        if penetration_m <= 0.0:
            return 0.0
        k_knee = self._knee_k
        if k_knee is None:
            return self.stiffness_n_per_m * penetration_m
        if penetration_m <= self._knee_d:
            return k_knee * penetration_m
        return k_knee * self._knee_d + self.stiffness_n_per_m * (penetration_m - self._knee_d)

    def force(self, pos_m: Vec3, vel_m_per_s: Vec3) -> Vec3:
        """Total force of the surface on the tool (normal reaction plus friction) [N]."""
        x, y, z = pos_m
        nx, ny, nz = self.normal
        px, py, pz = self.point_m
        d = -(nx * (x - px) + ny * (y - py) + nz * (z - pz))  # -distance_m(x, y, z), inline
        self.penetration_m = d
        fn = 0.0 if d <= 0.0 else self.normal_force(d)
        self.normal_force_n = fn
        if fn == 0.0:
            return (0.0, 0.0, 0.0)
        fx, fy, fz = fn * nx, fn * ny, fn * nz
        mu = self.friction_mu
        if mu > 0.0:
            vx, vy, vz = vel_m_per_s
            vn = nx * vx + ny * vy + nz * vz
            tx, ty, tz = vx - vn * nx, vy - vn * ny, vz - vn * nz
            speed = math.sqrt(tx * tx + ty * ty + tz * tz)
            if speed > 0.0:
                scale = -mu * fn / max(speed, self._v_eps)
                fx += scale * tx
                fy += scale * ty
                fz += scale * tz
        return (fx, fy, fz)
