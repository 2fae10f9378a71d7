# The authors' single NAND gate (Parsa et al., GECCO 2023, exp1): 30 equal disks, lattice
# 5 x 6, periodic in x between fixed walls, harmonic contacts, compressed by inflating D.
scene:
  lattice: {rows: 5, columns: 6, spacing: 0.1}
  boundary: {x: periodic, top: fixed}
  contact: harmonic
  pair_stiffness: equal_same
  compression: 0.1
response: {source: 4, output: 28, amplitude: 0.001, drag: 1.0, omega: 10, method: linear}
afpo:
  population: 50
  generations: 500
  seed: 1
objectives:
  - {name: nand10, kind: gate, truth: NAND, omega: 10, output: 28, measure: worst, round: 2}
