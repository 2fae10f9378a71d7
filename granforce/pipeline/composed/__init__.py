"""The commands' work on composed scenes (docs/scenes.md): simulate's load cases and sweeps
(cases), frictional relaxations (friction), heat and switch plans (thermal) and exports (export)."""
