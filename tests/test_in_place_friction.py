"""Switching in place with friction (granforce.design.in_place_friction) against what lies outside
it: the frictionless paper solver where friction vanishes, LAMMPS switching the same pattern by
re-issuing its pair coefficients (tests/lammps_in_place.py), and the issue's own LAMMPS numbers.

Measured (2026-12-26, paper's scene, mu = 0.3, mu_wall = 0, load 0.05 after a ramp from 0.005 in
10 steps, 10 stiffness steps; benchmarks/in_place_lammps.py gives every ordered Fig. 4 pair).
LAMMPS's step is ramped as the Instron stage ramps its load: the changing types' coefficients
re-issued every 10 md steps, linearly over 1,000 md steps, then relaxed to 1e-8 F_i
(tests/lammps_in_place.py; every 5 or every md step moves the ends by 2.5e-7 and 8.8e-8 F_i).
* granforce's md step ramped the same way (``step_solver="md", stiffness_ramp_every=10``) is
  LAMMPS's switch to 2.5e-6 F_i at every step of every pair (1.1e-6 at the end). The lever arms
  are LAMMPS's in both (docs/solver.md, "Friction": slip at the full radii, torque at R - d/2),
  so no convention is left between them; tests/test_friction_lammps.py's docstring still names
  the old one.
* granforce's default, the return map a step (a step that changes the contact network in parts
  doubled until two ends agree to 1e-4 F_i, _refined), is within the issue's 3e-3 of LAMMPS on all six pairs
  (5.8e-5 to 2.0e-3: C* to Random 1 1.8e-4, C* to Random 2 1.3e-3, Random 1 to C* 4.6e-4, Random 1
  to Random 2 5.8e-5, Random 2 to C* 2.0e-3, Random 2 to Random 1 1.4e-3), and within 6.4e-5 of
  160 one-part steps (the path's own limit). One part a step, as before, was 3.4e-3 off on
  Random 2 to C* (1.4e-3 from that limit): with contacts sliding the end moves with the parts.
  What is left is LAMMPS's rate: md ramped over 1,000, 4,000, 16,000 md steps ended 3.4e-3,
  2.6e-3, 1.8e-3 from the one-part return map, and the return map at 50 steps and md over 16,000
  met to 3.9e-4.
* the jump (LAMMPS's ``every=0`` and granforce's default md step: the new moduli at once, 1,000 md
  steps, relaxed): the two agree to 2.2e-5 F_i, and the return map is 3e-4 to 4.4e-3 from them
  (Random 2 to Random 1 4.4e-3, Random 2 to C* 3.0e-3); the ramp moves LAMMPS's ends by 2.2e-4 to
  3.0e-3, most on Random 2 to Random 1, where the ringing after the jump was the gap.
* in place against fresh, in LAMMPS: 0.012-0.051 F_i over the six pairs (C* to Random 2: O0 0.2302
  in place, 0.2489 fresh, the issue's 0.230 and 0.249).
"""
from __future__ import annotations

import functools

import numpy as np
import pytest

from granforce.dem.laws.friction import Friction
from granforce.dem.scene import paper_scene
from granforce.design.in_place_friction import default_loads, switch_in_place_frictional
from granforce.errors import UserError
from granforce.genome import parse_genome
from tests import lammps_dem
from tests.conftest import fig4_packings

LOAD = 0.05
STEPS = 10
LAMMPS_MU = Friction(mu=0.3, mu_wall=0.0)   # a redefined fix wall/gran forgets its springs
EVERY = 10   # the ramped step's sub-increments: LAMMPS's coefficients re-issued every 10 md steps


FIG4 = fig4_packings()


needs_lammps = lammps_dem.needs_lammps()


@functools.lru_cache(maxsize=None)
def _ours(a: str, b: str, step_solver: str = "quasistatic", steps: int = STEPS, friction: Friction = LAMMPS_MU,
          load: float = LOAD, every: int = 0):
    return switch_in_place_frictional(paper_scene(load), friction, FIG4.get(a, a), FIG4.get(b, b), load, steps,
                                      step_solver=step_solver, stiffness_ramp_every=every)


