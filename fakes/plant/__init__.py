"""Reference plants: CiA 402 drive models, a planar contact surface, the F/T sensor. No I/O."""
