"""Real experiments: Hertz-law fits of Instron compressions (instron), photoelastic forces (photo), and measured against simulated (compare, compare_friction)."""