@functools.lru_cache(maxsize=None)
def _lammps(a: str, b: str, every: int = EVERY):
    """LAMMPS's switch, each step ramped in sub-increments of ``every`` md steps (0: the jump)."""
    from tests.lammps_in_place import lammps_switch

    return lammps_switch(paper_scene(LOAD), LAMMPS_MU, FIG4[a], FIG4[b], default_loads(LOAD), STEPS,
                         fresh=every == EVERY, every=every)


def _path(r) -> np.ndarray:
    return np.array([p.forces for p in r.path])


# ---- refusals ---------------------------------------------------------------------------------------

@pytest.mark.parametrize("target, steps, words", [("C*", 10, "switching in place needs a target that differs"),
                                                  ("Random 2", 0, "at least one step")])
def test_refuses_a_switch_it_cannot_make_in_one_line(target, steps, words):
    with pytest.raises(UserError) as e:
        switch_in_place_frictional(paper_scene(LOAD), LAMMPS_MU, FIG4["C*"], FIG4[target], LOAD, steps)
    assert words in str(e.value) and "\n" not in str(e.value)


@pytest.mark.parametrize("every", [-1, 2.5, True])
def test_refuses_a_stiffness_ramp_it_cannot_take_in_one_line(every):
    with pytest.raises(UserError) as e:
        switch_in_place_frictional(paper_scene(LOAD), LAMMPS_MU, FIG4["C*"], FIG4["Random 2"], LOAD, 2,
                                   step_solver="md", stiffness_ramp_every=every)
    assert "stiffness_ramp_every" in str(e.value) and "\n" not in str(e.value)


def test_refuses_a_ramp_that_does_not_end_at_the_load():
    with pytest.raises(UserError, match="must end at the load"):
        switch_in_place_frictional(paper_scene(LOAD), LAMMPS_MU, FIG4["C*"], FIG4["Random 2"], LOAD, 2,
                                   loads=[0.01, 0.02])


# ---- the ramp it starts from is the Instron ramp -------------------------------------------------------

@pytest.mark.parametrize("solver", ["md", "quasistatic"])
def test_start_and_fresh_states_are_frictional_ramps(solver):
    """A's state and B's fresh one come from this module's own run of the ramp (it keeps the
    springs); they are frictional_ramp's, bit for bit."""
    from granforce.dem.friction.ramp import frictional_ramp

    scene, loads = paper_scene(LOAD), default_loads(LOAD)
    np.testing.assert_array_equal(loads, np.round(np.arange(1, 11) * 0.005, 10))   # configs/friction_ramp.yaml's
    r = switch_in_place_frictional(scene, LAMMPS_MU, FIG4["C*"], FIG4["Random 2"], LOAD, 1, ramp_solver=solver)
    for genome, forces in ((FIG4["C*"], r.path[0].forces), (FIG4["Random 2"], r.forces_fresh)):
        ramp = frictional_ramp(scene, genome, LAMMPS_MU, loads, solver=solver)
        assert ramp.converged.all()
        np.testing.assert_array_equal(forces, ramp.forces[-1])


# ---- friction to zero: the frictionless paper solver ---------------------------------------------------

def _frictionless(target: str, load: float):
    import granforce

    b = parse_genome(FIG4[target])
    fresh = granforce.solve(paper_scene(load), b[None, :])
    assert fresh.converged[0] and fresh.stable[0] and not fresh.multistable[0]
    return fresh


@pytest.mark.parametrize("start, target, load", [("C*", "Random 2", LOAD), ("Random 2", "C*", LOAD),
                                                 ("Random 1", "C*", 0.01)])
def test_without_friction_the_end_is_the_targets_one_stable_state(start, target, load):
    """mu = mu_wall = 0 through the frictional solvers: the end of the switch is the one stable
    state the paper's solver finds for B from the touching lattice, every contact force within
    1e-8 F_i (the return map's residual is 1e-8 F_i; measured 4e-9); B's fresh md ramp is the same
    state (same_state, 1e-6)."""
    from granforce.dem.geometry.network import contact_list
    from granforce.design.in_place_friction import contact_forces

    fresh = _frictionless(target, load)
    scene = paper_scene(load)
    b = parse_genome(FIG4[target])
    theirs, _ = contact_list(scene, b[None, :], fresh.q[0])
    theirs = {(int(i), int(j) if j >= 0 else scene.n - 1 - int(j)): f for i, j, f in
              zip(theirs.i, theirs.j, theirs.force)}
    r = _ours(start, target, friction=Friction(mu=0.0, mu_wall=0.0), load=load)
    assert not r.md_steps and not r.failed and r.same_state
    k = scene.stiffness(b).astype(float)
    ours = {c: fn / r.force_unit for c, (fn, ft) in contact_forces(scene, k, r.friction, r.path[-1].state).items()}
    assert all(ft == 0.0 for _, ft in contact_forces(scene, k, r.friction, r.path[-1].state).values())
    assert max(abs(ours.get(c, 0.0) - theirs.get(c, 0.0)) for c in ours.keys() | theirs.keys()) < 1e-8
    assert np.abs(r.forces_end - fresh.forces[0]).max() < 1e-8
    assert np.abs(r.forces_fresh - fresh.forces[0]).max() < 1e-6


