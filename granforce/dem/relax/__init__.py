"""Relaxers of the frictionless force scene from the touching lattice: md, fire, flow, newton, their SIMD lanes (lanes, lane_fire, lane_flow), batches (batch) and the default protocol (protocol)."""
