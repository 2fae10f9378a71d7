"""The commands' work on friction scenes, where a state is its path's: each pattern relaxed along
the scene's ramp from the touching lattice (states), every pattern of them (enumeration), and the
plan between two of them (switch)."""
