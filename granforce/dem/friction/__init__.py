"""Friction: damped dynamics with rotation (md), the quasi-static increment and its Newton (qs_kernel, qs_newton, qs_ramp), and the experiment's load ramp (ramp)."""
