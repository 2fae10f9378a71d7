# Fig. 1's shield against its power: every soft particle's core is kept molten by its heater,
# so the number of soft particles is the power the packing draws while in use.
scene:
  rows: [5, 4, 5, 4, 5]
  k_ratio: 3.0
  load: 0.01
objectives:
  - {name: S12, kind: contact, particles: [12], measure: max, sense: min}
  - {name: soft, kind: count, of: soft, sense: min}
afpo:
  population: 100
  generations: 500
  seed: 1
