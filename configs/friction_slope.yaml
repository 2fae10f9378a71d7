# Design under friction (the friction issue, section 5): the pattern whose middle bottom
# particle's force F_o,3 rises fastest with F_i over the experiment's 4-10 N (0.08-0.2), measured
# along the Instron ramp of configs/friction_ramp.yaml at mu = 0.3. Is C* still the best?
#   granforce evolve configs/friction_slope.yaml --seed 1 --out slope_1.h5   (make friction-design)
scene:
  units: {k_soft_MPa: 0.349, diameter_mm: 12.0}
  load: {start: 0.005, stop: 0.2, count: 40}
  ramp_steps: 1000
  # the search's ramps are the quasi-static ones (about 20x md's speed; within 7e-4 of md's slope
  # on the Fig. 4 packings); each seed's best is valued again by md's ramps (objectives_md)
  ramp_solver: quasistatic
  friction: {mu: 0.3, mu_wall: 0.3, tangential: mindlin, kt_ratio: 1.0}
solver:
  method: md
  tol: 1.0e-8
objectives:
  - {name: S3, kind: slope, particles: [3], loads: [0.08, 0.2]}
afpo:            # paper, Table 1
  population: 50
  generations: 250
  mutation_rate: 0.05
  seed: 1
