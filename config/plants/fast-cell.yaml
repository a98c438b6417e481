# Reference plant "fast-cell" (docs/plants.md): a stiffer servo (tau = 20 ms) to show what a
# better design reaches; run it with k_e 1000, 3000 or 19163 N/m (scenarios override k_e).
name: fast-cell
description: Cartesian cell with a 20 ms servo lag; k_e 1000, 3000 or 19163 N/m
drive:                          # every axis; per-axis overrides under "axes"
  tau_s: 0.020                  # first-order velocity lag [s]
  model: first-order            # lag structure (second-order: damping_ratio, tau_s the equivalent lag)
  damping_ratio: 0.7            # used by the second-order model only
  delay_cycles: 1               # transport delay of the target velocity [cycles]
  substeps: 10                  # integration sub-steps per 1 ms cycle
  increments_per_m: 10000000    # 0.1 um per increment, position and velocity (PLC parameter)
  velocity_limit_m_per_s: 0.5   # drive's maximum speed: larger targets are clamped
  accel_limit_m_per_s2: null    # no current limit modelled
  quick_stop_decel_m_per_s2: 10.0
axes:                           # mechanical travel: leaving it faults the drive
  x: {position_min_m: -0.4, position_max_m: 0.4}
  y: {position_min_m: -0.4, position_max_m: 0.4}
  z: {position_min_m: -0.05, position_max_m: 0.4}
surface:                        # where the workpiece nominally is (the controller's x_s)
  normal: [0.0, 0.0, 1.0]       # outward normal q1 (into free space)
  point_m: [0.0, 0.0, 0.0]
  stiffness_n_per_m: 19163      # Table I least-squares slope
  knee_stiffness_n_per_m: null  # 2500 for the Table I knee (first knee_depth_m)
  knee_depth_m: 0.0032
  friction_mu: 0.0
sensor:                         # ATI Delta SI-330-30 on a Net F/T box
  counts_per_n: 1000000
  counts_per_nm: 1000000
  noise_force_n: 0.15           # white noise per force axis (1 sigma) [N]
  noise_torque_nm: 0.005
  bias_n: [0.42, -0.31, 1.25]   # zero offset: the PLC tares it away in free space
  bias_nm: [0.012, -0.008, 0.003]
  tool_mass_kg: 0.8             # spindle and tool below the sensor
  tool_length_m: 0.12           # sensor origin to tool tip
  range_force_n: [330.0, 330.0, 990.0]
  range_torque_nm: [30.0, 30.0, 30.0]
  sample_rate_hz: 1000
  initial_counter: 0
  seed: 1
estop_sto_delay_s: null         # the E-stop chain goes to the PLC only (no STO modelled)
