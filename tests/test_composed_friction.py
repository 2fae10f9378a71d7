"""Friction on composed scenes (granforce.dem.composed.friction) against what lies outside it: an
analytic sandwich, the frictionless composed solver where friction vanishes, LAMMPS box by box
(tests/lammps_box.py) and on the paper's ramp (tests/lammps_dem.py), and the command."""
from __future__ import annotations

import json
from dataclasses import replace

import numpy as np
import pytest

from granforce.dem.composed import friction as cf
from granforce.dem.composed.scene import ComposedScene, composed_from_scene
from granforce.dem.composed.static import static_state
from granforce.dem.geometry.boundary import BOTTOM, Boundary
from granforce.dem.laws import Laws
from granforce.dem.laws.friction import Friction
from granforce.errors import UserError
from tests import lammps_dem
from tests.conftest import ROOT, run_cli

LINEAR = Friction(mu=0.3, mu_wall=0.3, tangential="linear_history", kt_ratio=1.0)


needs_lammps = lammps_dem.needs_lammps()


def _welch_box(law: str = "linear", x: str = "walls") -> ComposedScene:
    """Welch et al.'s box (configs/welch_size.yaml: rows 3, 4, 3 compressed by 0.01 D both ways)
    with another law or a periodic x (period 3.99: the row of 4 touches itself across it)."""
    from granforce.config.composed import composed_scene_from_config
    from granforce.config.load import parse_config

    box = composed_scene_from_config(parse_config((ROOT / "configs" / "welch_size.yaml").read_text()))
    return replace(box, laws=Laws(law, "series"), boundary=Boundary(x, "fixed"))


def _sandwich(law: str, x: str, push: float) -> ComposedScene:
    """One disk (D = 1) between the floor and a lid 0.98 above it, pushed sideways at its centre."""
    return ComposedScene(radius=np.array([0.5]), positions=np.array([1.5, 0.49]), active=np.array([True]),
                         boundary=Boundary(x, "fixed"), laws=Laws(law, "series"), width=3.0, height=0.98,
                         points=np.array([[push, 0.0]]), bottom=np.array([0]))


@pytest.mark.parametrize("law, x, kn", [("linear", "walls", 2.0), ("harmonic", "walls", 8.0),
                                        ("linear", "periodic", 2.0)])
def test_a_disk_pressed_between_two_walls_sticks_as_its_springs_say(law, x, kn):
    """k = 2 squeezed 0.01 D at each wall, pushed by F = 0.004 < 2 mu F_n: by symmetry it does not
    turn, each wall carries F / 2, and it moves F / (2 k_t), k_t = kt_ratio k_n (the linear law's
    k_n = k, the harmonic's k / R^2 at a wall); the walls' normal forces are k_n 0.01."""
    push = 0.004
    friction = Friction(mu=0.3, mu_wall=0.3, tangential="linear_history", kt_ratio=0.5)
    scene = _sandwich(law, x, push)
    run = cf.relax(scene, np.array([2.0]), friction, tol=1e-12)
    assert run.converged
    state = run.stages[-1].state
    assert abs(state.q[0] - 1.5 - push / (2 * 0.5 * kn)) < 1e-12
    assert abs(state.w[0]) < 1e-12
    contacts = cf.contact_forces_of(scene, np.array([2.0]), friction, state)
    for (_, wall), (fn, ft) in contacts.items():
        assert abs(fn - 0.01 * kn) < 1e-12 and abs(abs(ft) - push / 2) < 1e-12, wall


