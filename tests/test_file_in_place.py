"""A file scene's packing switched to a pattern in place, frictionless (issue 34, item 4;
granforce.dem.static.continuation), against paths computed here independently: 50 equal
stiffness steps, each a fresh sparse Newton from the step before, and the paper solver's own
solve (md from the file's positions decides) where it ends in the same contact network."""
from __future__ import annotations

import numpy as np
import pytest

from granforce.dem.pack import pack, write_packing
from granforce.dem.solve import SolverSettings, solve
from granforce.dem.static import continuation as cont
from granforce.dem.static.large import SparsePacking, newton, stability
from granforce.dem.status import CONVERGED
from tests.conftest import packed_scene

TOL = 1e-12


@pytest.fixture(scope="module")
def scene(tmp_path_factory):
    return packed_scene(tmp_path_factory.mktemp("file_in_place"), 100, 2)


@pytest.fixture(scope="module")
def start(scene):
    return cont.file_start(scene, tol=TOL)


def _genome(scene, seed, flips):
    g = np.zeros(scene.n, np.uint8)
    g[np.random.default_rng(seed).choice(scene.n, flips, replace=False)] = 1
    return g


def _floor_force_sum(scene, k, q):
    """Every disk's Hertz force on the floor, from the positions alone (k sqrt(R) d^1.5)."""
    n, r = scene.n, scene.radius
    d = np.maximum(r - q[1:2 * n:2], 0.0)
    return float(np.sum(k * np.sqrt(r) * d ** 1.5))


def _fifty_steps(scene, start, k_to, steps=50):
    """The slow path: ``steps`` equal stiffness steps, each a fresh sparse Newton (its own
    candidate list and factorisation) from the step before, each checked converged and stable."""
    q = start.q.copy()
    for s in range(1, steps + 1):
        k = k_to if s == steps else start.k + (k_to - start.k) * (s / steps)
        pk = SparsePacking(scene, k)
        status, _, _ = newton(q, pk, TOL * scene.f_in, 200)
        assert status == CONVERGED and stability(q, pk), f"the 50-step path fails at step {s}"
    return q, cont.floor_forces(scene, k_to, q)


def test_start_is_force_balanced(scene, start):
    assert start.status == CONVERGED and start.stable
    assert start.residual <= 1e-11
    # no gravity: the floor carries the top wall's load exactly
    assert abs(_floor_force_sum(scene, start.k, start.q) / scene.f_in - 1.0) <= 1e-9
    assert abs(start.forces.sum() - 1.0) <= 1e-9   # and the floor forces are the bottom disks'


@pytest.mark.parametrize("seed,flips", [(1, 3), (0, 10)])
def test_one_shot_equals_fifty_steps(scene, start, seed, flips):
    k = scene.stiffness(_genome(scene, seed, flips)).astype(float)
    r = cont.switch_file_state(scene, start, k)
    assert r.converged and r.stable and not r.md
    _, forces = _fifty_steps(scene, start, k)
    assert np.abs(r.forces - forces).max() <= 1e-9
    assert abs(_floor_force_sum(scene, k, r.q) / scene.f_in - 1.0) <= 1e-9


def test_a_big_switch_splits_and_still_equals_fifty_steps(scene, start):
    # half the disks stiff: the whole change in one Newton opens and closes loaded contacts
    k = scene.stiffness(_genome(scene, 0, 50)).astype(float)
    r = cont.switch_file_state(scene, start, k)
    assert r.converged and r.stable and not r.md
    assert r.steps > 1 and r.depth >= 1 and r.tries > r.steps
    _, forces = _fifty_steps(scene, start, k)
    assert np.abs(r.forces - forces).max() <= 1e-9


def test_md_takes_a_snap_and_says_so(scene, start):
    # half the disks stiff, another draw: a step where even 1/32 of the change has no minimum
    k = scene.stiffness(_genome(scene, 1, 50)).astype(float)
    r = cont.switch_file_state(scene, start, k)
    assert r.md and r.md_steps > 0 and r.split
    assert r.converged and r.stable and r.residual <= 1e-11
    assert abs(_floor_force_sum(scene, k, r.q) / scene.f_in - 1.0) <= 1e-9
    refused = cont.switch_file_state(scene, start, k, md=False)
    assert not refused.md and not refused.converged


