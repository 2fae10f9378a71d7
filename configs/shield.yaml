# The paper's Fig. 1: a particle in the middle of the packing (12, the middle of row 3) is
# shielded when the moduli of the others reroute the force network around it. Under the
# paper's scene and load, minimise the largest contact force on particle 12 (/ F_i).
scene:
  rows: [5, 4, 5, 4, 5]
  k_ratio: 3.0
  load: 0.01
objectives:
  - {name: S12, kind: contact, particles: [12], measure: max, sense: min}
afpo:
  population: 100
  generations: 500
  seed: 1
