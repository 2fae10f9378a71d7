"""The large packings' sparse Newton (granforce.dem.static.large): its Hessian against central
differences of the forces, its stability test against the eigenvalues on the README's saddle,
and its state against md's (the paper's protocol) on a 410-disk lattice."""
from __future__ import annotations

import importlib.util

import numpy as np
import pytest
import scipy.optimize as so

import granforce
from granforce.dem.static.large import LARGE_FROM, SparsePacking, stability
from granforce.dem.relax.protocol import precompressed
from granforce.dem.scene import Scene, lattice_scene
from granforce.dem.linalg.sparse_ldl import backend as sparse_backend
from granforce.dem.static.stability import net_forces


def _dense(pk: SparsePacking) -> np.ndarray:
    upper = pk.pattern.matrix(pk.data).toarray()
    return upper + np.triu(upper, 1).T


def _fd_hessian(scene, g, q, h=1e-8):
    cols = [-(net_forces(scene, g, q + h * e) - net_forces(scene, g, q - h * e)) / (2 * h) for e in np.eye(q.size)]
    return np.array(cols).T


def _lattice(long_row: int, rows: int):
    return lattice_scene(rows=tuple(long_row if r % 2 == 0 else long_row - 1 for r in range(rows)),
                         load=0.002 * long_row)


def test_sparse_hessian_is_the_derivative_of_the_forces():
    """A pressed 7 x 6 lattice: every kind of contact (pairs, side walls, floor, the free top
    wall) is in the packing's Hessian, which must be -dF/dq to finite-difference accuracy."""
    scene = _lattice(7, 6)
    g = np.random.default_rng(3).integers(0, 2, scene.n).astype(np.uint8)
    k = scene.stiffness(g).astype(float)
    q = precompressed(scene.q0, scene.radius, k, scene.f_in, scene.width, scene.n_bottom, 4.0)
    # off the lattice's exact touches, where the Hertz stiffness sqrt(d) has no derivative for
    # the differences to take: every contact then has |d| far above their step
    q[:-1] += np.random.default_rng(4).normal(scale=2e-3, size=q.size - 1)
    pk = SparsePacking(scene, k)
    assert pk.rebuild(q)
    f = np.zeros(scene.n_dof)
    pk.evaluate(q, f)
    assert np.allclose(f, net_forces(scene, g, q), rtol=0, atol=1e-15)
    fd = _fd_hessian(scene, g, q)
    h = _dense(pk)
    assert h[-1, -1] > 0 and np.count_nonzero(h[:-1, -1]) > 0     # the top wall touches
    assert np.abs(h - fd).max() < 1e-6 * np.abs(h).max()


BACKENDS = ["qdldl", pytest.param("cholmod", marks=pytest.mark.skipif(
    importlib.util.find_spec("cvxopt") is None, reason="cvxopt (the granforce[cholmod] extra) is not installed"))]


@pytest.fixture(params=BACKENDS)
def backend(request, monkeypatch):
    monkeypatch.setenv("GRANFORCE_SPARSE", request.param)
    assert sparse_backend() == request.param
    return request.param


def test_stability_refuses_the_readme_saddle(scene, backend):
    """Pattern 1278's saddle (tests/test_stability.py locates it with scipy's root finder):
    its sparse LDL^T has a negative pivot, the two stable states none."""
    from tests.test_stability import GENOME, _fd_hessian as fd_sym

    g = granforce.parse_genome(GENOME)
    k = scene.stiffness(g).astype(float)
    r = granforce.solve(scene, GENOME)
    q_published = r.q[0]
    q_start = precompressed(scene.q0, scene.radius, k, scene.load, scene.width, 5)
    other = granforce.solve(Scene(scene.rows, scene.radius, q_start, scene.mass, scene.active, scene.width,
                                  scene.k_ratio, scene.load, scene.bottom), GENOME,
                            granforce.SolverSettings(method="fire", probe=False)).q[0]
    sol = so.root(lambda q: net_forces(scene, g, q), 0.9 * q_published + 0.1 * other,
                  jac=lambda q: -fd_sym(scene, g, q), method="hybr", tol=1e-14)
    saddle = sol.x
    assert np.linalg.eigvalsh(fd_sym(scene, g, saddle))[0] < 0
    for q, expected in ((q_published, True), (other, True), (saddle, False)):
        assert stability(q.copy(), SparsePacking(scene, k)) is expected


