# Static gates on the paper's own scene (docs/gates.md, "Gates on the paper's scene, certified"):
# the 23 frictionless Hertz disks under the top load 0.01 k_soft D^2, soft/stiff patterns
# (1 = stiff, k = 3). The inputs are presses, downward point loads of 0.002 k_soft D^2 (a fifth
# of the top load, the router's press) on the top corners 19 and 23, mirror images of each other,
# so that case "01" is case "10" of the mirror pattern. The output is the floor force of the
# bottom row's middle disk 3, in k_soft D^2; each gate is valued by its margin (the smallest
# on-output less the largest off-output). `make gates-certify` enumerates all 2^23 patterns
# for every gate and every bottom disk (python -m granforce.pipeline.gates_certify).
scene:
  rows: [5, 4, 5, 4, 5]
  k_ratio: 3.0
  load: 0.01
design:
  stiffness: binary
inputs: {particles: [19, 23], encoding: press, off: 0.0, on: 0.002}
objectives:
  - {name: AND, kind: gate, truth: AND, output: {particle: 3, wall: bottom}, measure: margin}
  - {name: OR, kind: gate, truth: OR, output: {particle: 3, wall: bottom}, measure: margin}
  - {name: XOR, kind: gate, truth: XOR, output: {particle: 3, wall: bottom}, measure: margin}
  - {name: NAND, kind: gate, truth: NAND, output: {particle: 3, wall: bottom}, measure: margin}
  - {name: NOR, kind: gate, truth: NOR, output: {particle: 3, wall: bottom}, measure: margin}
  - {name: XNOR, kind: gate, truth: XNOR, output: {particle: 3, wall: bottom}, measure: margin}
afpo: {population: 50, generations: 40, mutation_rate: 0.05, seed: 1}
