# The surface is where the controller expects it; the tool starts 100 mm above it.
name: nominal
description: true surface at the expected position, start 100 mm above, no friction
surface_offset_mm: 0.0
start_height_mm: 100.0
