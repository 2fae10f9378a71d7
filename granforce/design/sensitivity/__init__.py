"""dO/dk of a pattern's objective on a composed scene (docs/scenes.md): frictionless by the
adjoint of its equilibrium (composed), frictional through its sticking tangent (composed_friction)."""
