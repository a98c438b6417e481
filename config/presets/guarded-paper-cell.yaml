# GUARDED on the paper cell (servo lag 60 ms): DS to a guard surface 5 mm above the expected one,
# creep at delta below it, then the stiffness-normalised admittance with the online k_hat.
# Feedforward and fTm as on the fast cell (see guarded-fast-cell.yaml); the slower servo needs a
# slower creep (-15 mm/s) and a larger transition margin (mis-estimated lag costs more here).
name: GUARDED-paper-cell
description: "recommended strategy for the paper cell (tau 60 ms)"
plant: paper-cell
params:
  eStrategy: GUARDED
  fKv: 50.0
  fKp: 625.0
  fApproachDepth: 0.1         # PD target far below: free flight runs at v_max until the DS slows it
  fForceDesired: 10.0
  fContactThreshold: 3.0
  fReleaseForce: 1.0
  fReleaseTime: 0.02
  fFilterCutoff: 150.0
  fVelocityMax: 0.3
  fAccelMax: 5.0
  fOmega: 100.0
  fDelta: -0.015              # creep speed below the guard surface [m/s]
  fNu: 0.0075
  fRho: 0.014                 # v^2/(2a) + 5 mm: the feedforward removes the v*tau term
  fEpsilon: 0.001
  fGuardOffset: 0.005
  fTauHat: 0.060
  fTm: 0.005
  fLagFeedforward: 1.0
  fSecantLowForce: 0.5
  fRlsForgetting: 0.98
  fRlsMinStep: 0.00001
  fStiffnessMin: 500.0
  fStiffnessMax: 50000.0
  fTraverseLength: 0.0        # the pass test sets the 50 mm traverse itself
  fToolMass: 0.8               # the plant's spindle and tool: weight and inertial force compensated
