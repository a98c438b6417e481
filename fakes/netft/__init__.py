"""A fake ATI Net F/T: RDT over UDP and netftapi2.xml over HTTP, fed by a fixed load or the plant's
F/T sensor model, with injectable loss, reordering, duplication, saturation and status faults."""

from fakes.netft.box import NetFtBox, WireFaults, WireStats
from fakes.netft.server import NetFtServer
from fakes.netft.sources import FixedLoad, PlantSensor

__all__ = ["FixedLoad", "NetFtBox", "NetFtServer", "PlantSensor", "WireFaults", "WireStats"]
