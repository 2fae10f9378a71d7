"""The frictional law of granforce.dem.friction.md as a static increment, with its Jacobian.

Unknowns z, (3n + 1,): per disk x, y and phi = R theta (its turn since the increment's start, in
length units so that every column of the Jacobian has the same scale), then the top wall's
height. The residual r, (3n + 1,): the net force on x, y, torque / R on phi, and the net force on
the top wall; an equilibrium has r = 0.

A contact's spring is the one it had at the increment's start (xi0; 0 for a contact that was
open) stretched by the slip of its contact points over the increment, then capped at mu F_n as
md caps it (frictional_md.contact_forces): the same lever arms (a disk-disk slip at the full
radii, its torque at R - d/2, a wall contact at R), the same Mindlin or linear stiffness. md
takes the slip step by step along each step's tangent; one increment takes it along the
increment's final tangent, which differs from md's sum by the contact's turn over the
increment times its slip, a few 1e-6 D at the ramp's load steps.

The Jacobian is the consistent tangent of that map: a sticking contact's spring stiffness (its
Mindlin k_t varies with the overlap as well), a sliding one's cap that follows F_n and nothing
along the slip. Torques at R - d/2 and slips at R make it non-symmetric.

Two departures from the exact tangent, both in the Jacobian only (the residual is the law's):
a sliding contact keeps ``soft`` k_t along its slip (Newton's matrix is then regular where a
disk's every contact slides; the iteration still converges, linearly at rate about ``soft`` in
those directions), and a contact within KINK of its cap, as every contact that slid in the step
before is at the increment's start, takes the sliding tangent.
"""
from __future__ import annotations

import numpy as np

from granforce.dem.geometry.boundary import wall_overlap
from granforce.dem.laws.friction import tangential_stiffness
from granforce.dem.jit import inlined_kernel, kernel
from granforce.dem.laws.normal import (hertz_force, hertz_pair_constant, hertz_pair_stiffness, hertz_wall_constant,
                                       hertz_wall_stiffness, reduced_radius, series)

KINK = 1e-9


@inlined_kernel
def return_map(x, kt, cap, mu, dfn, soft, d, mindlin):
    """A spring stretched to x against its Coulomb cap: (the spring kept, the tangential force,
    d force / d overlap, d force / d slip, 1 if it slides else 0). At the cap to round-off the
    sliding tangent is taken, as if just past it; ``soft`` is what of k_t a sliding contact keeps
    in Newton's matrix."""
    ft = -kt * x
    if ft > cap or ft < -cap:
        sg = 1.0 if x > 0.0 else -1.0
        return sg * cap / kt, -sg * cap, -sg * mu * dfn, -soft * kt, 1
    if abs(ft) >= (1.0 - KINK) * cap:
        sg = 1.0 if x > 0.0 else -1.0
        return x, ft, -sg * mu * dfn, -soft * kt, 0
    return x, ft, (-kt * x / (2.0 * d) if mindlin else 0.0), -kt, 0


@inlined_kernel
def _put(jac, rows, cols, vals, nnz, dense, row, col, value):
    """Add ``value`` at (row, col): into the dense ``jac``, or as the next of the sparse
    triplets (duplicates are summed when the matrix is built). Returns the triplets' count."""
    if dense:
        jac[row, col] += value
        return nnz
    rows[nnz] = row
    cols[nnz] = col
    vals[nnz] = value
    return nnz + 1


def triplet_capacity(count: int, n: int) -> int:
    """Room for the sparse Jacobian's triplets: 36 a candidate pair, 15 a disk-wall contact."""
    return 36 * count + 60 * n + 1


