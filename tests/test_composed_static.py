"""The composed scene's static solver (granforce.dem.composed) against what lies outside it:
an independent energy minimiser (tests/energy_reference.py, scipy on the energy), the paper
scene's own solver on the same physics, the vibration scene's solver, force balance and
Hertz's law."""
from __future__ import annotations

import numpy as np
import pytest

from granforce.dem import status as st
from granforce.dem.composed.scene import ComposedScene, composed_from_scene, composed_from_vibration
from granforce.dem.composed.static import static_state
from granforce.dem.geometry.boundary import BOTTOM, Boundary
from granforce.dem.laws import Laws
from granforce.dem.periodic.scene import vib_scene
from granforce.dem.periodic.static import static_state as vib_static_state
from granforce.dem.scene import lattice_scene, paper_scene
from granforce.dem.solve import solve
from granforce.genome import NAMED_GENOMES
from tests.energy_reference import minimise, wall_force

FIXED_BOX = Boundary("walls", "fixed")


def welch_box(law="linear", expansion=None, rows=(3, 4, 3), squeeze=0.01):
    """Welch et al.'s box: the lattice of ``rows`` with its width and height less ``squeeze`` D."""
    base = lattice_scene(rows=rows, load=1.0)
    scene = composed_from_scene(base, laws=Laws(law, "series"), boundary=FIXED_BOX,
                                height=float(base.q0[-1]) - squeeze, width=base.width - squeeze)
    if expansion is not None:
        scene = scene.with_radius(0.5 * (1.0 + np.asarray(expansion)))
    return scene


def _reference(scene, k, start):
    return minimise(start, radius=scene.radius, k=k, law=scene.laws.normal, rule=scene.laws.pair_rule,
                    periodic=scene.periodic, width=scene.width, height=scene.height,
                    load=scene.load if scene.free_top else 0.0, points=scene.points)


@pytest.mark.parametrize("law", ["linear", "harmonic", "hertz"])
def test_fixed_box_state_is_the_energy_minimum(law):
    """Random stiffness and size genes in Welch's box, each law: the state, its floor forces
    and its energy equal scipy's minimum of the energy (from our state's basin, reached from
    the lattice) to 1e-9."""
    rng = np.random.default_rng(7)
    for _ in range(3):
        k = rng.uniform(0.5, 10.0, 10)
        scene = welch_box(law, rng.uniform(0.0, 0.04, 10))
        state = static_state(scene, k)
        assert state.converged and state.status == st.CONVERGED, state.reason
        q_ref, grad = _reference(scene, k, scene.q0)
        assert grad < 1e-11
        assert np.max(np.abs(state.q - q_ref)) < 1e-9
        floor_ref = wall_force(q_ref, scene.radius, k, law, "bottom")
        assert np.max(np.abs(state.wall_forces(BOTTOM) - floor_ref)) < 1e-9


def test_fixed_box_forces_balance_the_walls():
    """In a fixed box the walls' forces balance: bottom = top, left = right (no load)."""
    rng = np.random.default_rng(3)
    scene = welch_box("linear", rng.uniform(0.0, 0.04, 10))
    state = static_state(scene, rng.uniform(0.5, 10.0, 10))
    left, right, bottom, top = (state.wall_forces(w).sum() for w in range(4))
    assert bottom > 0 and left > 0
    assert abs(bottom - top) < 1e-12 * bottom and abs(left - right) < 1e-12 * left


def test_periodic_polydisperse_harmonic_box_against_the_energy():
    """Periodic x, fixed top, harmonic law, unequal disks: scipy's minimum to 1e-9 (the x
    translation is pinned by re-centring, so positions compare after removing the mean x)."""
    rng = np.random.default_rng(11)
    base = lattice_scene(rows=(4, 4, 4, 4), load=1.0)
    scene = ComposedScene(radius=0.5 * (1.0 + rng.uniform(0.0, 0.05, 16)), positions=base.q0[:32],
                          active=np.ones(16, dtype=bool), boundary=Boundary("periodic", "fixed"),
                          laws=Laws("harmonic", "series"), width=4.0, height=float(base.q0[-1]) - 0.02)
    k = rng.uniform(1.0, 5.0, 16)
    state = static_state(scene, k)
    assert state.converged, state.reason
    q_ref, grad = _reference(scene, k, state.q + 1e-4 * rng.standard_normal(32))
    shift = np.mean(state.q[0::2] - q_ref[0::2])
    q_ref[0::2] += shift
    assert np.max(np.abs(state.q - q_ref)) < 1e-9