@pytest.mark.parametrize("start, target", [("C*", "Random 2"), ("Random 2", "C*")])
def test_as_friction_vanishes_the_end_tends_to_the_frictionless_state(start, target):
    """At the paper's load, far from any instability, the end state moves off the frictionless
    one linearly in mu: within 3 mu F_i at mu = 1e-3 and 1e-4 (measured 0.8-1.7 mu)."""
    fresh = _frictionless(target, 0.01)
    for mu in (1e-3, 1e-4):
        r = _ours(start, target, friction=Friction(mu=mu, mu_wall=mu), load=0.01)
        assert not r.failed
        gap = np.abs(r.forces_end - fresh.forces[0]).max()
        assert 0.1 * mu < gap < 3 * mu, (mu, gap)


def test_the_quasistatic_and_the_md_steps_meet_as_the_steps_shrink():
    """The two step protocols differ by md's ringing after a jump in stiffness, which halves as
    the steps double (Random 2 to Random 1 at mu = 0.3: 4.4e-3, 2.3e-3 F_i at 10 and 20 steps)."""
    gaps = [np.abs(_ours("Random 2", "Random 1", "quasistatic", s).forces_end
                   - _ours("Random 2", "Random 1", "md", s).forces_end).max() for s in (10, 20)]
    assert 3e-3 < gaps[0] < 6e-3 and 0.4 < gaps[1] / gaps[0] < 0.6, gaps


def test_the_md_step_jumps_unless_told_to_ramp():
    """``stiffness_ramp_every=0`` is the md step as it was (bit for bit); a ramped step is another
    path to a nearby end (C* to Random 2: 6.9e-4 F_i apart in LAMMPS, the same in granforce)."""
    plain = switch_in_place_frictional(paper_scene(LOAD), LAMMPS_MU, FIG4["C*"], FIG4["Random 2"], LOAD, STEPS,
                                       step_solver="md", fresh=False)
    jump, ramped = _ours("C*", "Random 2", "md"), _ours("C*", "Random 2", "md", every=EVERY)
    np.testing.assert_array_equal(_path(plain), _path(jump))
    assert all(p.md_steps > 1000 for p in ramped.path[1:])
    assert 1e-4 < np.abs(ramped.forces_end - jump.forces_end).max() < 2e-3


def test_the_quasistatic_step_is_nearer_the_ramped_md_step_than_the_jump():
    """Random 2 to Random 1, where the jump rings most: the return map is 1.4e-3 F_i from md
    ramped over the step (4.4e-3 from md jumping)."""
    qs = _ours("Random 2", "Random 1")
    ramped = np.abs(qs.forces_end - _ours("Random 2", "Random 1", "md", every=EVERY).forces_end).max()
    jump = np.abs(qs.forces_end - _ours("Random 2", "Random 1", "md").forces_end).max()
    assert ramped < 3e-3 and ramped < 0.5 * jump, (ramped, jump)


# ---- LAMMPS -------------------------------------------------------------------------------------------

def _against_lammps(a: str, b: str):
    """granforce's return map and its md step ramped as LAMMPS's, against LAMMPS ramped."""
    ours, md, theirs = _ours(a, b), _ours(a, b, "md", every=EVERY), _lammps(a, b)
    assert theirs["converged"].all() and theirs["fresh_converged"]
    assert not ours.failed and not md.failed
    # LAMMPS probes no saddle: neither may granforce have nudged one
    assert not any(p.buckled for p in ours.path + md.path)
    # the same protocol (md every step, ramped alike): the same path, every step (2.5e-6 measured)
    assert np.abs(_path(md) - theirs["forces"]).max() < 1e-5
    assert np.abs(ours.forces_fresh - theirs["forces_fresh"]).max() < 1e-4
    return ours, md, theirs


