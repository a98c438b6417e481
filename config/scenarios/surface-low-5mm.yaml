# The true surface is 5 mm below the expected one: contact comes later and faster.
name: surface-low-5mm
description: true surface 5 mm below the expected position, start 100 mm above the expected one
surface_offset_mm: -5.0
start_height_mm: 100.0
