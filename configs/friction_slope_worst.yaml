# Design under friction, robust (the friction issue, section 5): configs/friction_slope.yaml's
# slope of F_o,3 over 4-10 N at mu = 0.3, taken as its worst over 20 seeded draws of 2%
# polydispersity (the experiments' "< 2%"). A pattern is excluded where any draw's ramp rearranges
# inside the range. Each evaluation is 20 ramps, so the budget is P = 20, G = 20 (about 400
# evaluations a seed), not the paper's.
#   granforce evolve configs/friction_slope_worst.yaml --seed 1 --out worst_1.h5   (make friction-design)
scene:
  units: {k_soft_MPa: 0.349, diameter_mm: 12.0}
  load: {start: 0.005, stop: 0.2, count: 40}
  ramp_steps: 1000
  ramp_solver: quasistatic
  friction: {mu: 0.3, mu_wall: 0.3, tangential: mindlin, kt_ratio: 1.0}
  polydispersity: 0.02
  ensemble: {size: 20}
solver:
  method: md
  tol: 1.0e-8
objectives:
  - {name: S3, kind: slope, particles: [3], loads: [0.08, 0.2], over: worst}
afpo:
  population: 20
  generations: 20
  mutation_rate: 0.05
  seed: 1
