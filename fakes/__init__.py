"""The simulated cell: soft PLC, plant, I/O map, clock and ADS server."""