@kernel
def assemble(z, z0, k, radius, active, width, fext, mu, mu_wall, kt_ratio, mindlin, xi0, xiw0, xi, xiw, r, jac,
             want_jac, soft):
    """r (and jac = dr/dz where want_jac) at z; xi (n, n; i < j) and xiw (n, 4) receive the
    springs at z. Returns the number of contacts at the Coulomb limit. Every pair of active
    disks is looked at: the small scenes' dense Newton (qs_newton)."""
    n = radius.size
    m = z.size
    if want_jac:
        for a in range(m):
            for b in range(m):
                jac[a, b] = 0.0
    count = 0
    for i in range(n):
        if active[i]:
            for j in range(i + 1, n):
                if active[j]:
                    count += 1
    pairs = np.empty((count, 2), np.int64)
    xi0_pairs = np.empty(count)
    xi_pairs = np.empty(count)
    c = 0
    for i in range(n):
        if active[i]:
            for j in range(i + 1, n):
                if active[j]:
                    pairs[c, 0] = i
                    pairs[c, 1] = j
                    xi0_pairs[c] = xi0[i, j]
                    xi_pairs[c] = xi[i, j]
                    c += 1
    none = np.empty(0, np.int64)
    # np.int64, np.bool_: a constant argument would compile contact_terms once per value (Numba
    # types it as a literal), and its seven versions took 57 s of a cold kernel cache
    sliding, _ = contact_terms(z, z0, k, radius, active, width, fext, mu, mu_wall, kt_ratio, mindlin, pairs,
                               np.int64(count), xi0_pairs, xiw0, xi_pairs, xiw, r, jac, none, none, np.empty(0),
                               np.bool_(True), np.bool_(want_jac), soft)
    for c in range(count):
        xi[pairs[c, 0], pairs[c, 1]] = xi_pairs[c]
    return sliding


@kernel
def assemble_sparse(z, z0, k, radius, active, width, fext, mu, mu_wall, kt_ratio, mindlin, pairs, count, xi0, xiw0,
                    xi, xiw, r, rows, cols, vals, want_jac, soft):
    """assemble on a candidate list (``pairs[:count]``, their springs ``xi0`` and ``xi`` one a
    pair), the Jacobian as (rows, cols, vals) triplets (room: triplet_capacity). Returns
    (contacts at the Coulomb limit, the triplets' count): the large scenes' sparse Newton."""
    return contact_terms(z, z0, k, radius, active, width, fext, mu, mu_wall, kt_ratio, mindlin, pairs,
                         np.int64(count), xi0, xiw0, xi, xiw, r, np.empty((1, 1)), rows, cols, vals, np.bool_(False),
                         np.bool_(want_jac), soft)


