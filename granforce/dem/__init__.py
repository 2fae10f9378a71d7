"""The physics core: disks, boundaries and loads (scenes), contact laws, kernels and the
solvers on them, for the force scene (Hertz, between walls, a free top), its frictional
variant and the vibration scene (harmonic, periodic x, a fixed top); docs/solver.md, "One core".

Nothing in this package knows about YAML, pydantic, typer, rich or h5py.
"""
