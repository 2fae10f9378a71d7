"""The one physics core (docs/solver.md, "One core"): a scene names its laws and boundary, the
core picks the kernels for them once, and a solver refuses a scene that is not its own."""
from __future__ import annotations

import pytest

import granforce
from granforce.dem.geometry.boundary import Boundary
from granforce.dem.core import SPECIALISATIONS, kernel_module_name, kernels
from granforce.dem.laws.friction import Friction
from granforce.dem.laws import Laws
from granforce.dem.friction.ramp import frictional_ramp
from granforce.vibration import static_state, vib_scene


def test_each_scene_names_its_laws_and_boundary():
    force, vib = granforce.paper_scene(), vib_scene()
    assert (force.laws, force.boundary) == (Laws("hertz", "series"), Boundary("walls", "free"))
    assert (vib.laws, vib.boundary) == (Laws("harmonic", "equal_same"), Boundary("periodic", "fixed"))
    assert vib_scene(pair_stiffness="series").laws.pair_rule == "series"


def test_the_laws_pick_the_kernels():
    force = granforce.paper_scene()
    assert kernels(force).__name__ == "granforce.dem.forces"
    # a zero mu is still the history spring's law: the frictional kernels, not the frictionless
    assert kernels(force, Friction(mu=0.0, mu_wall=0.0)).__name__ == "granforce.dem.friction.md"
    assert kernels(vib_scene()).__name__ == "granforce.dem.periodic.kernels"
    assert all(kernel_module_name(Laws(n, rules[0], Friction() if f else None), Boundary(x, t)) == m
               for n, rules, f, x, t, m, _ in SPECIALISATIONS)


@pytest.mark.parametrize("laws,boundary", [
    (Laws("harmonic"), Boundary("walls", "free")),
    (Laws("hertz", "equal_same"), Boundary("walls", "free")),
    (Laws("hertz"), Boundary("periodic", "fixed")),
    (Laws("linear"), Boundary("walls", "fixed")),
])
def test_every_other_frictionless_combination_is_the_composed_kernels(laws, boundary):
    assert kernel_module_name(laws, boundary) == "granforce.dem.composed.kernels"


@pytest.mark.parametrize("laws,boundary", [
    (Laws("harmonic", tangential=Friction()), Boundary("periodic", "fixed")),
    (Laws("hertz", tangential=Friction()), Boundary("walls", "fixed")),
    (Laws("linear", tangential=Friction()), Boundary("walls", "free")),
])
def test_a_combination_without_kernels_is_refused_with_the_ones_there_are(laws, boundary):
    with pytest.raises(ValueError, match="no kernels for .* the core has hertz"):
        kernel_module_name(laws, boundary)


def test_bad_names_are_refused():
    with pytest.raises(ValueError, match="normal law 'plastic'"):
        Laws("plastic")
    with pytest.raises(ValueError, match="boundary x 'open'"):
        Boundary("open")


def test_a_solver_refuses_another_scene():
    with pytest.raises(ValueError, match="runs granforce.dem.periodic.kernels; .* need granforce.dem.forces"):
        static_state(granforce.paper_scene(), None)
    with pytest.raises(ValueError, match="no kernels for harmonic contacts .*, with friction"):
        frictional_ramp(vib_scene(), "0" * 30, Friction(), [0.01])