@needs_lammps
def test_c_star_to_random_2_in_place_as_lammps_measures_it():
    """The issue's pair: granforce's in-place end within 3e-3 F_i of LAMMPS's, each step ramped
    (measured 1.3e-3; md ramped 7.7e-7), LAMMPS's O0 the issue's 0.230 in place and 0.249 fresh,
    and in place told from fresh by more than the tolerance on both sides."""
    ours, md, theirs = _against_lammps("C*", "Random 2")
    assert np.abs(ours.forces_end - theirs["forces"][-1]).max() < 3e-3
    assert abs(theirs["forces"][-1, 2] - 0.230) < 1e-3 and abs(theirs["forces_fresh"][2] - 0.249) < 1e-3
    assert np.abs(theirs["forces"][-1] - theirs["forces_fresh"]).max() > 3e-3
    assert np.abs(ours.forces_end - ours.forces_fresh).max() > 3e-3
    assert not ours.same_state and ours.max_difference > 3e-3


OTHER_PAIRS = [("C*", "Random 1"), ("Random 1", "C*"), ("Random 1", "Random 2"), ("Random 2", "C*"),
               ("Random 2", "Random 1")]


@needs_lammps
@pytest.mark.slow   # C* to Random 2 runs by default (above); the other five pairs under -m slow
@pytest.mark.parametrize("a, b", OTHER_PAIRS)
def test_fig4_pair_in_place_as_lammps_switches_it(a, b):
    """md ramped: LAMMPS's path to 1e-5 (measured 2.5e-6 at worst). The return map: within the
    issue's 3e-3 of LAMMPS ramped (C* to Random 1 1.8e-4, Random 1 to C* 4.6e-4, Random 1 to
    Random 2 5.8e-5, Random 2 to C* 2.0e-3, Random 2 to Random 1 1.4e-3)."""
    ours, md, theirs = _against_lammps(a, b)
    assert np.abs(ours.forces_end - theirs["forces"][-1]).max() < 3e-3
    assert np.abs(theirs["forces"][-1] - theirs["forces_fresh"]).max() > 5e-3


@pytest.mark.parametrize("a, b", [("Random 2", "C*"), ("C*", "Random 2")])
def test_a_step_that_changes_the_network_follows_the_path_s_own_limit(a, b, monkeypatch):
    """Ten steps, each in the parts _refined takes where the contact network changes, end within
    2e-4 F_i of 160 one-part steps (an independent, finer walk of the same linear path; measured
    6.4e-5 and 9e-6), where ten one-part steps are more than 1e-3 off (1.4e-3 and 1.6e-3)."""
    import granforce.design.in_place_friction as ipf

    def walk(steps):   # not _ours, which is cached
        return switch_in_place_frictional(paper_scene(LOAD), LAMMPS_MU, FIG4[a], FIG4[b], LOAD, steps, fresh=False)

    refined = walk(STEPS)
    monkeypatch.setattr(ipf, "MAX_PARTS", 1)
    one_part, fine = walk(STEPS), walk(160)
    assert np.abs(refined.forces_end - fine.forces_end).max() < 2e-4
    assert np.abs(one_part.forces_end - fine.forces_end).max() > 1e-3


@needs_lammps
@pytest.mark.slow
def test_the_jump_protocol_as_lammps_runs_it():
    """The old protocol, kept (``every=0``; granforce's default md step): LAMMPS's path to 1e-4
    (2.2e-5 measured), and 3.0e-3 F_i from the ramped protocol's end in LAMMPS on Random 2 to
    Random 1, where the return map was 4.4e-3 off the jump and is 1.4e-3 off the ramp."""
    md, jump, ramped = _ours("Random 2", "Random 1", "md"), _lammps("Random 2", "Random 1", 0), \
        _lammps("Random 2", "Random 1")
    assert jump["converged"].all()
    assert np.abs(_path(md) - jump["forces"]).max() < 1e-4
    assert 1e-3 < np.abs(jump["forces"][-1] - ramped["forces"][-1]).max() < 5e-3


# ---- the command: switch --in-place on a friction scene, and its cycles ------------------------

