# Welch et al. 2025 ("Greater AI design control aids evolution of computational materials"):
# static logic gates of 10 disks in a box compressed by 0.01 D in width and height, linear
# springs in series, each disk's stiffness in [0.5, 10] and expansion in [0, 0.04] its genes.
# Stiffness encoding: the two top corner disks (8 and 10) are the inputs, 0 = k 0.5, 1 = k 10;
# the output is disk 2's force on the floor (docs/gates.md). Their conditions: both genes (this
# file), or one (design.stiffness: 10, or design.expansion: 0).
scene:
  rows: [3, 4, 3]
  contact: linear
  pair_stiffness: series
  boundary: {x: walls, top: fixed, compression: 0.01, side_compression: 0.01}
design:
  stiffness: {min: 0.5, max: 10.0}
  expansion: {min: 0.0, max: 0.04}
inputs: {particles: [8, 10], encoding: stiffness, off: 0.5, on: 10.0}
objectives:
  - {name: AND, kind: gate, truth: AND, output: {particle: 2, wall: bottom}, measure: welch}
  - {name: OR, kind: gate, truth: OR, output: {particle: 2, wall: bottom}, measure: welch}
  - {name: XOR, kind: gate, truth: XOR, output: {particle: 2, wall: bottom}, measure: welch}
  - {name: NAND, kind: gate, truth: NAND, output: {particle: 2, wall: bottom}, measure: welch}
# their mutation: each gene with probability 0.2; a search of 2,000 designs a seed (2% of theirs)
afpo: {population: 20, generations: 100, mutation_rate: 0.2, seed: 1}
gradient: {evaluations: 2000}
