"""The quasi-static frictional increment at the size of a lab's packing (issue 32, item 3):
the sparse Newton on md's candidate list (granforce.dem.friction.qs_sparse, from
qs_ramp.SPARSE_FROM disks) against the dense Newton on every pair (qs_newton), an independent
assembly and linear solve of the same law; and md's step finished by the increment
(ramp.md_then_increment) against md's own relaxation to the tolerance.

The 160-disk file of ``pack --n 160 --seed 1`` at mu = mu_wall = 0.3, all soft: its second
load step (0.001 W to about 0.0066 W) brings the top wall down 0.76 D, and its third is one
the increment cannot take (md takes it).
"""
from __future__ import annotations

import functools

import numpy as np
import pytest

import granforce.dem.friction.qs_ramp as qs_ramp
import granforce.dem.friction.ramp as ramp_module
from granforce.dem.disks import disk_scene, read_disks
from granforce.dem.friction.md import advance, start_state
from granforce.dem.friction.ramp import frictional_ramp
from granforce.dem.laws.friction import Friction
from granforce.dem.pack import pack, write_packing
from granforce.dem.relax.md import md_timestep
from granforce.dem.status import STALLED

N = 160
FRICTION = Friction(mu=0.3, mu_wall=0.3)
LOADS = np.linspace(0.001, 0.04, 8)   # x W, benchmarks/friction_pack.py's ramp in 8 steps


@functools.lru_cache(maxsize=None)
def _scene(folder):
    path = folder / "pack.csv"
    write_packing(path, pack(N, 1), 1, None)
    disks = read_disks(path)
    return disk_scene(disks, disks.width)


@pytest.fixture(scope="module")
def scene(tmp_path_factory):
    return _scene(tmp_path_factory.mktemp("pack160"))


def _copy(state):
    return type(state)(*(getattr(state, f).copy() for f in state.__dataclass_fields__))


@pytest.fixture(scope="module")
def relaxed(scene):
    """The first load switched on and relaxed by md to 1e-10 F_i: an increment's start."""
    k = np.ones(scene.n)
    load = LOADS[0] * scene.width
    state = start_state(scene, k, FRICTION, load)
    status, _, _ = advance(scene, k, FRICTION, state, load, 0, md_timestep(scene.k_ratio), 1e-10 * load, 2_000_000)
    assert status == 0
    return k, state


def _increment(scene, k, state, load, sparse: bool, monkeypatch):
    """The increment by the sparse or the dense Newton, at the same move bound (the large
    scenes' own is larger: QS_MAX_MOVE_LARGE), so that the two take the same iterates."""
    monkeypatch.setattr(qs_ramp, "SPARSE_FROM", 0 if sparse else 10 ** 9)
    return qs_ramp.qs_step(scene, k, FRICTION, state, load, 1e-10 * load, 4, soft=1e-2,
                           max_move=qs_ramp.QS_MAX_MOVE)


def test_the_sparse_increment_is_the_dense_one(scene, relaxed, monkeypatch):
    assert scene.n >= qs_ramp.SPARSE_FROM   # the ramp takes the sparse route on this file
    k, state = relaxed
    load = LOADS[1] * scene.width
    dense = _increment(scene, k, state, load, False, monkeypatch)
    sparse = _increment(scene, k, state, load, True, monkeypatch)
    assert dense[0] == 0 and sparse[0] == 0
    assert dense[3] > 10   # contacts at the Coulomb limit: the return map's both branches are in play
    # measured 1.8e-15 D, 1.9e-15 and 1.8e-15 D of spring, the same 110 iterations
    assert np.abs(sparse[4] - dense[4]).max() < 1e-12
    assert abs(sparse[4][-1] - state.q[-1]) > 0.5   # the top wall came down 0.76 D: a real increment
    assert np.abs(sparse[5] - dense[5]).max() < 1e-12
    assert np.abs(sparse[6] - dense[6]).max() < 1e-12
    assert sparse[3] == dense[3]


