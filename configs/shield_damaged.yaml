# Fig. 1 with a damaged particle: 12 cannot be switched (it stays soft) and the packing may
# draw the power of at most 8 soft particles in all; shield particle 12 within that.
scene:
  rows: [5, 4, 5, 4, 5]
  k_ratio: 3.0
  load: 0.01
objectives:
  - {name: S12, kind: contact, particles: [12], measure: max, sense: min}
constraints:
  fixed: {12: soft}
  bounds:
    - {kind: count, of: soft, max: 8}
afpo:
  population: 100
  generations: 500
  seed: 1
