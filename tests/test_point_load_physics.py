"""Point loads in the DEM: force balance against an independent Hertz implementation, mirror
symmetry, the default against md, and the hard cases of issue 14 (a pressed disk at the top
row's end slides into the gap a short row leaves at the side wall)."""
from __future__ import annotations

import math

import numpy as np
import pytest

import granforce
from granforce.genome import mirror_genome, mirror_permutation
from granforce.dem.scene import paper_scene

MD = granforce.SolverSettings(method="md")


def hertz_net_forces(scene, genome, q):
    """Net force on every particle (n, 2) and on the top wall, in plain Python: every disk
    pair and every disk-wall pair of the scene, Hertz's law written out again, the point loads
    and the top load added. Independent of granforce.dem's kernels and candidate lists."""
    n = scene.n
    k = [scene.k_ratio if int(b) else 1.0 for b in genome]
    r = [float(v) for v in scene.radius]
    x = [float(q[2 * i]) for i in range(n)]
    y = [float(q[2 * i + 1]) for i in range(n)]
    top = float(q[2 * n])
    net = [[float(scene.points[i, 0]), float(scene.points[i, 1])] for i in range(n)]
    wall = -scene.load
    live = [i for i in range(n) if scene.active[i]]
    for a, i in enumerate(live):
        for j in live[a + 1:]:
            dx, dy = x[j] - x[i], y[j] - y[i]
            dist = math.hypot(dx, dy)
            d = r[i] + r[j] - dist
            if d > 0:
                c = k[i] * k[j] / (k[i] + k[j]) * math.sqrt(r[i] * r[j] / (r[i] + r[j]))
                f = c * d ** 1.5
                net[i][0] -= f * dx / dist
                net[i][1] -= f * dy / dist
                net[j][0] += f * dx / dist
                net[j][1] += f * dy / dist
        kw = k[i] * math.sqrt(r[i])
        for d, axis, sign in ((r[i] - x[i], 0, 1.0), (x[i] + r[i] - scene.width, 0, -1.0),
                              (r[i] - y[i], 1, 1.0), (y[i] + r[i] - top, 1, -1.0)):
            if d > 0:
                net[i][axis] += sign * kw * d ** 1.5
                if axis == 1 and sign < 0:
                    wall += kw * d ** 1.5
    return np.array(net), wall


def _random(count, seed):
    return np.random.default_rng(seed).integers(0, 2, (count, 23)).astype(np.uint8)


def _max_move(scene, q):
    n = scene.n
    d = (q[:, :2 * n] - scene.q0[:2 * n]).reshape(len(q), n, 2)
    return np.hypot(d[..., 0], d[..., 1]).max(axis=1)


PRESS_19 = {18: (0.0, -0.002)}
PRESS_23 = {22: (0.0, -0.002)}


def test_every_particle_is_in_force_balance_under_point_loads():
    scene = paper_scene().with_loads(0.002, {18: (0.0005, -0.002), 11: (-0.001, 0.0005)})
    genomes = _random(6, 41)
    r = granforce.solve(scene, genomes)
    assert r.converged.all() and r.stable.all() and not r.rearranged.any()
    for g, q in zip(genomes, r.q):
        net, wall = hertz_net_forces(scene, g, q)
        # relative to the case's F_i: the solver's tolerance is 1e-12 F_i
        assert np.abs(net).max() < 1e-10 * scene.f_in and abs(wall) < 1e-10 * scene.f_in
    # the floor carries F_i, horizontal parts go into the side walls
    assert np.abs(r.forces.sum(axis=1) - 1.0).max() < 1e-9


def test_a_press_at_the_left_end_mirrors_one_at_the_right_end():
    left = paper_scene().with_loads(0.002, PRESS_19)
    right = paper_scene().with_loads(0.002, PRESS_23)
    assert mirror_permutation((5, 4, 5, 4, 5))[18] == 22
    genomes = _random(8, 42)
    mirrored = mirror_genome(genomes, (5, 4, 5, 4, 5))
    a = granforce.solve(left, genomes)
    b = granforce.solve(right, mirrored)
    assert a.converged.all() and b.converged.all()
    assert np.abs(a.forces - b.forces[:, ::-1]).max() < 1e-9


def test_the_default_reaches_mds_state_under_point_loads():
    scene = paper_scene().with_loads(0.002, {19: (0.0, -0.002)})
    genomes = _random(10, 43)
    fast = granforce.solve(scene, genomes)
    slow = granforce.solve(scene, genomes, MD)
    assert fast.converged.all() and slow.converged.all()
    assert np.abs(fast.forces - slow.forces).max() < 1e-8
    assert np.abs(fast.q - slow.q).max() < 1e-7
    # the bound on this load case: no rearrangement, moves under 0.17 D
    assert not fast.rearranged.any() and not slow.rearranged.any()
    assert _max_move(scene, slow.q).max() < 0.17


def test_a_pressed_end_disk_that_slides_into_the_gap_is_flagged_rearranged():
    # issue 14: 0.004 on particle 19 over a top load of 0.001 moves disks by up to 1.6 D
    scene = paper_scene().with_loads(0.001, {18: (0.0, -0.004)})
    genomes = _random(4, 44)
    slow = granforce.solve(scene, genomes, MD)
    fast = granforce.solve(scene, genomes)
    assert slow.converged.all() and slow.rearranged.all() and _max_move(scene, slow.q).max() > 1.0
    # the default flags every one too; which collapsed state it reaches can differ from md's
    # (docs/solver.md, "Point loads"), so only the flag is asserted, and force balance
    assert fast.converged.all() and fast.rearranged.all()
    for g, q in zip(genomes, fast.q):
        net, wall = hertz_net_forces(scene, g, q)
        assert np.abs(net).max() < 1e-10 * scene.f_in and abs(wall) < 1e-10 * scene.f_in


def test_lanes_carry_point_loads_bit_for_bit():
    # the lanes run every genome of a batch under the same external forces: with them on and
    # off, each output is the same bits (a chunk needs MIN_BATCH genomes for the lanes to run)
    scene = paper_scene().with_loads(0.002, {19: (0.0003, -0.002)})
    genomes = _random(140, 45)
    on = granforce.solve(scene, genomes, granforce.SolverSettings(threads=1))
    off = granforce.solve(scene, genomes, granforce.SolverSettings(threads=1, lanes=False))
    for field in ("q", "forces", "alt_forces", "status", "residual", "iterations", "stable", "multistable", "doubt",
                  "decided_by_md", "rearranged"):
        a, b = getattr(on, field), getattr(off, field)
        assert np.array_equal(a, b, equal_nan=a.dtype.kind == "f"), field
    assert on.converged.all()