def _switch_cli(tmp_path, capsys, mu: float, *extra, tol: float = 1e-8) -> tuple:
    from tests.conftest import run_cli

    path = tmp_path / f"friction_{mu}.yaml"
    path.write_text("scene:\n  load: {start: 0.005, stop: 0.05, count: 10}\n  ramp_steps: 1000\n"
                    f"  friction: {{mu: {mu}, mu_wall: 0.0}}\nsolver: {{method: md, tol: {tol:.1e}}}\n")
    capsys.readouterr()
    code = run_cli(["switch", str(path), "--in-place", "--steps", "10", "--json", *extra])
    got = capsys.readouterr()
    return code, got.out, got.err


def test_the_command_switches_in_place_with_friction_and_cycles(tmp_path, capsys):
    """C* to Random 2 at mu = 0.3: the command's end is the library's (the LAMMPS-checked one, test
    above); it is not the fresh state (LAMMPS: 0.230 in place, 0.249 fresh); each return to C*
    drifts from C*'s own state, and the drift is reported."""
    import json

    code, out, err = _switch_cli(tmp_path, capsys, 0.3, "--from", "C*", "--to", FIG4["Random 2"], "--cycles", "1")
    assert code == 0, err
    m = json.loads(out)["in_place"]
    assert abs(m["forces_end"][2] - 0.230) < 2e-3 and abs(m["forces_fresh"][2] - 0.249) < 1e-3
    assert not m["same_state"] and m["max_difference"] > 3e-3
    assert len(m["cycles"]) == 2 and len(m["drift"]) == 1 and m["drift"][0] > 1e-3
    assert len(m["path"]) == 11 and all(p["converged"] for p in m["path"])


def test_without_friction_a_cycle_comes_back(tmp_path, capsys):
    """mu = 0: nothing remembers the path; the return to C* is C*'s own state (md's ramp tolerance)."""
    import json

    code, out, err = _switch_cli(tmp_path, capsys, 0.0, "--from", "C*", "--to", "C2*", "--cycles", "1")
    assert code == 0, err
    m = json.loads(out)["in_place"]
    assert m["drift"][0] < 1e-6 and m["max_difference"] < 1e-6


@pytest.mark.parametrize("extra, says", [
    (("--to", "C2*"), "--from: with scene.friction"),
    (("--from", "C*", "--to", "C2*", "--seed", "3"), "--seed: switch --in-place of a friction scene"),
    (("--from", "C*", "--to", "C*"), "switching in place needs a target that differs"),
])
def test_the_command_refuses_in_one_line(tmp_path, capsys, extra, says):
    code, _, err = _switch_cli(tmp_path, capsys, 0.3, *extra)
    assert code == 2 and says in err and len(err.strip().splitlines()) == 1, err


def test_the_command_writes_a_friction_switch(tmp_path, capsys):
    """--out of a friction scene's switch: the start, the target and the path the JSON prints."""
    import json

    import h5py

    out = tmp_path / "f.h5"
    code, text, err = _switch_cli(tmp_path, capsys, 0.3, "--from", "C*", "--to", FIG4["Random 2"], "--out", str(out))
    assert code == 0, err
    m = json.loads(text)["in_place"]
    with h5py.File(out) as h5:
        assert h5.attrs["from"] == "00100011001010100110001" and h5.attrs["to"] == FIG4["Random 2"]
        assert np.array_equal(h5["in_place/forces"][()], np.array([p["forces"] for p in m["path"]]))
        assert json.loads(h5["in_place"].attrs["friction"])["mu"] == 0.3


