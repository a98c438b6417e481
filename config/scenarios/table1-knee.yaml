# The paper's Table I: 2500 N/m over the first 3.2 mm of contact, then k_e.
name: table1-knee
description: rigid workpiece with the Table I knee, surface at the expected position
surface_offset_mm: 0.0
start_height_mm: 100.0
knee: true
