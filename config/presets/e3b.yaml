# Paper experiment E3b (docs/control.md, "What the paper reports").
name: E3b
description: "DS modulation before and after contact, K_e 19163 (paper Fig. 8: slow)"
extends: paper-common
plant: paper-cell
params:
  eStrategy: MODULATED_THROUGHOUT
  fStiffnessFree: 19163.0
  fStiffnessContact: 19163.0
