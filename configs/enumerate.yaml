# Every pattern of the paper's scene, with the three force objectives of the paper:
# `granforce enumerate configs/enumerate.yaml --out runs/enumerate.h5` certifies all three optima at once.
scene:
  rows: [5, 4, 5, 4, 5]
  k_ratio: 3.0
  load: 0.01
objectives:
  - {name: O0, kind: force, particles: [3]}
  - {name: O1, kind: force, particles: [1, 3, 5]}
  - {name: O2, kind: force, particles: [2, 4]}
  # the paper's Fig. 1 (configs/shield*.yaml): the table keeps particle 12's largest contact
  # force too, so that `make design` certifies the shield configs from it (--forces)
  - {name: S12, kind: contact, particles: [12], measure: max}