def test_thermal_schedule_without_friction_is_the_frictionless_thermal_switch(tmp_path, capsys):
    """--schedule thermal on a friction scene at mu = 0: its heat plan is made on the two ramped
    frictional states and its steps taken by the return map, yet it is the frictionless switch
    (static solves, the plan on their networks, Newton steps) step for step: the same times to
    1e-4 of the switch's duration (the end to 1e-6 relative), the same floor forces to 1e-7 F_i
    at every step but the one where a core starts melting (1e-5 there) and to 1e-9 at the end, the heat
    model's time and energy beside it."""
    import json

    from tests.conftest import run_cli

    code, out, err = _switch_cli(tmp_path, capsys, 0.0, "--from", "C*", "--to", "C2*", "--schedule", "thermal")
    assert code == 0, err
    ours = json.loads(out)
    plain = tmp_path / "plain.yaml"
    plain.write_text("scene:\n  load: 0.05\nsolver: {method: newton, tol: 1.0e-12}\nobjectives:\n"
                     "  - {name: O, kind: force, particles: [3]}\n  - {name: F, kind: flips, start: 'C*'}\n")
    assert run_cli(["switch", str(plain), "--from", "C*", "--to", "C2*", "--in-place", "--steps", "10",
                    "--schedule", "thermal", "--json"]) == 0
    theirs = json.loads(capsys.readouterr().out)
    m, t = ours["in_place"], theirs["in_place"]
    assert m["schedule"] == t["schedule"] == "thermal" and len(m["path"]) == len(t["path"]) == 11
    times = np.array([[p["time_s"] for p in x["path"]] for x in (m, t)])
    assert times[1, -1] > 1.0 and np.all(np.diff(times[0]) > 0)
    # a step's time is interpolated at equal stiffness travel, steeply where a core's melting
    # starts or ends: measured 1.6e-5 of the switch at worst (step 7), 1.4e-7 at the end
    np.testing.assert_allclose(times[0], times[1], rtol=0, atol=1e-4 * times[1, -1])
    forces = np.array([[p["forces"] for p in x["path"]] for x in (m, t)])
    gap = np.abs(forces[0] - forces[1]).max(axis=1)
    # step 7, where a core's melting starts, carries the time's difference into its moduli:
    # measured 1.1e-6 (md tol 1e-8) and 3.6e-6 (tol 1e-10); every other step within 2e-8
    # and the end within 1e-13
    assert gap[7] < 1e-5 and np.delete(gap, 7).max() < 1e-7 and gap[-1] < 1e-9, gap
    # the molten fractions at step 7 move with its time (8e-5 measured); the stiffness the
    # forces feel is set by the travel, not the time, and agrees far closer
    np.testing.assert_allclose([p["molten"] for p in m["path"]], [p["molten"] for p in t["path"]], atol=1e-3)
    assert abs(ours["heat"]["duration_s"] - theirs["duration_s"]) < 1e-6 * theirs["duration_s"]
    assert abs(ours["heat"]["energy_J"] - theirs["energy_J"]) < 1e-6 * theirs["energy_J"]
    assert m["same_state"] and not m["md_steps"]


def test_the_contact_list_is_the_floor_s_forces_and_within_the_coulomb_cap():
    """contact_forces (a compiled loop since this stop) at a frictional switch's end: each bottom
    disk's floor contact carries its reported F_o,p (bottom_forces, computed apart), no other disk
    touches the floor, and every spring force is within mu (mu_wall at a wall) of its normal
    force."""
    from granforce.design.in_place_friction import contact_forces

    friction = Friction(mu=0.3, mu_wall=0.2)
    r = _ours("C*", "Random 2", friction=friction)
    scene = paper_scene(LOAD)
    k = scene.stiffness(parse_genome(FIG4["Random 2"])).astype(float)
    contacts = contact_forces(scene, k, friction, r.path[-1].state)
    floor = {i: fn for (i, j), (fn, _) in contacts.items() if j == scene.n + 2}
    assert sorted(floor) == sorted(int(b) for b in scene.bottom)
    np.testing.assert_allclose([floor[int(b)] / r.force_unit for b in scene.bottom], r.forces_end, rtol=0, atol=1e-12)
    for (i, j), (fn, ft) in contacts.items():
        assert abs(ft) <= (friction.mu if j < scene.n else friction.mu_wall) * fn * (1 + 1e-12)
    assert any(ft != 0.0 for fn, ft in contacts.values())


def test_a_split_step_reports_its_own_end():
    """Random 2 to C*, whose last step is split: the switch's max_difference is its end state's
    contacts against B fresh, computed here from the two states."""
    from granforce.design.in_place_friction import contact_difference, contact_forces

    r = _ours("Random 2", "C*")
    scene = paper_scene(LOAD)
    k = scene.stiffness(parse_genome(FIG4["C*"])).astype(float)
    end = contact_forces(scene, k, r.friction, r.path[-1].state)
    fresh = contact_forces(scene, k, r.friction, r.fresh)
    assert r.max_difference == contact_difference(end, fresh) / r.force_unit
