# Paper experiment E1b (docs/control.md, "What the paper reports").
name: E1b
description: "impedance only, K_e 500 free -> 19163 contact (paper Fig. 4: ~30 N, >5 s fall)"
extends: paper-common
plant: paper-cell
params:
  eStrategy: IMPEDANCE_ONLY
  fStiffnessFree: 500.0
  fStiffnessContact: 19163.0
