"""Is the quasi-static ramp's symmetric path stable under loading? The consistent tangent of each
step's increment, split by the mirror symmetry (issue 23; docs/solver.md, "The quasi-static
ramp").

Usage: python benchmarks/friction_tangent.py [GENOME] [MU]   (default C* and 0.1)

Runs configs/friction_ramp.yaml's ramp with ``ramp_solver: quasistatic`` at MU (walls too) and,
at every step the increment converged on, assembles its Jacobian at the result
(granforce.dem.friction.qs_kernel.assemble) twice: with every sliding contact on its sliding branch (no
tangential stiffness along its slip, the loading tangent) and with every contact sticking. K =
-J, mass-weighted, is split into the mirror-symmetric and -antisymmetric subspaces (x, phi odd and
y, the top wall even under the mirror; J commutes with it on a symmetric state). Prints, per
step: the sliding contacts and the smallest real part of K's eigenvalues on each subspace, for
both branches. A negative antisymmetric eigenvalue of the loading tangent means the symmetric
path is unstable under further loading if every sliding contact keeps sliding.

Found (2026-12-23): for C* the loading tangent's antisymmetric eigenvalue turns negative at
0.12 for mu = 0.1 and at 0.03 for mu = 0.3, and the sticking tangent's stays positive at every
step of both. md leaves the symmetric path at mu = 0.1 (from about 0.165, rearranging at 0.195)
and never at mu = 0.3, so neither branch predicts it: a real perturbation makes some sliding
contacts stick, and the stability of the state is the piecewise problem between the two.
"""
from __future__ import annotations

import sys
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

import granforce.dem.friction.qs_ramp as qs_ramp  # noqa: E402
from granforce.config import load_config, scene_from_config  # noqa: E402
from granforce.dem.laws.friction import Friction  # noqa: E402
from granforce.dem.friction.md import inertia  # noqa: E402
from granforce.dem.friction.qs_kernel import assemble  # noqa: E402
from granforce.genome import mirror_permutation  # noqa: E402
from granforce.dem.friction.ramp import frictional_ramp  # noqa: E402

C_STAR = "00100011001010100110001"


def mirror_bases(scene) -> tuple[np.ndarray, np.ndarray]:
    """Orthonormal bases of the increment's unknowns (x, y, phi per disk, the top wall) that the
    mirror keeps and that it flips."""
    n = scene.n
    p = mirror_permutation(tuple(scene.rows))
    s = np.zeros((3 * n + 1, 3 * n + 1))
    for i in range(n):
        s[3 * i, 3 * p[i]] = -1.0
        s[3 * i + 1, 3 * p[i] + 1] = 1.0
        s[3 * i + 2, 3 * p[i] + 2] = -1.0
    s[3 * n, 3 * n] = 1.0
    w, v = np.linalg.eigh(0.5 * (s + s.T))
    return v[:, w > 0.5], v[:, w < -0.5]


def main(genome: str = C_STAR, mu: float = 0.1) -> list[tuple]:
    cfg, _ = load_config(ROOT / "configs" / "friction_ramp.yaml")
    scene = scene_from_config(cfg)
    friction = Friction(mu=mu, mu_wall=mu, tangential="mindlin", kt_ratio=cfg.scene.friction.kt_ratio)
    n = scene.n
    mass = np.empty(3 * n + 1)
    rot = inertia(scene)
    mass[0:3 * n:3] = scene.mass[0:2 * n:2]
    mass[1:3 * n:3] = scene.mass[1:2 * n:2]
    mass[2:3 * n:3] = rot / scene.radius ** 2
    mass[3 * n] = scene.mass[2 * n]
    keep, flip = mirror_bases(scene)
    rows = []
    step = qs_ramp.qs_step

    def tangent(scene_, k_, fr, state, load, tol_abs, substeps=1, **kw):
        out = step(scene_, k_, fr, state, load, tol_abs, substeps, **kw)
        status, _, _, _, z, _, _ = out
        if status != 0:
            return out
        z0 = np.zeros_like(z)
        z0[0:3 * n:3], z0[1:3 * n:3], z0[3 * n] = state.q[0:2 * n:2], state.q[1:2 * n:2], state.q[2 * n]
        xi0 = np.zeros((n, n))
        for c in range(int(state.counts[0])):
            xi0[state.pairs[c, 0], state.pairs[c, 1]] = state.xi[c]
        fext = np.zeros(3 * n + 1)
        fext[0:3 * n:3], fext[1:3 * n:3], fext[3 * n] = scene_.fext[0:2 * n:2], scene_.fext[1:2 * n:2], -load
        row = [float(load)]
        for soft in (0.0, 1.0):   # the sliding branch, and every contact sticking
            r, jac = np.empty(z.size), np.empty((z.size, z.size))
            sliding = assemble(z, z0, k_, scene_.radius, scene_.active, scene_.width, fext, fr.mu, fr.mu_wall,
                               fr.kt_ratio, fr.mindlin, xi0, state.xiw.copy(), np.zeros((n, n)), np.zeros((n, 4)),
                               r, jac, True, soft)
            a = -jac / mass[:, None]
            row += [int(sliding), float(np.linalg.eigvals(keep.T @ a @ keep).real.min()),
                    float(np.linalg.eigvals(flip.T @ a @ flip).real.min())]
        rows.append(tuple(row))
        return out

    qs_ramp.qs_step = tangent
    try:
        ramp = frictional_ramp(scene, genome, friction, cfg.scene.loads(), cfg.scene.ramp_steps, cfg.solver.tol,
                               solver="quasistatic")
    finally:
        qs_ramp.qs_step = step
    print(f"genome {genome}, mu {mu}: first rearranged {ramp.first_rearranged}, nudged off a saddle "
          f"{int(ramp.buckled.sum())}")
    print("| F_i | sliding | loading tangent: min Re, symmetric | antisymmetric | sticking: symmetric | "
          "antisymmetric |")
    print("|---|---|---|---|---|---|")
    for load, sl, ls, la, _, ss, sa in rows:
        print(f"| {load:.3f} | {sl} | {ls:.2e} | {la:.2e} | {ss:.2e} | {sa:.2e} |")
    return rows


if __name__ == "__main__":
    main(sys.argv[1] if len(sys.argv) > 1 else C_STAR, float(sys.argv[2]) if len(sys.argv) > 2 else 0.1)
