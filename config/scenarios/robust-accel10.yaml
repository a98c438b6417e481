# Robustness: the servos' current limit caps the acceleration at 10 m/s^2.
name: robust-accel10
description: surface at the expected position, drive acceleration limited to 10 m/s^2
surface_offset_mm: 0.0
start_height_mm: 100.0
drive:
  accel_limit_m_per_s2: 10.0
