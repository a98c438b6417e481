# Robustness: the drives' transport delay is 2 cycles instead of 1 (a slower fieldbus update).
name: robust-delay2
description: surface at the expected position, 2-cycle drive delay
surface_offset_mm: 0.0
start_height_mm: 100.0
drive:
  delay_cycles: 2
