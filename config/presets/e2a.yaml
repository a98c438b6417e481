# Paper experiment E2a (docs/control.md, "What the paper reports").
name: E2a
description: "DS modulation before contact, impedance after, K_e 3000 (paper Fig. 5: <40 N, stable)"
extends: paper-common
plant: paper-cell
params:
  eStrategy: MODULATED_APPROACH
  fStiffnessFree: 3000.0
  fStiffnessContact: 3000.0
