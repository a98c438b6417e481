name: soft-1000
description: compliant workpiece, k_e 1000 N/m, surface at the expected position
surface_offset_mm: 0.0
start_height_mm: 100.0
stiffness_n_per_m: 1000