def test_both_backends_reach_the_same_state(monkeypatch):
    """218 disks: QDLDL's LDL^T and CHOLMOD's Cholesky take the same Newton path to round-off."""
    pytest.importorskip("cvxopt", reason="cvxopt (the granforce[cholmod] extra) is not installed")
    scene = _lattice(15, 15)
    assert scene.n >= LARGE_FROM
    genomes = np.random.default_rng(218).integers(0, 2, (2, scene.n)).astype(np.uint8)
    out = {}
    for name in ("qdldl", "cholmod"):
        monkeypatch.setenv("GRANFORCE_SPARSE", name)
        out[name] = granforce.solve(scene, genomes, granforce.SolverSettings(tol=1e-10))
        assert out[name].converged.all() and out[name].stable.all()
    assert np.abs(out["qdldl"].q - out["cholmod"].q).max() < 1e-9
    assert np.abs(out["qdldl"].forces - out["cholmod"].forces).max() < 1e-9


def test_rearranged_large_states_are_md_s():
    """105 disks under 15 times the benchmark's load (0.03 L): every state rearranges, and the
    path decides where it ends. Newton from the pre-compressed lattice ends elsewhere than md
    on some patterns (measured 2026-12-23: 3 of these 6, doubted) and fails on others (2 more),
    so md decides, and what is reported is md's state to 1e-6 F_i (decided_by_md on all five);
    where the static state is another stable one, it is kept."""
    scene = lattice_scene(rows=tuple(10 if r % 2 == 0 else 9 for r in range(11)), load=0.3)
    assert scene.n >= LARGE_FROM
    rng = np.random.default_rng(1)
    genomes = ["".join(rng.choice(["0", "1"], scene.n)) for _ in range(6)]
    default = granforce.solve(scene, genomes, granforce.SolverSettings(tol=1e-8))
    md = granforce.solve(scene, genomes, granforce.SolverSettings(method="md", tol=1e-8))
    assert default.converged.all() and md.converged.all() and md.rearranged.all()
    assert np.abs(default.forces - md.forces).max() < 1e-6
    assert default.doubt.any()
    # a doubted state is md's; md's state is also reported where Newton failed, with no doubt
    assert (default.decided_by_md >= default.doubt).all() and default.decided_by_md.sum() > default.doubt.sum()
    other = default.multistable
    assert np.isfinite(default.alt_forces[other]).all()
    assert (np.abs(default.alt_forces[other] - default.forces[other]).max(axis=1) > 1e-6).all()



def test_one_thread_and_two_give_the_same_bits():
    """The large path solves a genome a thread; the genomes are independent, so the thread
    count may change nothing, md-decided solves included (0.03 L rearranges every state)."""
    scene = lattice_scene(rows=tuple(10 if r % 2 == 0 else 9 for r in range(11)), load=0.3)
    rng = np.random.default_rng(4)
    genomes = ["".join(rng.choice(["0", "1"], scene.n)) for _ in range(4)]
    one, two = (granforce.solve(scene, genomes, granforce.SolverSettings(tol=1e-8, threads=t)) for t in (1, 2))
    assert one.doubt.any() or (one.iterations > 60).any()   # md ran somewhere
    for name in ("q", "forces", "alt_forces", "status", "residual", "iterations", "doubt", "multistable"):
        assert np.array_equal(getattr(one, name), getattr(two, name), equal_nan=True), name


@pytest.mark.slow
def test_the_1007_disk_default_is_md_s_state():
    """1,007 disks (410 are tests/test_large_packings.py's): converged, stable, not doubted,
    and md's state from the touching lattice to 1e-6 F_i."""
    scene = _lattice(31, 33)
    assert scene.n >= LARGE_FROM
    genome = np.random.default_rng(scene.n).integers(0, 2, (1, scene.n)).astype(np.uint8)
    default = granforce.solve(scene, genome, granforce.SolverSettings(tol=1e-8))
    md = granforce.solve(scene, genome, granforce.SolverSettings(method="md", tol=1e-8))
    assert default.converged.all() and md.converged.all() and default.stable.all()
    assert not default.doubt.any()
    assert np.abs(default.forces - md.forces).max() < 1e-6