@kernel
def contact_terms(z, z0, k, radius, active, width, fext, mu, mu_wall, kt_ratio, mindlin, pairs, count, xi0, xiw0, xi,
                  xiw, r, jac, rows, cols, vals, dense, want_jac, soft):
    """The residual and the Jacobian's terms of every contact of the candidate pairs and of the
    walls, into the dense ``jac`` or the triplets (``_put``). Returns (sliding, triplets)."""
    n = radius.size
    m = z.size
    nnz = 0
    for a in range(m):
        r[a] = fext[a]
    sliding = 0
    for pc in range(count):
        i = pairs[pc, 0]
        j = pairs[pc, 1]
        ri = radius[i]
        rj = radius[j]
        ux = z[3 * j] - z[3 * i]
        uy = z[3 * j + 1] - z[3 * i + 1]
        s = ri + rj
        r2 = ux * ux + uy * uy
        if r2 >= s * s:
            xi[pc] = 0.0
            continue
        rr = np.sqrt(r2)
        d = s - rr
        nx = ux / rr
        ny = uy / rr
        tx = -ny
        ty = nx
        k_eff = series(k[i], k[j])
        r_eff = reduced_radius(ri, rj)
        c = hertz_pair_constant(k[i], k[j], ri, rj)
        sd = np.sqrt(d)
        fn = hertz_force(c, d)
        dfn = hertz_pair_stiffness(c, sd)
        ft = 0.0
        dft_dd = 0.0
        dft_ds = 0.0
        dsx = 0.0
        dsy = 0.0
        if mu > 0.0:
            # the increment's relative displacement of j from i, and its slip along t
            wx = ux - (z0[3 * j] - z0[3 * i])
            wy = uy - (z0[3 * j + 1] - z0[3 * i + 1])
            slip = -(wx * tx + wy * ty) + z[3 * i + 2] + z[3 * j + 2]
            kt = tangential_stiffness(kt_ratio, k_eff, r_eff, d, mindlin)
            x = xi0[pc] + slip
            xi[pc], ft, dft_dd, dft_ds, slides = return_map(x, kt, mu * fn, mu, dfn, soft, d, mindlin)
            sliding += slides
            # d slip / d u (u = p_j - p_i): -t, and t turns with n
            g = 1.0 - (wx * nx + wy * ny) / rr
            dsx = -tx * g
            dsy = -ty * g
            li = ri - 0.5 * d
            lj = rj - 0.5 * d
            r[3 * i + 2] += li * ft / ri
            r[3 * j + 2] += lj * ft / rj
        fx = -fn * nx + ft * tx
        fy = -fn * ny + ft * ty
        r[3 * i] += fx
        r[3 * i + 1] += fy
        r[3 * j] -= fx
        r[3 * j + 1] -= fy
        if not want_jac:
            continue
        # d ft / d u with d d / d u = -n
        gx = -dft_dd * nx + dft_ds * dsx
        gy = -dft_dd * ny + dft_ds * dsy
        # d F_i / d u = dfn n n^T - (fn / r) t t^T + t g^T - (ft / r) n t^T
        a00 = dfn * nx * nx - fn / rr * tx * tx + tx * gx - ft / rr * nx * tx
        a01 = dfn * nx * ny - fn / rr * tx * ty + tx * gy - ft / rr * nx * ty
        a10 = dfn * ny * nx - fn / rr * ty * tx + ty * gx - ft / rr * ny * tx
        a11 = dfn * ny * ny - fn / rr * ty * ty + ty * gy - ft / rr * ny * ty
        # d F_i / d phi_i = d F_i / d phi_j = t dft_ds
        bx = tx * dft_ds
        by = ty * dft_ds
        for side in range(2):
            row = 3 * i if side == 0 else 3 * j
            sg_row = 1.0 if side == 0 else -1.0
            # u = p_j - p_i: d/dp_j = d/du, d/dp_i = -d/du
            nnz = _put(jac, rows, cols, vals, nnz, dense, row, 3 * j, sg_row * a00)
            nnz = _put(jac, rows, cols, vals, nnz, dense, row, 3 * j + 1, sg_row * a01)
            nnz = _put(jac, rows, cols, vals, nnz, dense, row + 1, 3 * j, sg_row * a10)
            nnz = _put(jac, rows, cols, vals, nnz, dense, row + 1, 3 * j + 1, sg_row * a11)
            nnz = _put(jac, rows, cols, vals, nnz, dense, row, 3 * i, -(sg_row * a00))
            nnz = _put(jac, rows, cols, vals, nnz, dense, row, 3 * i + 1, -(sg_row * a01))
            nnz = _put(jac, rows, cols, vals, nnz, dense, row + 1, 3 * i, -(sg_row * a10))
            nnz = _put(jac, rows, cols, vals, nnz, dense, row + 1, 3 * i + 1, -(sg_row * a11))
            nnz = _put(jac, rows, cols, vals, nnz, dense, row, 3 * i + 2, sg_row * bx)
            nnz = _put(jac, rows, cols, vals, nnz, dense, row, 3 * j + 2, sg_row * bx)
            nnz = _put(jac, rows, cols, vals, nnz, dense, row + 1, 3 * i + 2, sg_row * by)
            nnz = _put(jac, rows, cols, vals, nnz, dense, row + 1, 3 * j + 2, sg_row * by)
        if mu > 0.0:
            # torque / R rows: d(l ft) = l d ft + ft d l, l = R - d/2, d d / d u = -n
            for side in range(2):
                who = i if side == 0 else j
                lev = (radius[who] - 0.5 * d) / radius[who]
                half = 0.5 * ft / radius[who]
                row = 3 * who + 2
                cx = lev * gx + half * nx
                cy = lev * gy + half * ny
                nnz = _put(jac, rows, cols, vals, nnz, dense, row, 3 * j, cx)
                nnz = _put(jac, rows, cols, vals, nnz, dense, row, 3 * j + 1, cy)
                nnz = _put(jac, rows, cols, vals, nnz, dense, row, 3 * i, -(cx))
                nnz = _put(jac, rows, cols, vals, nnz, dense, row, 3 * i + 1, -(cy))
                nnz = _put(jac, rows, cols, vals, nnz, dense, row, 3 * i + 2, lev * dft_ds)
                nnz = _put(jac, rows, cols, vals, nnz, dense, row, 3 * j + 2, lev * dft_ds)
    wall = z[3 * n]
    for i in range(n):
        if not active[i]:
            continue
        ri = radius[i]
        x = z[3 * i]
        y = z[3 * i + 1]
        for w in range(4):
            d, nx, ny = wall_overlap(w, ri, x, y, width, wall)
            if d <= 0.0:
                xiw[i, w] = 0.0
                continue
            tx = -ny
            ty = nx
            c = hertz_wall_constant(k[i], ri)
            sd = np.sqrt(d)
            fn = hertz_force(c, d)
            dfn = hertz_wall_stiffness(k[i], np.sqrt(ri), sd)
            ft = 0.0
            dft_dd = 0.0
            dft_ds = 0.0
            if mu_wall > 0.0:
                # the walls do not move along their own tangent
                slip = (x - z0[3 * i]) * tx + (y - z0[3 * i + 1]) * ty + z[3 * i + 2]
                kt = tangential_stiffness(kt_ratio, k[i], ri, d, mindlin)
                xt = xiw0[i, w] + slip
                xiw[i, w], ft, dft_dd, dft_ds, slides = return_map(xt, kt, mu_wall * fn, mu_wall, dfn, soft, d,
                                                                   mindlin)
                sliding += slides
                r[3 * i + 2] += ft
            r[3 * i] += -fn * nx + ft * tx
            r[3 * i + 1] += -fn * ny + ft * ty
            if w == 3:
                r[3 * n] += fn
            if not want_jac:
                continue
            # d d / d p_i = n, d d / d wall = -1 (the top wall only), d slip / d p_i = t
            gx = dft_dd * nx + dft_ds * tx
            gy = dft_dd * ny + dft_ds * ty
            nnz = _put(jac, rows, cols, vals, nnz, dense, 3 * i, 3 * i, -dfn * nx * nx + tx * gx)
            nnz = _put(jac, rows, cols, vals, nnz, dense, 3 * i, 3 * i + 1, -dfn * nx * ny + tx * gy)
            nnz = _put(jac, rows, cols, vals, nnz, dense, 3 * i + 1, 3 * i, -dfn * ny * nx + ty * gx)
            nnz = _put(jac, rows, cols, vals, nnz, dense, 3 * i + 1, 3 * i + 1, -dfn * ny * ny + ty * gy)
            nnz = _put(jac, rows, cols, vals, nnz, dense, 3 * i, 3 * i + 2, tx * dft_ds)
            nnz = _put(jac, rows, cols, vals, nnz, dense, 3 * i + 1, 3 * i + 2, ty * dft_ds)
            nnz = _put(jac, rows, cols, vals, nnz, dense, 3 * i + 2, 3 * i, gx)
            nnz = _put(jac, rows, cols, vals, nnz, dense, 3 * i + 2, 3 * i + 1, gy)
            nnz = _put(jac, rows, cols, vals, nnz, dense, 3 * i + 2, 3 * i + 2, dft_ds)
            if w == 3:
                nnz = _put(jac, rows, cols, vals, nnz, dense, 3 * i, 3 * n, dfn * nx - tx * dft_dd)
                nnz = _put(jac, rows, cols, vals, nnz, dense, 3 * i + 1, 3 * n, dfn * ny - ty * dft_dd)
                nnz = _put(jac, rows, cols, vals, nnz, dense, 3 * i + 2, 3 * n, -dft_dd)
                nnz = _put(jac, rows, cols, vals, nnz, dense, 3 * n, 3 * i, dfn * nx)
                nnz = _put(jac, rows, cols, vals, nnz, dense, 3 * n, 3 * i + 1, dfn * ny)
                nnz = _put(jac, rows, cols, vals, nnz, dense, 3 * n, 3 * n, -dfn)
    return sliding, nnz
