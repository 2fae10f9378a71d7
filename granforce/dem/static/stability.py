"""Is a force-balanced state a minimum? Python access to the kernel's Hessian test."""
from __future__ import annotations

import numpy as np

from granforce.dem.geometry.contacts import SKIN, build_pairs
from granforce.dem.forces import assemble_stiffness, forces_energy, pair_constants
from granforce.dem.relax.protocol import check_minimum
from granforce.dem.scene import Scene


def _pairs(scene: Scene, k: np.ndarray, q: np.ndarray):
    pairs = np.zeros((12 * scene.n + 16, 2), np.int64)
    cpair = np.zeros(pairs.shape[0])
    ref = np.zeros(scene.n_dof)
    npairs = build_pairs(q, scene.radius, scene.active, SKIN, pairs, ref)
    pair_constants(k, scene.radius, pairs, npairs, cpair)
    return pairs, cpair, npairs


def is_stable(scene: Scene, genome: np.ndarray, q: np.ndarray) -> tuple[bool, float]:
    """(Hessian positive definite?, smallest pivot / largest diagonal)."""
    k = scene.stiffness(genome).astype(float)
    pairs, cpair, npairs = _pairs(scene, k, q)
    ok, piv = check_minimum(np.ascontiguousarray(q, dtype=float), k, scene.radius, scene.active, pairs, cpair, npairs, scene.width)
    return bool(ok), float(piv)


def net_forces(scene: Scene, genome: np.ndarray, q: np.ndarray) -> np.ndarray:
    """Net force on every degree of freedom (the load on the top wall and the point loads included)."""
    k = scene.stiffness(genome).astype(float)
    pairs, cpair, npairs = _pairs(scene, k, q)
    f = np.zeros(scene.n_dof)
    forces_energy(np.ascontiguousarray(q, dtype=float), k, scene.radius, scene.active, pairs, cpair, npairs,
                  scene.width, scene.fext, f)
    return f


def dense_hessian(scene: Scene, genome: np.ndarray, q: np.ndarray) -> np.ndarray:
    """The analytic Hessian as a dense (2n+1)^2 matrix (for inspection and tests)."""
    return dense_hessian_k(scene, scene.stiffness(genome).astype(float), q)


def dense_hessian_k(scene: Scene, k: np.ndarray, q: np.ndarray) -> np.ndarray:
    """The same for any per-particle moduli k."""
    k = np.ascontiguousarray(k, dtype=float)
    pairs, cpair, npairs = _pairs(scene, k, q)
    m = scene.n_dof
    q = np.ascontiguousarray(q, dtype=float)
    band = np.zeros((m, m))
    assemble_stiffness(q, k, scene.radius, scene.active, pairs, cpair, npairs, scene.width, band)
    h = np.zeros((m, m))
    for c in range(m):
        for off in range(m - c):
            h[c + off, c] = h[c, c + off] = band[c, off]
    return h
