# Paper experiment E3a (docs/control.md, "What the paper reports").
name: E3a
description: "DS modulation before and after contact, K_e 3000 (paper Fig. 7: fluctuates)"
extends: paper-common
plant: paper-cell
params:
  eStrategy: MODULATED_THROUGHOUT
  fStiffnessFree: 3000.0
  fStiffnessContact: 3000.0