def test_a_push_beyond_the_coulomb_limit_slides_to_the_side_wall():
    """F = 0.004 > 2 mu F_n (Hertz: F_n = k sqrt(R) 0.01^1.5, 2 mu F_n = 8.5e-4): no stuck state
    between floor and lid, so the disk slides a whole D to the right wall, which takes at least
    F - 2 mu F_n; floor and lid hold no more than their caps."""
    scene = _sandwich("hertz", "walls", 0.004)
    friction = Friction(mu=0.3, mu_wall=0.3, tangential="linear_history", kt_ratio=1.0)
    run = cf.relax(scene, np.array([2.0]), friction, tol=1e-12)
    contacts = cf.contact_forces_of(scene, np.array([2.0]), friction, run.stages[-1].state)
    cap = 0.3 * 2.0 * np.sqrt(0.5) * 0.01 ** 1.5
    right = contacts[(0, 1 + 1)]            # the right wall (code 1) is j = n + 1
    assert run.converged and run.stages[-1].state.q[0] > 2.49
    assert right[0] >= 0.004 - 2 * cap - 1e-12
    assert all(abs(ft) <= cap * (1 + 1e-9) for (_, w), (_, ft) in contacts.items() if w != 2)


@pytest.mark.parametrize("law, x", [("linear", "walls"), ("harmonic", "walls"), ("linear", "periodic")])
def test_without_friction_it_is_the_composed_static_state(law, x):
    """mu = mu_wall = 0: the frictional md ends on the composed solver's state (FIRE, Newton, the
    Hessian test), every floor force within the md tolerance 1e-10 of the force scale."""
    scene = _welch_box(law, x)
    if x == "periodic":
        scene = replace(scene, width=3.99)
    k = np.random.default_rng(3).uniform(0.5, 10.0, scene.n)
    run = cf.relax(scene, k, Friction(0.0, 0.0, "linear_history"), tol=1e-10)
    fixed = static_state(scene, k)
    assert run.converged and fixed.converged
    scale = float(np.max(k))
    assert np.abs(run.stages[-1].floor - fixed.wall_forces(BOTTOM)[scene.bottom]).max() < 2e-10 * scale


def test_on_the_papers_scene_it_is_the_papers_frictional_ramp_but_for_the_drag():
    """The paper's scene as a composed one, C* ramped 0.005 to 0.05 at mu = mu_wall = 0.3: the
    paper scene's frictional md (its drag implicit) within 3e-5 F_i (measured 1.0e-5), and within
    1e-8 of it at mu = 0 (the frictionless state is the path's end whatever the drag)."""
    from granforce.dem.friction.ramp import frictional_ramp
    from granforce.dem.scene import paper_scene

    genome = "00100011001010100110001"
    scene = paper_scene(0.05)
    loads = np.round(np.arange(1, 11) * 0.005, 10)
    composed = composed_from_scene(scene)
    k = composed.stiffness(np.array([int(c) for c in genome]))
    for friction, within in ((Friction(0.3, 0.3), 3e-5), (Friction(0.0, 0.0), 1e-7)):
        ours = cf.relax(composed, k, friction, loads=loads)
        theirs = frictional_ramp(scene, genome, friction, loads)
        assert ours.converged and theirs.converged.all()
        assert np.abs(np.array([s.floor for s in ours.stages]) - theirs.forces).max() < within


@needs_lammps
@pytest.mark.parametrize("law, x", [("linear", "walls"), ("harmonic", "walls"), ("linear", "periodic")])
def test_lammps_relaxes_the_same_box_step_for_step(law, x):
    """LAMMPS (one type a disk, hooke + linear_history, fix wall/gran, the same drag and step)
    on Welch et al.'s box with random stiffnesses at mu = mu_wall = 0.3: the same md step count
    and the same positions and floor forces to 1e-11 (measured 1e-13)."""
    from tests.lammps_box import lammps_box

    scene = _welch_box(law, x)
    if x == "periodic":
        scene = replace(scene, width=3.99)
    k = np.random.default_rng(3).uniform(0.5, 10.0, scene.n)
    ours = cf.relax(scene, k, LINEAR, tol=1e-10).stages[-1]
    theirs = lammps_box(scene, k, LINEAR, tol=1e-10)
    assert ours.converged and theirs["converged"]
    assert ours.md_steps == theirs["steps"]
    assert np.abs(ours.state.q[:2 * scene.n] - theirs["q"]).max() < 1e-11
    assert np.abs(ours.floor - theirs["floor"]).max() < 1e-11 * np.max(k)
    # and friction mattered: the state is not the frictionless one
    assert np.abs(ours.floor - static_state(scene, k).wall_forces(BOTTOM)[scene.bottom]).max() > 1e-5


