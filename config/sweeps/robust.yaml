# Issue 9: GUARDED on plants it was not tuned to. Every case runs the shipped preset (no
# per-case tuning beyond what the operator knows of the cell: its acceleration limit, the tool
# mass, the stiffness range). Metrics are on the plant's true normal contact force.
#   python scripts/sweep.py config/sweeps/robust.yaml --out out/sweep --json
description: GUARDED robust to servo lag, drive limits, inertia, stiff and sloping workpieces
defaults:
  plant: fast-cell
  preset: guarded-fast-cell
  duration_s: 2.5               # covers contact, settling and the 1 s oscillation window
  targets: {peak_force_n: 12.5, contact_time_s: 1.0, settle_after_contact_s: 0.35,
            liftoffs: 0, no_oscillation: true, no_fault: true}
cases:
  # fast cell over offset x stiffness x noise seed, one plant change at a time
  - name: lag-10ms
    plant_overrides: {drive: {tau_s: 0.010}}
    matrix: &grid {surface_offset_mm: [-5, 0, 5],
                   stiffness_n_per_m: [500, 1000, 3000, 19163, 50000], seed: [1, 2, 3]}
  - name: lag-20ms
    matrix: *grid
  - name: lag-40ms
    plant_overrides: {drive: {tau_s: 0.040}}
    matrix: *grid
  - name: accel-2
    plant_overrides: {drive: {accel_limit_m_per_s2: 2.0}}
    params: {fAccelMax: 2.0}
    targets: {contact_time_s: 1.2}
    matrix: *grid
  # the same drive, but the operator's fAccelMax stays 5 m/s^2: the PLC plans with what it sees
  # the drives reach (no impact; the approach is slower than with the limit known)
  - name: accel-2-observed
    plant_overrides: {drive: {accel_limit_m_per_s2: 2.0}}
    targets: {contact_time_s: null}
    matrix: {surface_offset_mm: [-5, 0, 5], stiffness_n_per_m: [500, 1000, 3000, 19163, 50000]}
  - name: accel-3
    plant_overrides: {drive: {accel_limit_m_per_s2: 3.0}}
    params: {fAccelMax: 3.0}
    matrix: *grid
  - name: second-order
    plant_overrides: {drive: {model: second-order, damping_ratio: 0.7}}
    matrix: *grid
  - name: tool-2kg
    plant_overrides: {sensor: {tool_mass_kg: 2.0}}
    params: {fToolMass: 2.0}
    matrix: *grid
  # steel on steel: the operator's stiffness range includes it
  - name: stiff-100k
    scenario: {stiffness_n_per_m: 100000}
    params: {fStiffnessMax: 100000.0}
    targets: {peak_force_n: 15.0, contact_time_s: null}
    matrix: {surface_offset_mm: [-5, 0, 5], seed: [1, 2, 3]}
  # the paper cell with its own preset, true lag 40 / 60 / 90 ms
  - name: paper-lag-40ms
    plant: paper-cell
    preset: guarded-paper-cell
    plant_overrides: {drive: {tau_s: 0.040}}
    duration_s: 3.5
    targets: &paper {peak_force_n: 14.0, contact_time_s: 2.3, settle_after_contact_s: 1.0,
                     liftoffs: null, no_oscillation: null}
    matrix: &paper_grid {surface_offset_mm: [-5, 0, 5], stiffness_n_per_m: [1000, 3000, 19163]}
  - name: paper-lag-60ms
    plant: paper-cell
    preset: guarded-paper-cell
    duration_s: 3.5
    targets: *paper
    matrix: *paper_grid
  - name: paper-lag-90ms
    plant: paper-cell
    preset: guarded-paper-cell
    plant_overrides: {drive: {tau_s: 0.090}}
    duration_s: 3.5
    targets: *paper
    matrix: *paper_grid
  # a 50 mm traverse at 20 mm/s, mu 0.3, on a surface tilted along and across the path
  - name: tilt-along-5deg
    preset: guarded-fast-cell-pass
    scenario: {stiffness_n_per_m: 19163, friction_mu: 0.3,
               surface_normal: [-0.0871557, 0.0, 0.9961947]}
    duration_s: 5.0
    targets: &traverse {traverse_band_n: 1.5, completes: true, settle_after_contact_s: null}
  - name: tilt-along-10deg
    preset: guarded-fast-cell-pass
    scenario: {stiffness_n_per_m: 19163, friction_mu: 0.3,
               surface_normal: [-0.1736482, 0.0, 0.9848078]}
    duration_s: 5.0
    targets: *traverse
  - name: tilt-across-5deg
    preset: guarded-fast-cell-pass
    scenario: {stiffness_n_per_m: 19163, friction_mu: 0.3,
               surface_normal: [0.0, -0.0871557, 0.9961947]}
    duration_s: 5.0
    targets: *traverse
  - name: tilt-across-10deg
    preset: guarded-fast-cell-pass
    scenario: {stiffness_n_per_m: 19163, friction_mu: 0.3,
               surface_normal: [0.0, -0.1736482, 0.9848078]}
    duration_s: 5.0
    targets: *traverse
  # several things at once: lag +50 %, 3 cycles delay, k 50 000, surface 5 mm high, 2 kg tool
  - name: combined
    plant_overrides: {drive: {tau_s: 0.030, delay_cycles: 3}, sensor: {tool_mass_kg: 2.0}}
    scenario: {surface_offset_mm: 5, stiffness_n_per_m: 50000}
    params: {fToolMass: 2.0}
    targets: {peak_force_n: 15.0, contact_time_s: null, settle_after_contact_s: null}
    matrix: {seed: [1, 2, 3]}
