"""The search problems of granforce.search.problem.Problem: soft/stiff patterns (patterns), the friction ramp (friction) and the vibrating gates (gate)."""