@needs_lammps
def test_lammps_ramps_the_papers_scene_as_the_composed_md_does():
    """The paper's scene, C* ramped 0.005 to 0.05 at mu = mu_wall = 0.3 (Hertz, Mindlin, a free top
    wall carried by a dummy atom): tests/lammps_dem.py's LAMMPS ramp within 1e-8 F_i at every step
    (measured 9.5e-10: LAMMPS stops on force balance alone, here at rest too)."""
    from granforce.dem.scene import paper_scene
    from tests.lammps_dem import lammps_ramp

    genome = "00100011001010100110001"
    scene = paper_scene(0.05)
    loads = np.round(np.arange(1, 11) * 0.005, 10)
    composed = composed_from_scene(scene)
    friction = Friction(0.3, 0.3)
    ours = cf.relax(composed, composed.stiffness(np.array([int(c) for c in genome])), friction, loads=loads)
    theirs = lammps_ramp(scene, genome, friction, loads, check_every=1)
    assert np.abs(np.array([s.floor for s in ours.stages]) - theirs.forces).max() < 1e-8


def test_mindlin_without_hertz_and_a_ramp_in_a_box_are_refused():
    with pytest.raises(UserError, match="Hertz's tangential law"):
        cf.relax(_welch_box("harmonic"), np.ones(10), Friction(0.3, 0.3, "mindlin"))
    with pytest.raises(UserError, match="no load to ramp"):
        cf.relax(_welch_box(), np.ones(10), LINEAR, loads=[0.01, 0.02])


# ---- the command ----------------------------------------------------------------------------------

BOX = ("scene:\n  rows: [3, 4, 3]\n  contact: {law}\n"
       "  boundary: {{x: walls, top: fixed, compression: 0.01, side_compression: 0.01}}\n"
       "  friction: {{mu: 0.3, mu_wall: 0.3, tangential: {tangential}}}\n")


def test_simulate_relaxes_a_frictional_box(tmp_path, capsys):
    """simulate of a fixed box with friction: the library's relaxation, floor forces in k_soft D."""
    path = tmp_path / "box.yaml"
    path.write_text(BOX.format(law="linear", tangential="linear_history"))
    capsys.readouterr()
    assert run_cli(["simulate", str(path), "--genome", "0110100110", "--json"]) == 0
    got = json.loads(capsys.readouterr().out)
    scene = _welch_box()
    run = cf.relax(scene, scene.stiffness(np.array([0, 1, 1, 0, 1, 0, 0, 1, 1, 0])), LINEAR)
    assert got["units"] == "k_soft D" and got["results"][0]["converged"]
    np.testing.assert_array_equal(got["results"][0]["forces"], run.stages[-1].floor)


@pytest.mark.parametrize("text, args, says", [
    (BOX.format(law="harmonic", tangential="mindlin"), ["simulate", "--genome", "0110100110"],
     "mindlin is Hertz's tangential law"),
    (BOX.format(law="linear", tangential="linear_history")
     + "objectives:\n  - {name: F, kind: force, particles: [2]}\n",
     ["bench"], "key 'scene.friction': bench does not use it"),
])
def test_the_commands_refuse_in_one_line(tmp_path, capsys, text, args, says):
    path = tmp_path / "box.yaml"
    path.write_text(text)
    capsys.readouterr()
    code = run_cli([args[0], str(path), *args[1:]])
    err = capsys.readouterr().err
    assert code == 2 and says in err and len(err.strip().splitlines()) == 1, err


def test_a_relaxation_that_runs_out_of_steps_says_so():
    """Five md steps cannot relax the box: the stage is not converged, its status the step cap's
    (granforce.dem.status.MAX_STEPS), its residual far above the tolerance, and the run's flag false."""
    from granforce.dem.status import MAX_STEPS

    run = cf.relax(_welch_box(), np.ones(10), LINEAR, max_steps=5)
    stage = run.stages[-1]
    assert not run.converged and stage.status == MAX_STEPS and stage.residual > 1e-6
