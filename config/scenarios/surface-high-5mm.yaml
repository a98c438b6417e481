# The true surface is 5 mm above the expected one: contact comes early, inside the slow zone's
# margin at best.
name: surface-high-5mm
description: true surface 5 mm above the expected position, start 100 mm above the expected one
surface_offset_mm: 5.0
start_height_mm: 100.0