def test_paper_lattice_by_the_composed_route_is_the_paper_solver():
    """The paper's scene (hertz, walls, free top) solved by the composed solver gives the paper
    solver's floor forces to 1e-9 F_i on the named packings."""
    scene = paper_scene()
    composed = composed_from_scene(scene)
    for name in ("C*", "C1*", "C2*"):
        genome = NAMED_GENOMES[name]
        paper = solve(scene, genome)
        state = static_state(composed, composed.stiffness(np.array([int(c) for c in genome])))
        assert state.converged, state.reason
        ours = state.wall_forces(BOTTOM)[scene.bottom] / scene.f_in
        assert np.max(np.abs(ours - paper.forces[0])) < 1e-9, name


def test_vibration_static_state_by_the_composed_route():
    """The vibration scene's static state (its own FIRE and Newton) against the same box
    built as a composed scene (periodic x, fixed top, harmonic, equal_same) to 1e-9."""
    vib = vib_scene(pair_stiffness="equal_same")
    rng = np.random.default_rng(5)
    tenths = rng.integers(10, 101, vib.n)
    theirs = vib_static_state(vib, tenths)
    assert theirs.converged
    state = static_state(composed_from_vibration(vib), tenths / 10.0, key=tenths.astype(float))
    assert state.converged, state.reason
    dx = state.q[0::2] - theirs.q[0::2]
    dx -= np.rint(dx / vib.lx) * vib.lx
    assert np.max(np.abs(dx - dx.mean())) < 1e-9
    assert np.max(np.abs(state.q[1::2] - theirs.q[1::2])) < 1e-9


def test_one_disk_under_a_free_top_obeys_hertz():
    """One disk between the floor and a loaded free top: each wall carries the load, and the
    overlap at each is (F / (k sqrt R))^(2/3) (Hertz's law at a wall)."""
    load, k = 0.02, 3.0
    scene = ComposedScene(radius=np.array([0.5]), positions=np.array([0.5, 0.5]), active=np.array([True]),
                          boundary=Boundary("walls", "free"), laws=Laws("hertz", "series"), width=1.0,
                          top_start=1.0, load=load)
    state = static_state(scene, np.array([k]))
    assert state.converged
    assert abs(state.wall_forces(BOTTOM)[0] - load) < 1e-13
    d = (load / (k * np.sqrt(0.5))) ** (2.0 / 3.0)
    assert abs((0.5 - state.q[1]) - d) < 1e-12
    assert abs(state.q[2] - (state.q[1] + 0.5 - d)) < 1e-12


def test_a_rattler_is_reported_not_called_a_saddle():
    """A small disk loose in the middle of the box carries no force: reported as a rattler,
    and the state is stable."""
    scene = welch_box("linear")
    radius = scene.radius.copy()
    radius[4] = 0.3      # the second row's middle disk, too small to touch its neighbours
    state = static_state(scene.with_radius(radius), np.full(10, 5.0))
    assert state.converged, state.reason
    assert state.rattlers[4] and state.rattlers.sum() == 1


def test_a_symmetric_column_under_load_is_a_saddle():
    """Two equal disks stacked exactly on top of each other between side walls far apart, under
    a free top: the column is an equilibrium, but it buckles (a compressed pair softens
    sideways), so it is a saddle, not a result."""
    scene = ComposedScene(radius=np.array([0.5, 0.5]), positions=np.array([2.0, 0.5, 2.0, 1.5]),
                          active=np.array([True, True]), boundary=Boundary("walls", "free"),
                          laws=Laws("linear", "series"), width=4.0, top_start=2.0, load=0.05)
    state = static_state(scene, np.array([1.0, 1.0]))
    assert state.status == st.SADDLE, state.reason