def test_no_split_where_the_network_holds(scene, start):
    r = cont.switch_file_state(scene, start, scene.stiffness(_genome(scene, 1, 3)).astype(float))
    assert (r.steps, r.tries, r.depth, r.changed) == (1, 1, 0, 0)


def test_a_network_change_rejects_the_one_shot(scene, start):
    k = scene.stiffness(_genome(scene, 0, 3)).astype(float)
    trace = []
    r = cont.switch_file_state(scene, start, k, trace=trace)
    assert trace[0][:2] == (0.0, 1.0) and trace[0][2] == CONVERGED and trace[0][5] > 0   # converged, but changed
    assert r.steps > 1
    assert np.abs(r.forces - _fifty_steps(scene, start, k)[1]).max() <= 1e-9


def test_the_paper_solver_agrees_where_it_reaches_the_same_network(scene, start):
    """md from the file's positions (solve's protocol on a file scene): where it ends in the
    in-place state's contact network, the two are one state, to the solver's tolerance."""
    genomes = np.array([_genome(scene, 1, 3), _genome(scene, 2, 10), _genome(scene, 0, 10)])
    fresh = solve(scene, genomes, SolverSettings(tol=TOL))
    mine = cont.file_in_place(scene, genomes, start)
    compared = 0
    for row, g in enumerate(genomes):
        k = scene.stiffness(g).astype(float)
        assert fresh.converged[row] and mine.converged[row]
        pk_a, pk_b = SparsePacking(scene, k), SparsePacking(scene, k)
        pk_a.rebuild(fresh.q[row])
        pk_b.rebuild(mine.q[row])
        keys_a, f_a = cont.network(scene, pk_a, fresh.q[row])
        keys_b, f_b = cont.network(scene, pk_b, mine.q[row])
        carried = 1e-6 * scene.f_in
        if np.array_equal(keys_a[f_a > carried], keys_b[f_b > carried]):
            compared += 1
            assert np.abs(fresh.forces[row] - mine.forces[row]).max() <= 1e-9
    assert compared >= 2


def test_the_batch_is_a_solve_result(scene, start):
    genomes = np.array([np.zeros(scene.n, np.uint8), _genome(scene, 1, 3)])
    r = cont.file_in_place(scene, genomes, start)
    assert r.q.shape == (2, scene.n_dof) and r.forces.shape == (2, scene.n_bottom)
    assert r.usable.all() and not r.decided_by_md.any() and np.isnan(r.alt_forces).all()
    # the file's own pattern switched to itself is the start
    assert np.array_equal(r.q[0], start.q)


def test_a_search_in_place_from_the_file_values_each_pattern_by_its_switch(tmp_path, capsys):
    """``protocol: {in_place_from: file}``: random-search's values are the continuation's switch of
    the file's own packing (the start relaxed once), and the output says which protocol made them."""
    import json

    from granforce.config import load_config
    from granforce.config.build import base_scene
    from tests.conftest import run_cli

    p = pack(40, 3)
    write_packing(tmp_path / "p40.csv", p, 3, None)
    cfg_path = tmp_path / "file.yaml"
    cfg_path.write_text("scene: {disks: p40.csv}\nobjectives:\n  - {name: F, kind: force, particles: [2]}\n"
                        "protocol: {in_place_from: file}\nafpo: {seed: 4}\n")
    capsys.readouterr()
    assert run_cli(["random-search", str(cfg_path), "--n", "3", "--json"]) == 0
    best = json.loads(capsys.readouterr().out)["best"]
    assert best["protocol"] == "in_place_from file, adaptive steps"
    cfg, _ = load_config(cfg_path)
    sc = base_scene(cfg)
    g = np.frombuffer(best["genome"].encode(), np.uint8) - 48
    r = cont.switch_file_state(sc, cont.file_start(sc), sc.stiffness(g).astype(float))
    assert r.converged
    assert abs(best["objectives"]["F"] - r.forces[1]) < 1e-12


