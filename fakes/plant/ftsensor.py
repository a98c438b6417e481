"""ATI force/torque sensor (Delta SI-330-30 on a Net F/T box), as the PLC's input assembly. No I/O.

The PLC reads six values in counts (force = counts / counts_per_n, torque = counts /
counts_per_nm), a status word and a sample counter (ST_FtInput). The model adds to the true load
on the tool what a real sensor mounted above the tool reads as well: the tool's weight (``-m g``
along z) and its inertial force (``-m a``, ``a`` the tool's acceleration, so ``F_meas = F_contact
+ m (g - a)`` with ``g`` the gravity vector), a constant bias (the zero offset that the PLC removes
by taring in free space), and white Gaussian noise drawn from a seeded generator so runs are
reproducible. The inertial force acts at the tool's centre of mass; the model adds no torque
for it (the torques are not used for control).

Status word: 0 when healthy; bit 31 is the error summary and bit 17 flags saturation (a gauge
beyond its calibrated range: the reading is clipped to the range). The sample counter advances
with every sensor sample and wraps at 2^32.

Fault injection: ``freeze`` (the box stops updating: counter and values stand still),
``corrupt_status`` (status error bits set, values keep coming) and ``garbage`` (random counts
with a healthy status and a running counter: only plausibility checks can catch it).
"""

from __future__ import annotations

import enum
from dataclasses import dataclass

import numpy as np

Vec3 = tuple[float, float, float]

GRAVITY_M_PER_S2 = 9.80665
STATUS_ERROR = 1 << 31  # error summary
STATUS_SATURATION = 1 << 17  # saturation or A/D error
STATUS_CORRUPT = STATUS_ERROR | (1 << 18)  # what an injected status fault reports by default
_U32 = 1 << 32
# normal deviates drawn per refill: amortises the generator call, small enough that a refill
# (~40 us) never makes a real-time PLC cycle late; the stream is the same for any block size
_NOISE_BLOCK = 6 * 256


class SensorFault(enum.Enum):
    NONE = "none"
    FREEZE = "freeze"
    CORRUPT_STATUS = "corrupt_status"
    GARBAGE = "garbage"


@dataclass(frozen=True, slots=True)
class SensorParams:
    """Calibration, noise and mounting of the F/T sensor."""

    counts_per_n: float = 1_000_000.0
    counts_per_nm: float = 1_000_000.0
    noise_force_n: float = 0.15  # standard deviation of the white noise per force axis
    noise_torque_nm: float = 0.005  # standard deviation per torque axis
    bias_n: Vec3 = (0.0, 0.0, 0.0)  # zero offset of the forces (removed by the PLC's tare)
    bias_nm: Vec3 = (0.0, 0.0, 0.0)
    tool_mass_kg: float = 0.0  # mass below the sensor: reads as -m (g + a) along z, -m a else
    tool_length_m: float = 0.1  # sensor origin to tool tip, along -z (lever of contact forces)
    range_force_n: Vec3 = (330.0, 330.0, 990.0)  # calibrated range per force axis (±)
    range_torque_nm: Vec3 = (30.0, 30.0, 30.0)
    sample_rate_hz: float = 1000.0
    initial_counter: int = 0  # sample counter at start (set near 2^32 to test the wrap)
    seed: int = 1


@dataclass(slots=True)
class FtReading:
    """The input assembly as the PLC sees it (ST_FtInput)."""

    fx: int = 0  # counts
    fy: int = 0
    fz: int = 0
    tx: int = 0
    ty: int = 0
    tz: int = 0
    status: int = 0
    sample_counter: int = 0


