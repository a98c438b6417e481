"""The cell's mechanics: three Cartesian axes, the workpiece surface and the F/T sensor. No I/O.

Axes 1..3 move the tool tip along base x, y, z (z up). Each PLC cycle the I/O writes the drives'
RxPDOs into ``inputs``, calls ``step(dt_s)``, and copies ``outputs`` (TxPDOs, the sensor's input
assembly, the E-stop chain) to the PLC. The sensor reads the contact force, the tool's weight and
its inertial force (the tool's acceleration over the cycle, from the drives' velocities).
``inputs.axes[i]`` and ``outputs.axes[i]`` are the drives' own command and feedback records, so
nothing is copied inside the plant.

E-stop: pressing it opens the chain at once (``outputs.estop_ok`` is False); with
``estop_sto_delay_s`` set, the drives' safe torque off follows after that delay (a category 1
stop: the PLC gets the delay to stop the axes itself); with None the chain only goes to the PLC.
"""

from __future__ import annotations

from dataclasses import dataclass, field

from fakes.plant.drive import ERROR_INJECTED, Drive, DriveCommand, DriveFeedback, DriveParams
from fakes.plant.ftsensor import STATUS_CORRUPT, FtReading, FtSensor, SensorParams
from fakes.plant.surface import Surface, SurfaceParams, Vec3

AXIS_NAMES = ("x", "y", "z")


@dataclass(frozen=True, slots=True)
class PlantParams:
    """Everything that defines one plant instance (a reference plant plus a scenario)."""

    name: str = "plant"
    drives: tuple[DriveParams, DriveParams, DriveParams] = field(
        default_factory=lambda: (DriveParams(), DriveParams(), DriveParams())
    )
    surface: SurfaceParams = field(default_factory=SurfaceParams)
    sensor: SensorParams = field(default_factory=SensorParams)
    start_position_m: Vec3 = (0.0, 0.0, 0.1)  # tool tip at power-up
    estop_sto_delay_s: float | None = None  # None: the E-stop only reaches the PLC


@dataclass(slots=True)
class PlantInputs:
    """What the PLC drives: the three RxPDOs."""

    axes: list[DriveCommand] = field(default_factory=list)


@dataclass(slots=True)
class PlantOutputs:
    """What the PLC reads: the three TxPDOs, the sensor's input assembly, the E-stop chain."""

    axes: list[DriveFeedback] = field(default_factory=list)
    ft: FtReading = field(default_factory=FtReading)
    estop_ok: bool = True


class Plant:
    """Three drives + surface + sensor, advanced one PLC cycle at a time."""

    def __init__(self, params: PlantParams) -> None:
        self.params = params
        self.drives = [
            Drive(p, position_m=x0)
            for p, x0 in zip(params.drives, params.start_position_m, strict=True)
        ]
        self.surface = Surface(params.surface)
        self.sensor = FtSensor(params.sensor)
        self.inputs = PlantInputs(axes=[d.command for d in self.drives])
        self.outputs = PlantOutputs(
            axes=[d.feedback for d in self.drives], ft=self.sensor.reading, estop_ok=True
        )
        self.time_s = 0.0
        self.cycle_count = 0
        self.contact_force_n: Vec3 = (0.0, 0.0, 0.0)  # true force of the surface on the tool
        self.tool_accel_m_per_s2: Vec3 = (0.0, 0.0, 0.0)  # mean over the last cycle
        self._estop_pressed = False
        self._estop_elapsed_s = 0.0
        self._sample_force()

    # ---- state -------------------------------------------------------------------------------
    @property
    def position_m(self) -> Vec3:
        d = self.drives
        return (d[0].position_m, d[1].position_m, d[2].position_m)

    @property
    def velocity_m_per_s(self) -> Vec3:
        d = self.drives
        return (d[0].velocity_m_per_s, d[1].velocity_m_per_s, d[2].velocity_m_per_s)

    @property
    def normal_force_n(self) -> float:
        """True compressive normal force (what an ideal sensor would measure along q1) [N]."""
        return self.surface.normal_force_n

    @property
    def surface_distance_m(self) -> float:
        """Signed distance of the tool tip to the true surface, > 0 in free space [m]."""
        x, y, z = self.position_m
        return self.surface.distance_m(x, y, z)

    # ---- one cycle ---------------------------------------------------------------------------
    def step(self, dt_s: float) -> None:
        """Advance one PLC cycle of ``dt_s`` seconds."""
        if self._estop_pressed:
            self._estop_elapsed_s += dt_s
            delay = self.params.estop_sto_delay_s
            if delay is not None and self._estop_elapsed_s >= delay:
                for d in self.drives:
                    d.power_ok = False
        dx, dy, dz = self.drives
        vx0, vy0, vz0 = dx.velocity_m_per_s, dy.velocity_m_per_s, dz.velocity_m_per_s
        dx.step(dt_s)
        dy.step(dt_s)
        dz.step(dt_s)
        vx, vy, vz = dx.velocity_m_per_s, dy.velocity_m_per_s, dz.velocity_m_per_s
        # the tool's mean acceleration over the cycle: the sensor reads its inertial force
        accel = ((vx - vx0) / dt_s, (vy - vy0) / dt_s, (vz - vz0) / dt_s)
        self.tool_accel_m_per_s2 = accel
        force = self.surface.force((dx.position_m, dy.position_m, dz.position_m), (vx, vy, vz))
        self.contact_force_n = force
        self.sensor.step(dt_s, force, accel)
        self.outputs.estop_ok = not self._estop_pressed
        self.time_s += dt_s
        self.cycle_count += 1

    def _sample_force(self) -> None:
        self.contact_force_n = self.surface.force(self.position_m, self.velocity_m_per_s)

    # ---- fault injection ---------------------------------------------------------------------
    def freeze_sensor(self) -> None:
        self.sensor.freeze()

    def corrupt_sensor(self, garbage: bool = False, status_word: int = STATUS_CORRUPT) -> None:
        """Status error (default) or random counts with a healthy status (``garbage``)."""
        if garbage:
            self.sensor.garbage()
        else:
            self.sensor.corrupt_status(status_word)

    def drive_fault(self, axis: int, error_code: int = ERROR_INJECTED) -> None:
        """Fault the drive of ``axis`` (1..3); it stays faulted until ``clear_faults``."""
        self._drive(axis).inject_fault(error_code)

    def shift_surface(self, offset_mm: float) -> None:
        """Move the true surface along its normal by ``offset_mm`` (positive: into free space)."""
        self.surface.shift(offset_mm * 1e-3)

    def estop(self, pressed: bool) -> None:
        """Press (True) or release (False) the E-stop. Releasing restores drive power."""
        self._estop_pressed = pressed
        self._estop_elapsed_s = 0.0
        if not pressed:
            for d in self.drives:
                d.power_ok = True
        self.outputs.estop_ok = not pressed

    def clear_faults(self) -> None:
        """Remove every injected cause: sensor fault, drive faults, a pressed E-stop.

        The PLC still has to reset faulted drives; a surface shift stays (it is a change of the
        workpiece, not a fault).
        """
        self.sensor.clear_fault()
        for d in self.drives:
            d.clear_fault()
        if self._estop_pressed:
            self.estop(False)

    def _drive(self, axis: int) -> Drive:
        if not 1 <= axis <= len(self.drives):
            raise ValueError(f"axis must be 1..{len(self.drives)}, got {axis}")
        return self.drives[axis - 1]
