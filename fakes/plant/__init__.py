"""Reference plants: CiA 402 drive models, a planar contact surface, the F/T sensor. No I/O."""

from fakes.plant.drive import Drive, DriveCommand, DriveFeedback, DriveParams, DriveState
from fakes.plant.ftsensor import FtReading, FtSensor, SensorFault, SensorParams
from fakes.plant.plant import Plant, PlantInputs, PlantOutputs, PlantParams
from fakes.plant.surface import Surface, SurfaceParams

__all__ = [
    "Drive",
    "DriveCommand",
    "DriveFeedback",
    "DriveParams",
    "DriveState",
    "FtReading",
    "FtSensor",
    "Plant",
    "PlantInputs",
    "PlantOutputs",
    "PlantParams",
    "SensorFault",
    "SensorParams",
    "Surface",
    "SurfaceParams",
]
