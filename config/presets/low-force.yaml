# A first pass on a real cell, or the hardware tests: GUARDED for the slower (60 ms) servo, at half
# the force and a third of the speed, with tight limits. The tool stops (FORCE_LIMIT retract) at
# 25 N instead of 80 N. Set fTauHat to the cell's commissioned servo lag before using it.
name: low-force
description: "first pass on a real cell: 5 N, slow approach, tight force limit"
extends: guarded-paper-cell
params:
  fForceDesired: 5.0
  fContactThreshold: 2.0
  fReleaseForce: 0.5
  fForceLimit: 25.0
  fVelocityMax: 0.1
  fTraverseLength: 0.0