def test_a_switch_on_the_start_s_kept_lists_is_the_switch_on_fresh_ones(scene):
    """Every switch from one start after the first reuses its candidate list, pattern and
    symbolic factorisation (FileStart.lists): the same bits as each switch from a start of its
    own, in any order, and a pickled start (another process) builds its own."""
    import pickle

    genomes = [_genome(scene, 5, 1), _genome(scene, 6, 3), _genome(scene, 7, 10)]
    shared = cont.file_start(scene, tol=TOL)
    kept = [cont.switch_file_state(scene, shared, scene.stiffness(g).astype(float)) for g in reversed(genomes)]
    assert len(shared.lists) == 1
    for g, mine in zip(reversed(genomes), kept):
        own = cont.switch_file_state(scene, cont.file_start(scene, tol=TOL), scene.stiffness(g).astype(float))
        assert np.array_equal(own.q, mine.q) and (own.tries, own.iterations) == (mine.tries, mine.iterations)
    copied = pickle.loads(pickle.dumps(shared))
    assert copied.lists == {} and np.array_equal(copied.q, shared.q)


def test_the_first_event_is_where_an_overlap_crosses_zero(scene, start):
    """first_event interpolates each changed contact's overlap linearly between the two states:
    a disk lowered from 0.01 D above the floor to 0.03 D into it touches it a quarter of the way,
    a neighbour moved from 0.03 D apart to 0.03 D into it halfway; the first of the two counts."""
    n, r = scene.n, scene.radius
    i, j = 0, 1
    q_from, q_to = start.q.copy(), start.q.copy()
    q_from[2 * i + 1], q_to[2 * i + 1] = r[i] + 0.01, r[i] - 0.03
    floor = i * (n + 4) + n + 2
    for q, gap in ((q_from, 0.03), (q_to, -0.03)):
        q[2 * j] = q[2 * i] + r[i] + r[j] + gap
        q[2 * j + 1] = q[2 * i + 1]
    pair = min(i, j) * (n + 4) + max(i, j)
    assert np.allclose(cont.overlaps(scene, q_from, np.array([floor, pair])), [-0.01, -0.03], atol=1e-14)
    assert abs(cont.first_event(scene, q_from, q_to, np.array([pair])) - 0.5) <= 1e-12
    assert abs(cont.first_event(scene, q_from, q_to, np.array([floor, pair])) - 0.25) <= 1e-12
    assert cont.first_event(scene, q_from, q_from, np.array([floor, pair])) == 1.0
    # the network's Hertz forces are those of these overlaps: k sqrt(R) d^1.5 at a wall
    pk = SparsePacking(scene, start.k.copy())
    pk.rebuild(start.q)
    keys, forces = cont.network(scene, pk, start.q)
    d = cont.overlaps(scene, start.q, keys)
    walls = keys % (n + 4) >= n
    who = keys[walls] // (n + 4)
    assert (d > 0.0).all()
    assert np.allclose(forces[walls], start.k[who] * np.sqrt(r[who]) * d[walls] ** 1.5, rtol=1e-12, atol=0.0)


@pytest.mark.parametrize("seed,flips", [(0, 3), (2, 10), (0, 50)])
def test_steps_shortened_to_their_events_end_where_halved_ones_do(scene, start, seed, flips):
    """A step that changed the network is shortened to just before its first change (events) or
    halved (the rule before): two different sequences of steps along one path, one end state."""
    k = scene.stiffness(_genome(scene, seed, flips)).astype(float)
    located = cont.switch_file_state(scene, start, k)
    halved = cont.switch_file_state(scene, start, k, events=False)
    assert located.converged and halved.converged and not located.md and not halved.md
    assert located.steps > 1 and halved.steps > 1
    assert np.abs(located.forces - halved.forces).max() <= 1e-9
