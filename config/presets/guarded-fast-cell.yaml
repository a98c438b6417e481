# GUARDED on the fast cell (servo lag 20 ms): DS to a guard surface 5 mm above the expected one,
# creep at delta below it, then the stiffness-normalised admittance with the online k_hat.
# The servo-lag feedforward (fLagFeedforward) inverts the drive's velocity loop on the normal
# command, as the PLC identifies it during the approach (first or second order); without it the contact speed that keeps the peak under 11.5 N (~18 mm/s) makes the
# -5 mm surface take 1.13 s to reach. fTm 5 ms (not 2 ms): the feedforward differentiates the
# admittance output, and 5 ms keeps its noise at ~5 mm/s on a 1000 N/m surface.
name: GUARDED-fast-cell
description: "recommended strategy for the fast cell (tau 20 ms)"
plant: fast-cell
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
  fDelta: -0.030              # creep speed below the guard surface [m/s]
  fNu: 0.015
  fRho: 0.012                 # v^2/(2a) + 3 mm: the feedforward removes the v*tau term
  fEpsilon: 0.001
  fGuardOffset: 0.005
  fTauHat: 0.020
  fTm: 0.005
  fLagFeedforward: 1.0
  fSecantLowForce: 0.5
  fRlsForgetting: 0.98
  fRlsMinStep: 0.00001
  fStiffnessMin: 500.0
  fStiffnessMax: 50000.0
  fTraverseLength: 0.0        # the pass test sets the 50 mm traverse itself
  fToolMass: 0.8               # the plant's spindle and tool: weight and inertial force compensated
