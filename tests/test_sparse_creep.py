"""md's creep on the sparse Hessian (granforce.dem.static.sparse_flow), the in-place path's md
step, against the band creep it replaces (protocol.md_decides, protocol._flow) on a snap of a
100-disk ``pack`` file: a switch where even 1/32 of the stiffness change has no minimum."""
from __future__ import annotations

import numpy as np
import pytest

from granforce.dem.geometry.contacts import SKIN
from granforce.dem.relax.md import DRAG, md_relax, md_timestep
from granforce.dem.relax.protocol import CREEP_FIRST_STEP, CREEP_FROM, CREEP_GROWTH, _flow, md_decides
from granforce.dem.static import continuation as cont
from granforce.dem.static import sparse_flow
from granforce.dem.static.large import SparsePacking, max_step
from granforce.dem.status import CONVERGED
from tests.conftest import packed_scene
from tests.test_file_in_place import _floor_force_sum, _genome

TOL = 1e-12




def _band_md_step(scene, q, k, tol_abs, packing):
    """continuation._md_step as it was: protocol.md_decides, its creep in the band."""
    cap = 12 * scene.n + 16
    qm = q.copy()
    floor = cont.tolerance(scene, k, 0.0)
    _, steps, _, _ = md_decides(qm, scene.mass, k, scene.radius, scene.active, scene.width, scene.fext, scene.f_in,
                                md_timestep(max(scene.k_ratio, float(k.max()))), max(tol_abs, 4.0 * floor),
                                cont.MD_MAX_STEPS, np.zeros((cap, 2), np.int64), np.zeros(cap),
                                np.zeros(scene.n_dof), np.zeros(scene.n_dof))
    packing.pk.rebuild(qm)
    st, it, res, _ = packing.solve(qm, k, tol_abs, max_step(scene.q0))
    return (qm if st == CONVERGED else None), steps, it, res


@pytest.fixture(scope="module")
def scene(tmp_path_factory):
    return packed_scene(tmp_path_factory.mktemp("sparse_creep"), 100, 2)


@pytest.fixture(scope="module")
def start(scene):
    return cont.file_start(scene, tol=TOL)


@pytest.fixture(scope="module")
def snap(scene, start):
    """(k, the last good state, tol_abs) of the first md step of the snapping switch, and that
    switch's FileSwitch."""
    k_to = scene.stiffness(_genome(scene, 1, 50)).astype(float)
    seen = []
    md_step = cont._md_step

    def spy(sc, q, k, tol_abs, packing):
        seen.append((k.copy(), q.copy(), tol_abs))
        return md_step(sc, q, k, tol_abs, packing)

    cont._md_step = spy
    try:
        switched = cont.switch_file_state(scene, start, k_to)
    finally:
        cont._md_step = md_step
    assert seen, "the switch no longer snaps: pick another pattern"
    return seen[0], switched, k_to


def _md_tol(scene, k, tol_abs):
    return max(tol_abs, 4.0 * cont.tolerance(scene, k, 0.0))


def _md_to_creep(scene, k, q, md_tol):
    """md (the unchanged kernel) from q to md_decides' hand-over residual, CREEP_FROM F_i."""
    cap = 12 * scene.n + 16
    qm = q.copy()
    status, _, res, _ = md_relax(qm, scene.mass, k, scene.radius, scene.active, np.zeros((cap, 2), np.int64),
                                 np.zeros(cap), np.zeros(scene.n_dof), SKIN, scene.width, scene.fext,
                                 md_timestep(max(scene.k_ratio, float(k.max()))), DRAG,
                                 max(md_tol, CREEP_FROM * scene.f_in), cont.MD_MAX_STEPS, np.zeros(scene.n_dof))
    assert status == CONVERGED and res > md_tol   # handed over: the creep has work to do
    return qm


def test_diagonal_slots_are_the_matrix_diagonal(scene, start):
    pk = SparsePacking(scene, start.k)
    pk.rebuild(start.q)
    pk.evaluate(start.q, np.zeros(scene.n_dof))
    dense_diagonal = pk.pattern.matrix(pk.data).toarray().diagonal()
    assert np.array_equal(pk.data[sparse_flow.diagonal_slots(pk.pattern)], dense_diagonal)


def test_the_sparse_creep_follows_the_band_creep(scene, snap):
    (k, q, tol_abs), _, _ = snap
    md_tol = _md_tol(scene, k, tol_abs)
    q_band = _md_to_creep(scene, k, q, md_tol)
    q_sparse = q_band.copy()
    cap = 12 * scene.n + 16
    drag = DRAG * scene.mass
    st_band, steps_band = _flow(q_band, k, scene.radius, scene.active, scene.width, scene.fext, md_tol, drag,
                                CREEP_FIRST_STEP, CREEP_GROWTH, np.zeros((cap, 2), np.int64), np.zeros(cap),
                                np.zeros(scene.n_dof))
    pk = SparsePacking(scene, k)
    st_sparse, steps_sparse = sparse_flow.creep_flow(q_sparse, pk, md_tol, drag, CREEP_FIRST_STEP, CREEP_GROWTH)
    assert st_band == st_sparse == CONVERGED
    assert steps_sparse == steps_band > 10    # the same h schedule, step for step
    f_band, f_sparse = cont.floor_forces(scene, k, q_band), cont.floor_forces(scene, k, q_sparse)
    assert np.abs(f_band - f_sparse).max() <= 1e-9
    # no gravity: the floor carries the top wall's load, here to md's own tolerance
    assert abs(_floor_force_sum(scene, k, q_sparse) / scene.f_in - 1.0) <= 1e-9


