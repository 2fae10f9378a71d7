"""A switch in place to a pattern with several stable states (issue 34, item 5): which state it
reaches depends on where it came from, so the check is a path, not a state. The reference is an
independent slow path: from the same start, each of the same stiffness steps relaxed by scipy
on the energy (tests/energy_reference.py: L-BFGS then a root of the gradient) from the step
before, the quasi-static limit of damped md continued over those steps.

Targets: the five published multistable patterns (tests/conftest.py, MULTI_EQUILIBRIUM), each
switched in place from C* in 10 linear steps; the end state's floor forces equal the slow
path's to 1e-9 F_i, and the positions to 1e-9 D. Which state the switch reaches (measured,
-m slow runs all five): rows 1521 (O0), 1278 and 1451 (O1) end 0.0044, 0.0089 and 0.0097 F_i from
the target's fresh state (the paper solver's, from the touching lattice), on its other stable
state; rows 3075 (O1) and 1105 (O2) end on the fresh state (3e-14 F_i). The default run takes
the first, which lands on the other state.
"""
from __future__ import annotations

import numpy as np
import pytest

from granforce.dem.composed.scene import composed_from_scene
from granforce.dem.scene import paper_scene
from granforce.design.in_place import switch_in_place
from granforce.genome import parse_genome
from tests.conftest import MULTI_EQUILIBRIUM
from tests.energy_reference import minimise, wall_force

C_STAR = "00100011001010100110001"
STEPS = 10


def _slow_path(scene, k_a, k_b, q):
    for s in range(1, STEPS + 1):
        k = k_b if s == STEPS else k_a + (k_b - k_a) * (s / STEPS)
        q, grad = minimise(q, radius=scene.radius, k=k, law=scene.laws.normal, rule=scene.laws.pair_rule,
                           periodic=False, width=scene.width, height=None, load=scene.load, points=scene.points)
        assert grad < 1e-12 * scene.f_in * 1e3
    return q


@pytest.mark.parametrize("name, row, genome", [
    pytest.param(*m, marks=() if i < 1 else pytest.mark.slow) for i, m in enumerate(MULTI_EQUILIBRIUM)])
def test_a_switch_to_a_multistable_pattern_follows_the_slow_path(name, row, genome):
    scene = composed_from_scene(paper_scene())
    r = switch_in_place(scene, C_STAR, genome, steps=STEPS)
    assert not r.failed
    k_a, k_b = (scene.stiffness(parse_genome(g)) for g in (C_STAR, genome))
    q = _slow_path(scene, k_a, k_b, r.path[0].state.q.copy())
    floor = wall_force(q, scene.radius, k_b, "hertz", "bottom")[scene.bottom] / scene.f_in
    assert np.max(np.abs(r.forces_end - floor)) < 1e-9
    assert np.max(np.abs(r.path[-1].state.q - q)) < 1e-9
    if row == 1521:   # the default case: the path, not the protocol of a fresh assembly, decides
        assert not r.same_state and r.max_difference > 1e-3