def test_a_contact_the_list_lacks_is_taken_in(scene, relaxed, monkeypatch):
    """A candidate list of only the touching pairs: the increment closes gaps the list does not
    hold, so the sparse step must rebuild it at its result, and then ends on the dense state."""
    from granforce.dem.geometry.contacts import build_pairs

    k, state = relaxed
    short = _copy(state)
    pairs = np.zeros_like(state.pairs)
    count = build_pairs(state.q, scene.radius, scene.active, 0.0, pairs, short.ref)
    old = {tuple(p): x for p, x in zip(state.pairs[:int(state.counts[0])].tolist(), state.xi)}
    short.pairs[:] = pairs
    short.counts[0] = count
    short.xi[:] = 0.0
    short.xi[:count] = [old.get(tuple(p), 0.0) for p in pairs[:count].tolist()]
    load = LOADS[1] * scene.width
    dense = _increment(scene, k, state, load, False, monkeypatch)
    sparse = _increment(scene, k, short, load, True, monkeypatch)
    assert sparse[0] == 0
    assert np.abs(sparse[4] - dense[4]).max() < 1e-9
    monkeypatch.setattr(qs_ramp, "LIST_REBUILDS", 0)   # no rebuild: the short list's result is refused
    assert _increment(scene, k, short, load, True, monkeypatch)[0] == STALLED


def test_mds_step_finished_by_the_increment_is_mds_end(scene, monkeypatch):
    """The ramp's third step is one no try of the increment converges on. md to 1e-3 F_i and
    the increment from there end where md's own relaxation to 1e-8 F_i ends."""
    loads = LOADS[:3] * scene.width
    fast = frictional_ramp(scene, "0" * N, FRICTION, loads, solver="quasistatic")
    monkeypatch.setattr(ramp_module, "QS_FINISH_TOL", 0.0)   # md to the tolerance: the reference
    slow = frictional_ramp(scene, "0" * N, FRICTION, loads, solver="quasistatic")
    assert fast.converged.all() and slow.converged.all()
    assert fast.quasistatic.tolist() == slow.quasistatic.tolist() == [False, True, False]
    np.testing.assert_array_equal(fast.forces[:2], slow.forces[:2])
    assert fast.steps[2] < 0.8 * slow.steps[2]   # md's tail replaced
    assert fast.iterations[2] > slow.iterations[2]
    assert np.abs(fast.forces[2] - slow.forces[2]).max() < 1e-5   # measured 7.5e-7 (7,855 md steps for 25,281)
    assert fast.rearranged.tolist() == slow.rearranged.tolist()


def test_the_ramps_replays_follow_it_on_a_large_scene(scene):
    """Two modules re-run the ramp's protocol to keep its springs: the sensitivity's replay
    (granforce.dem.friction.sensitivity.ramp_states, which raises where it leaves the ramp's
    path) and the switch in place's start (granforce.design.in_place_friction.ramped_state).
    On a large scene both take the sparse increment and md's finished steps as the ramp does."""
    from granforce.dem.friction.ramp import bottom_forces
    from granforce.dem.friction.sensitivity import ramp_states
    from granforce.design.in_place_friction import ramped_state

    loads = LOADS[:3] * scene.width
    ramp = frictional_ramp(scene, "0" * N, FRICTION, loads, solver="quasistatic")
    assert not ramp.quasistatic[2]   # md's finished step is in the path
    k = np.ones(scene.n)
    end = ramp_states(scene, k, FRICTION, ramp, solver="quasistatic")
    np.testing.assert_array_equal(end.last.q, ramp.q[-1])
    state, status = ramped_state(scene, FRICTION, "0" * N, float(loads[-1]), loads, ramp_solver="quasistatic")
    assert status == 0
    np.testing.assert_array_equal(bottom_forces(scene, k, state.q, float(loads[-1])), ramp.forces[-1])
