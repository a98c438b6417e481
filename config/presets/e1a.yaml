# Paper experiment E1a (docs/control.md, "What the paper reports").
name: E1a
description: "impedance only, K_e 200 free -> 3000 contact (paper Fig. 3: >60 N, ~2 s fall)"
extends: paper-common
plant: paper-cell
params:
  eStrategy: IMPEDANCE_ONLY
  fStiffnessFree: 200.0
  fStiffnessContact: 3000.0
