"""Design on friction scenes, where a state is its path's: every pattern relaxed along its own
path and the best of them (enumeration), and the greedy design ranked by the sticking tangent
(gradient)."""
