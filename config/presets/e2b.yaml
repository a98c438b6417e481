# Paper experiment E2b (docs/control.md, "What the paper reports").
name: E2b
description: "DS modulation before contact, impedance after, K_e 1000 (paper Fig. 6: keeps oscillating)"
extends: paper-common
plant: paper-cell
params:
  eStrategy: MODULATED_APPROACH
  fStiffnessFree: 1000.0
  fStiffnessContact: 1000.0
