# Issue 3's machining pass on the fast cell: GUARDED approach and contact, then a 50 mm
# tangential traverse along +x at 20 mm/s holding F_d, then the retract to 50 mm.
name: GUARDED-fast-cell-pass
description: "GUARDED with the 50 mm traverse at 20 mm/s (fast cell)"
extends: guarded-fast-cell
plant: fast-cell
params:
  fTraverseDirX: 1.0
  fTraverseDirY: 0.0
  fTraverseDirZ: 0.0
  fTraverseLength: 0.05
  fTraverseFeed: 0.02
  fSettleBand: 1.0
  fSettleTime: 0.1
  fRetractHeight: 0.05
  fRetractSpeed: 0.05