def test_md_decides_sparse_ends_where_md_decides_does(scene, snap):
    (k, q, tol_abs), _, _ = snap
    md_tol = _md_tol(scene, k, tol_abs)
    dt = md_timestep(max(scene.k_ratio, float(k.max())))
    cap = 12 * scene.n + 16
    q_band, q_sparse = q.copy(), q.copy()
    st_band, steps_band, _, _ = md_decides(q_band, scene.mass, k, scene.radius, scene.active, scene.width,
                                           scene.fext, scene.f_in, dt, md_tol, cont.MD_MAX_STEPS,
                                           np.zeros((cap, 2), np.int64), np.zeros(cap), np.zeros(scene.n_dof),
                                           np.zeros(scene.n_dof))
    st_sparse, steps_sparse, res = sparse_flow.md_decides_sparse(q_sparse, SparsePacking(scene, k), scene.mass,
                                                                 scene.f_in, dt, md_tol, cont.MD_MAX_STEPS)
    assert st_band == st_sparse == CONVERGED and steps_sparse == steps_band
    assert res < md_tol
    assert np.abs(cont.floor_forces(scene, k, q_band) - cont.floor_forces(scene, k, q_sparse)).max() <= 1e-9


def test_a_creep_that_does_not_converge_hands_back_to_md_to_the_end(scene, snap, monkeypatch):
    (k, q, tol_abs), _, _ = snap
    md_tol = _md_tol(scene, k, tol_abs)
    dt = md_timestep(max(scene.k_ratio, float(k.max())))
    monkeypatch.setattr(sparse_flow, "MAX_FLOW_STEPS", 2)   # the creep gives up on every list
    q_sparse = q.copy()
    st, _, res = sparse_flow.md_decides_sparse(q_sparse, SparsePacking(scene, k), scene.mass, scene.f_in, dt, md_tol,
                                               cont.MD_MAX_STEPS)
    cap = 12 * scene.n + 16
    q_md = q.copy()
    st_md, _, res_md, _ = md_relax(q_md, scene.mass, k, scene.radius, scene.active, np.zeros((cap, 2), np.int64),
                                   np.zeros(cap), np.zeros(scene.n_dof), SKIN, scene.width, scene.fext, dt, DRAG,
                                   md_tol, cont.MD_MAX_STEPS, np.zeros(scene.n_dof))
    assert st == st_md == CONVERGED and res == res_md < md_tol
    assert np.array_equal(q_sparse, q_md)   # md from the same start, bit for bit


def test_the_switch_ends_where_the_band_md_step_took_it(scene, start, snap, monkeypatch):
    _, switched, k_to = snap
    monkeypatch.setattr(cont, "_md_step", _band_md_step)
    before = cont.switch_file_state(scene, start, k_to)
    assert before.md and switched.md and switched.converged and switched.stable
    assert (switched.steps, switched.tries, switched.md_steps) == (before.steps, before.tries, before.md_steps)
    assert np.abs(switched.forces - before.forces).max() <= 1e-9
    assert abs(_floor_force_sum(scene, k_to, switched.q) / scene.f_in - 1.0) <= 1e-9



@pytest.mark.parametrize("backend", ["qdldl", "default"])
def test_a_refactorisation_is_a_fresh_factorisation_bit_for_bit(scene, start, backend, monkeypatch):
    """The creep refactors one pattern hundreds of times (sparse_ldl refills CHOLMOD's matrix
    rather than rebuilding it): the values after other values factor as they do alone, and an
    exactly singular matrix is a failed test, not an error (qdldl 0.1.9 raises RuntimeError)."""
    from granforce.dem.linalg.sparse_ldl import SparseLDL

    if backend == "qdldl":
        monkeypatch.setenv("GRANFORCE_SPARSE", "qdldl")
    pk = SparsePacking(scene, start.k)
    pk.rebuild(start.q)
    f = np.zeros(scene.n_dof)
    pk.evaluate(start.q, f)
    slots = sparse_flow.diagonal_slots(pk.pattern)
    first, second = pk.data.copy(), pk.data.copy()
    first[slots] += 1.0
    second[slots] += 0.25 * scene.mass
    reused, fresh = SparseLDL(pk.pattern), SparseLDL(pk.pattern)
    assert not reused.factor(np.zeros_like(first))
    assert reused.factor(first) and reused.factor(second) and fresh.factor(second)
    assert np.array_equal(reused.solve(f), fresh.solve(f))
    # and it solves the matrix: (K + B/h) dq = F, checked by the product
    dq = fresh.solve(f)
    full = pk.pattern.matrix(second)
    product = full @ dq + full.T @ dq - full.diagonal() * dq
    assert np.abs(product - f).max() <= 1e-10 * np.abs(f).max()


def test_the_snap_s_end_does_not_move_with_the_finest_step(scene, start, snap):
    """Where the path snaps, md takes the finest step from the last stable state, the stiffness
    raised to that step's end at once. The state it reaches is the snap's, not the step's: with
    a finest step of 1/128 and 1/512 of the change instead of 1/32, md starts nearer the fold and
    runs fewer steps (38,545, 7,111 and 3,469 md steps), and the switch ends in the same state
    (2.5e-16 F_i; on the 1,000-disk file 5 snapping switches of 10-100 stiff disks, the patterns
    of benchmarks/pack_scene.py, agreed to 3e-10 F_i)."""
    _, switched, k_to = snap
    finer = [cont.switch_file_state(scene, start, k_to, max_depth=d) for d in (7, 9)]
    for r in finer:
        assert r.md and r.converged and r.stable
        assert r.md_steps < switched.md_steps   # md started nearer the fold
        assert np.abs(r.forces - switched.forces).max() <= 1e-9