class FtSensor:
    """Turns the true force on the tool into counts, once per sensor sample."""

    def __init__(self, params: SensorParams) -> None:
        if params.sample_rate_hz <= 0.0:
            raise ValueError("sample_rate_hz must be > 0")
        top_counts = max(
            max(params.range_force_n) * params.counts_per_n,
            max(params.range_torque_nm) * params.counts_per_nm,
        )
        if top_counts >= 1 << 31:
            raise ValueError("the calibrated range does not fit a DINT at this counts scaling")
        self.params = params
        self.reading = FtReading(sample_counter=params.initial_counter % _U32)
        self.fault = SensorFault.NONE
        self.corrupt_status_word = STATUS_CORRUPT
        self._rng = np.random.default_rng(params.seed)
        self._offsets: list[float] = []  # per sample: bias + weight + noise, 6 values
        self._offset_at = 0
        self._lever_m = params.tool_length_m
        self._counts_per_n = params.counts_per_n
        self._counts_per_nm = params.counts_per_nm
        self._sample_period_s = 1.0 / params.sample_rate_hz
        self._since_sample_s = 0.0
        self._ranges = (*params.range_force_n, *params.range_torque_nm)
        self.last_force_n: Vec3 = (0.0, 0.0, 0.0)  # last sampled load in N, before counts
        self.last_torque_nm: Vec3 = (0.0, 0.0, 0.0)

    # ---- fault injection -------------------------------------------------------------------
    def freeze(self) -> None:
        self.fault = SensorFault.FREEZE

    def corrupt_status(self, status_word: int = STATUS_CORRUPT) -> None:
        if not 0 <= status_word < _U32:
            raise ValueError(f"status_word must be a UDINT, got {status_word}")
        self.fault = SensorFault.CORRUPT_STATUS
        self.corrupt_status_word = status_word

    def garbage(self) -> None:
        self.fault = SensorFault.GARBAGE

    def clear_fault(self) -> None:
        self.fault = SensorFault.NONE

    # ---- sampling ----------------------------------------------------------------------------
    def step(
        self, dt_s: float, contact_force_n: Vec3, accel_m_per_s2: Vec3 = (0.0, 0.0, 0.0)
    ) -> None:
        """Advance ``dt_s``; take a sample for every sample instant that passed.

        ``accel_m_per_s2`` is the tool's acceleration over the step: the sensor reads its
        inertial force ``-m a`` with the contact force.
        """
        self._since_sample_s += dt_s
        # The small tolerance keeps 1 ms cycles at 1 kHz from drifting a sample per few
        # thousand cycles through rounding of the accumulated time.
        samples = int((self._since_sample_s + 1e-12) / self._sample_period_s)
        if samples <= 0:
            return
        self._since_sample_s -= samples * self._sample_period_s
        if self.fault is SensorFault.FREEZE:
            return
        r = self.reading
        r.sample_counter = (r.sample_counter + samples) % _U32
        if self.fault is SensorFault.GARBAGE:
            self._write_garbage()
            return
        m = self.params.tool_mass_kg
        if m != 0.0:
            ax, ay, az = accel_m_per_s2
            fx, fy, fz = contact_force_n
            contact_force_n = (fx - m * ax, fy - m * ay, fz - m * az)
        self._sample(contact_force_n)
        if self.fault is SensorFault.CORRUPT_STATUS:
            r.status = self.corrupt_status_word

    def _refill(self) -> None:
        """Draw a block of samples' noise, with bias and tool weight folded in (N, N·m)."""
        p = self.params
        sigma = np.array([p.noise_force_n] * 3 + [p.noise_torque_nm] * 3)
        offset = np.array([*p.bias_n, *p.bias_nm])
        offset[2] -= p.tool_mass_kg * GRAVITY_M_PER_S2
        noise = self._rng.standard_normal((_NOISE_BLOCK // 6, 6))
        self._offsets = (noise * sigma + offset).ravel().tolist()
        self._offset_at = 0

    def _sample(self, contact_force_n: Vec3) -> None:
        at = self._offset_at
        if at + 6 > len(self._offsets):
            self._refill()
            at = 0
        self._offset_at = at + 6
        o = self._offsets
        fx, fy, fz = contact_force_n
        # Contact at the tool tip, r = (0, 0, -L) from the sensor origin: T = r × F.
        lever = self._lever_m
        v0 = fx + o[at]
        v1 = fy + o[at + 1]
        v2 = fz + o[at + 2]
        v3 = lever * fy + o[at + 3]
        v4 = -lever * fx + o[at + 4]
        v5 = o[at + 5]
        self.last_force_n = (v0, v1, v2)
        self.last_torque_nm = (v3, v4, v5)
        r0, r1, r2, r3, r4, r5 = self._ranges
        r = self.reading
        if (
            -r0 <= v0 <= r0
            and -r1 <= v1 <= r1
            and -r2 <= v2 <= r2
            and -r3 <= v3 <= r3
            and -r4 <= v4 <= r4
            and -r5 <= v5 <= r5
        ):
            r.status = 0
        else:  # a gauge beyond its calibrated range: clip, flag saturation
            r.status = STATUS_ERROR | STATUS_SATURATION
            v0, v1, v2, v3, v4, v5 = (
                min(max(v, -lim), lim)
                for v, lim in zip((v0, v1, v2, v3, v4, v5), self._ranges, strict=True)
            )
        cpf = self._counts_per_n
        cpt = self._counts_per_nm
        r.fx = round(v0 * cpf)
        r.fy = round(v1 * cpf)
        r.fz = round(v2 * cpf)
        r.tx = round(v3 * cpt)
        r.ty = round(v4 * cpt)
        r.tz = round(v5 * cpt)

    def _write_garbage(self) -> None:
        values = self._rng.integers(-(1 << 31), 1 << 31, size=6).tolist()
        r = self.reading
        r.fx, r.fy, r.fz, r.tx, r.ty, r.tz = values
        r.status = 0
