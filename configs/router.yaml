# A force router: a press on the top-left particle 19 should come out under the bottom-right
# particle 5, a press on the top-right particle 23 under the bottom-left particle 1, so the
# packing crosses its force chains. Two load cases, mirror images of each other; two
# objectives, one per case (their exact front: granforce enumerate configs/router.yaml).
scene:
  rows: [5, 4, 5, 4, 5]
  k_ratio: 3.0
  load: 0.002
load_cases:
  - {name: left, top: 0.002, points: {19: [0, -0.002]}}
  - {name: right, top: 0.002, points: {23: [0, -0.002]}}
objectives:
  - {name: F5_left, kind: force, particles: [5], case: left, sense: max}
  - {name: F1_right, kind: force, particles: [1], case: right, sense: max}
afpo:
  population: 100
  generations: 500
  seed: 1
