"""What a fake Net F/T measures: a fixed load, or the plant's F/T sensor model. No I/O.

A source gives one sample per RDT record: six values in counts, the status word and the box's
internal sample counter (``ft_sequence``), plus the calibration the box publishes in
``netftapi2.xml`` (counts per unit and the unit names) and the calibrated ranges.
"""

from __future__ import annotations

from collections.abc import Callable
from typing import Protocol

from fakes.plant import FtSensor, SensorParams

Counts = tuple[int, int, int, int, int, int]
Vec3 = tuple[float, float, float]

# SI value of one unit of the names the box may publish (scfgfu / scfgtu)
FORCE_UNITS_N = {"N": 1.0, "lbf": 4.4482216152605, "kN": 1000.0}
TORQUE_UNITS_NM = {"Nm": 1.0, "lbf-in": 0.1129848290276167, "Nmm": 1e-3}
STATUS_ERROR = 1 << 31
STATUS_SATURATION = 1 << 17
_U32 = 1 << 32


class Source(Protocol):
    counts_per_force: float  # counts per force unit (cfgcpf)
    counts_per_torque: float  # counts per torque unit (cfgcpt)
    force_unit: str
    torque_unit: str

    def sample(self) -> tuple[Counts, int, int]:
        """(counts, status word, ft_sequence) of the next sensor sample."""
        ...

    def range_si(self) -> tuple[float, ...]:
        """Calibrated range per axis, in N and N·m."""
        ...

    def range_counts(self) -> Counts:
        """Calibrated range per axis, in counts."""
        ...


class FixedLoad:
    """A constant load (no noise), in any published units; saturates beyond its range."""

    def __init__(
        self,
        force_n: Vec3 = (0.0, 0.0, 0.0),
        torque_nm: Vec3 = (0.0, 0.0, 0.0),
        *,
        counts_per_force: float = 1_000_000.0,
        counts_per_torque: float = 1_000_000.0,
        force_unit: str = "N",
        torque_unit: str = "Nm",
        range_force_n: Vec3 = (330.0, 330.0, 990.0),
        range_torque_nm: Vec3 = (30.0, 30.0, 30.0),
        samples_per_record: int = 1,
    ) -> None:
        if force_unit not in FORCE_UNITS_N or torque_unit not in TORQUE_UNITS_NM:
            raise ValueError(
                f"units must be one of {sorted(FORCE_UNITS_N)} and {sorted(TORQUE_UNITS_NM)}"
            )
        self.force_n = force_n
        self.torque_nm = torque_nm
        self.counts_per_force = counts_per_force
        self.counts_per_torque = counts_per_torque
        self.force_unit = force_unit
        self.torque_unit = torque_unit
        self._ranges = (*range_force_n, *range_torque_nm)
        self._per_si = (
            *[counts_per_force / FORCE_UNITS_N[force_unit]] * 3,
            *[counts_per_torque / TORQUE_UNITS_NM[torque_unit]] * 3,
        )
        self._step = samples_per_record  # the box's 7 kHz counter advances by the decimation
        self._ft_sequence = 0

    def range_si(self) -> tuple[float, ...]:
        return self._ranges

    def range_counts(self) -> Counts:
        r = [round(lim * k) for lim, k in zip(self._ranges, self._per_si, strict=True)]
        return (r[0], r[1], r[2], r[3], r[4], r[5])

    def sample(self) -> tuple[Counts, int, int]:
        values = [*self.force_n, *self.torque_nm]
        status = 0
        if any(abs(v) > lim for v, lim in zip(values, self._ranges, strict=True)):
            status = STATUS_ERROR | STATUS_SATURATION
            values = [max(-lim, min(lim, v)) for v, lim in zip(values, self._ranges, strict=True)]
        c = [round(v * k) for v, k in zip(values, self._per_si, strict=True)]
        self._ft_sequence = (self._ft_sequence + self._step) % _U32
        return (c[0], c[1], c[2], c[3], c[4], c[5]), status, self._ft_sequence


class PlantSensor:
    """The plant's F/T sensor model, one sensor sample per record, loaded by ``contact_force``
    (a callable giving the contact force on the tool in N; zero by default)."""

    force_unit = "N"
    torque_unit = "Nm"

    def __init__(
        self,
        params: SensorParams | None = None,
        contact_force: Callable[[], Vec3] | None = None,
    ) -> None:
        self.sensor = FtSensor(params or SensorParams())
        p = self.sensor.params
        self.counts_per_force = p.counts_per_n
        self.counts_per_torque = p.counts_per_nm
        self._contact = contact_force or (lambda: (0.0, 0.0, 0.0))
        self._period_s = 1.0 / p.sample_rate_hz

    def range_si(self) -> tuple[float, ...]:
        p = self.sensor.params
        return (*p.range_force_n, *p.range_torque_nm)

    def range_counts(self) -> Counts:
        p = self.sensor.params
        f = [round(v * p.counts_per_n) for v in p.range_force_n]
        t = [round(v * p.counts_per_nm) for v in p.range_torque_nm]
        return (f[0], f[1], f[2], t[0], t[1], t[2])

    def sample(self) -> tuple[Counts, int, int]:
        self.sensor.step(self._period_s, self._contact())
        r = self.sensor.reading
        return (r.fx, r.fy, r.fz, r.tx, r.ty, r.tz), r.status, r.sample_counter
