# The traverse of issue 3: rigid workpiece with Coulomb friction for the 50 mm tangential move.
name: traverse
description: k_e 19163 N/m, friction mu 0.3, surface at the expected position
surface_offset_mm: 0.0
start_height_mm: 100.0
stiffness_n_per_m: 19163
friction_mu: 0.3
