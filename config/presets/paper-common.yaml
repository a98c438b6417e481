# Parameters every paper configuration shares (the paper's Section IV and docs/control.md). The six
# experiment presets extend this file; any ST_Params field not named keeps the PLC's default.
name: paper-common
description: "paper parameters (M_d 1, D_d 50, k_v 50, k_p 625, F_d 10 N, F_th 3 N), no traverse"
params:
  fMassD: 1.0
  fDampingD: 50.0
  fKv: 50.0
  fKp: 625.0
  fForceDesired: 10.0
  fContactThreshold: 3.0
  fReleaseForce: 1.0
  fReleaseTime: 0.02
  fFilterCutoff: 150.0
  fVelocityMax: 0.3
  fAccelMax: 5.0
  fApproachDepth: 0.0         # the paper's x_d: the expected surface itself
  # The paper's modulation, as fitted: omega 10 1/s reproduces group 3's stall (docs/control.md:
  # F = F_d / (1 + K omega / (2 k_e)) gives 5.6 N at K 3000 and 1.7 N at K 19163).
  fOmega: 10.0
  fDelta: -0.03
  fNu: 0.015
  fRho: 0.06
  fEpsilon: 0.001
  fForceLimit: 90.0           # group 1 peaks at ~61 N: the limit must let the paper's spike happen
  fTraverseLength: 0.0        # stay in CONTACT: the paper's runs only touch and hold
  fToolMass: 0.8               # the plant's spindle and tool: weight and inertial force compensated
