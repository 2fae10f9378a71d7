# The authors' polycomputing packing (GECCO 2023, exp3): one design that is a NAND gate at
# w = 10 and at w = 20 at once; AFPO on the two gate errors and age.
scene:
  lattice: {rows: 5, columns: 6, spacing: 0.1}
  boundary: {x: periodic, top: fixed}
  contact: harmonic
  pair_stiffness: equal_same
  compression: 0.1
response: {source: 4, output: 28, amplitude: 0.001, drag: 1.0, omega: 10, method: linear}
objectives:
  - {name: nand10, kind: gate, truth: NAND, omega: 10, output: 28, measure: worst, round: 2}
  - {name: nand20, kind: gate, truth: NAND, omega: 20, output: 28, measure: worst, round: 2}
afpo:
  population: 100
  generations: 500
  seed: 1
