"""The composed scene's kernels: every frictionless combination of a contact law (hertz,
harmonic, linear), a pair-stiffness rule, walls or a periodic x, and a free or fixed top wall,
for disks of any sizes (docs/scenes.md, "One scene model").

They branch per contact on the law and the boundary, which the specialised kernels
(granforce.dem.forces, granforce.dem.periodic.kernels) never do: a scene the core has a
specialisation for keeps it and its bits (granforce.dem.core), and these serve every other.

q holds (x_0, y_0, ..., x_{n-1}, y_{n-1}) and, under a free top, the top wall's y last. Walls
are visited left, right, bottom, top (granforce.dem.geometry.boundary's order and codes).
"""
from __future__ import annotations

import numpy as np

from granforce.dem.geometry.boundary import BOTTOM, LEFT, RIGHT, TOP
from granforce.dem.jit import inlined_kernel, kernel
from granforce.dem.laws.normal import pair_law, pair_stiffness, wall_law

# The candidate list holds every pair within (R_i + R_j)(1 + SKIN); it stays valid while no disk
# has moved more than SKIN R_min since it was built, since two disks that each moved less than
# half the narrowest listed gap cannot have closed a gap that was not listed.
SKIN = 0.3


@inlined_kernel
def separation(q, i, j, periodic, width):
    dx = q[2 * j] - q[2 * i]
    if periodic:
        dx -= np.rint(dx / width) * width
    dy = q[2 * j + 1] - q[2 * i + 1]
    return dx, dy


@inlined_kernel
def _top(q, n, free_top, height):
    if free_top:
        return q[2 * n]
    return height


@inlined_kernel
def wall_overlap(w, ri, x, y, width, top):
    if w == LEFT:
        return ri - x
    if w == RIGHT:
        return x + ri - width
    if w == BOTTOM:
        return ri - y
    return y + ri - top


@inlined_kernel
def _pair_contact(q, i, j, k, key, radius, law, rule, periodic, width):
    """(overlap d, dx, dy, r, force, energy, dF/dd) of pair (i, j); d <= 0 where apart (the
    rest then unset)."""
    dx, dy = separation(q, i, j, periodic, width)
    s = radius[i] + radius[j]
    r2 = dx * dx + dy * dy
    if r2 >= s * s:
        return -1.0, dx, dy, 0.0, 0.0, 0.0, 0.0
    r = np.sqrt(r2)
    fm, e, kn = pair_law(law, pair_stiffness(key[i], key[j], k[i], k[j], rule), radius[i], radius[j], s - r)
    return s - r, dx, dy, r, fm, e, kn


@inlined_kernel
def walls_of(periodic):
    """The first wall a disk can meet: left under side walls, bottom under a periodic x."""
    return BOTTOM if periodic else LEFT


@kernel
def build_pairs(q, radius, active, periodic, width, pairs, ref):
    """Candidate pairs (i < j) into ``pairs``; returns their count (more than its rows: rebuild
    with more). ``ref`` records the positions the list was built at."""
    n = radius.size
    count = 0
    for a in range(ref.size):
        ref[a] = q[a]
    for i in range(n):
        if not active[i]:
            continue
        for j in range(i + 1, n):
            if not active[j]:
                continue
            dx, dy = separation(q, i, j, periodic, width)
            cut = (radius[i] + radius[j]) * (1.0 + SKIN)
            if dx * dx + dy * dy < cut * cut:
                if count < pairs.shape[0]:
                    pairs[count, 0] = i
                    pairs[count, 1] = j
                count += 1
    return count


@kernel
def list_stale(q, ref, radius, active, periodic, width):
    """True once a disk has moved more than SKIN R_min since the list was built."""
    limit = SKIN * np.min(radius)
    for i in range(radius.size):
        if not active[i]:
            continue
        dx = q[2 * i] - ref[2 * i]
        if periodic:
            dx -= np.rint(dx / width) * width
        dy = q[2 * i + 1] - ref[2 * i + 1]
        if dx * dx + dy * dy > limit * limit:
            return True
    return False


@kernel
def forces(q, f, k, key, radius, active, pairs, n_pairs, law, rule, periodic, width, free_top, height, fext):
    """f = -dE/dq (external forces included); returns the energy, -fext . q included."""
    n = radius.size
    energy = 0.0
    for a in range(q.size):
        f[a] = fext[a]
        energy -= fext[a] * q[a]
    top = _top(q, n, free_top, height)
    for c in range(n_pairs):
        i = pairs[c, 0]
        j = pairs[c, 1]
        d, dx, dy, r, fm, e, _ = _pair_contact(q, i, j, k, key, radius, law, rule, periodic, width)
        if d > 0.0:
            energy += e
            fx = fm * dx / r
            fy = fm * dy / r
            f[2 * i] -= fx
            f[2 * i + 1] -= fy
            f[2 * j] += fx
            f[2 * j + 1] += fy
    for i in range(n):
        if not active[i]:
            continue
        ri = radius[i]
        x = q[2 * i]
        y = q[2 * i + 1]
        for w in range(walls_of(periodic), 4):
            d = wall_overlap(w, ri, x, y, width, top)
            if d > 0.0:
                fm, e, _ = wall_law(law, k[i], ri, d)
                energy += e
                if w == LEFT:
                    f[2 * i] += fm
                elif w == RIGHT:
                    f[2 * i] -= fm
                elif w == BOTTOM:
                    f[2 * i + 1] += fm
                else:
                    f[2 * i + 1] -= fm
                    if free_top:
                        f[2 * n] += fm
    return energy


@kernel
def hessian(q, H, k, key, radius, active, pairs, n_pairs, law, rule, periodic, width, free_top, height):
    """H = d2E/dq2, dense (the external forces are constant and add nothing)."""
    n = radius.size
    H[:, :] = 0.0
    top = _top(q, n, free_top, height)
    for c in range(n_pairs):
        i = pairs[c, 0]
        j = pairs[c, 1]
        d, dx, dy, r, fm, _, kn = _pair_contact(q, i, j, k, key, radius, law, rule, periodic, width)
        if d > 0.0:
            nx = dx / r
            ny = dy / r
            # E''(r) n n^T + E'(r) / r (I - n n^T), E' = -fm: a compressed contact softens sideways
            lat = -fm / r
            hxx = kn * nx * nx + lat * (1.0 - nx * nx)
            hyy = kn * ny * ny + lat * (1.0 - ny * ny)
            hxy = (kn - lat) * nx * ny
            for a, b, sign in ((2 * i, 2 * i, 1.0), (2 * j, 2 * j, 1.0), (2 * i, 2 * j, -1.0), (2 * j, 2 * i, -1.0)):
                H[a, b] += sign * hxx
                H[a + 1, b + 1] += sign * hyy
                H[a, b + 1] += sign * hxy
                H[a + 1, b] += sign * hxy
    for i in range(n):
        if not active[i]:
            continue
        ri = radius[i]
        x = q[2 * i]
        y = q[2 * i + 1]
        for w in range(walls_of(periodic), 4):
            d = wall_overlap(w, ri, x, y, width, top)
            if d > 0.0:
                _, _, kn = wall_law(law, k[i], ri, d)
                a = 2 * i if w < BOTTOM else 2 * i + 1
                H[a, a] += kn
                if w == TOP and free_top:
                    H[2 * n, 2 * n] += kn
                    H[a, 2 * n] -= kn
                    H[2 * n, a] -= kn


@kernel
def contact_list(q, k, key, radius, active, pairs, n_pairs, law, rule, periodic, width, free_top, height,
                 bi, bj, bf, bd):
    """Every contact of the state: bodies (a wall as its code -1 - w), normal force and overlap;
    returns the count (pairs first, in list order, then each disk's walls)."""
    n = radius.size
    top = _top(q, n, free_top, height)
    c = 0
    for p in range(n_pairs):
        i = pairs[p, 0]
        j = pairs[p, 1]
        d, _, _, _, fm, _, _ = _pair_contact(q, i, j, k, key, radius, law, rule, periodic, width)
        if d > 0.0:
            bi[c] = i
            bj[c] = j
            bf[c] = fm
            bd[c] = d
            c += 1
    for i in range(n):
        if not active[i]:
            continue
        for w in range(walls_of(periodic), 4):
            d = wall_overlap(w, radius[i], q[2 * i], q[2 * i + 1], width, top)
            if d > 0.0:
                fm, _, _ = wall_law(law, k[i], radius[i], d)
                bi[c] = i
                bj[c] = -1 - w
                bf[c] = fm
                bd[c] = d
                c += 1
    return c


@kernel
def fire(q, k, key, radius, active, pairs, ref, law, rule, periodic, width, free_top, height, fext, dofs,
         stop, max_steps, dt_md):
    """FIRE with unit masses and the parameters of the static-gate and vibration authors' code
    (their MD_functions.FIRE_VL), on the dofs flagged in ``dofs``, until max |F| < stop.
    Returns (steps, n_pairs, outcome): 0 converged, 1 step cap, 2 non-finite, 3 list overflow,
    5 stalled (their 2,000 steps of negative power in a row)."""
    m = q.size
    n_delay = 20
    n_neg_max = 2000
    dt_max = 10.0 * dt_md
    dt_min = 0.05 * dt_md
    a_start = 0.15
    v = np.zeros(m)
    f = np.empty(m)
    n_pairs = build_pairs(q, radius, active, periodic, width, pairs, ref)
    if n_pairs > pairs.shape[0]:
        return 0, n_pairs, 3
    forces(q, f, k, key, radius, active, pairs, n_pairs, law, rule, periodic, width, free_top, height, fext)
    for a in range(m):
        if not dofs[a]:
            f[a] = 0.0
    if np.max(np.abs(f)) < stop:
        return 0, n_pairs, 0
    alpha = a_start
    dt = dt_md
    n_pos = 0
    n_neg = 0
    for step in range(max_steps):
        power = 0.0
        for a in range(m):
            power += v[a] * f[a]
        if power > 0.0:
            n_pos += 1
            n_neg = 0
            if n_pos > n_delay:
                dt = min(1.1 * dt, dt_max)
                alpha *= 0.99
        else:
            n_pos = 0
            n_neg += 1
            if n_neg > n_neg_max:
                return step, n_pairs, 5
            if step >= n_delay:
                if 0.5 * dt > dt_min:
                    dt *= 0.5
                alpha = a_start
            for a in range(m):
                q[a] -= 0.5 * dt * v[a]
                v[a] = 0.0
        vv = 0.0
        ff = 0.0
        for a in range(m):
            v[a] += 0.5 * dt * f[a]
            vv += v[a] * v[a]
            ff += f[a] * f[a]
        mix = alpha * np.sqrt(vv) / np.sqrt(ff)
        for a in range(m):
            v[a] = (1.0 - alpha) * v[a] + mix * f[a]
            q[a] += dt * v[a]
        if list_stale(q, ref, radius, active, periodic, width):
            n_pairs = build_pairs(q, radius, active, periodic, width, pairs, ref)
            if n_pairs > pairs.shape[0]:
                return step, n_pairs, 3
        forces(q, f, k, key, radius, active, pairs, n_pairs, law, rule, periodic, width, free_top, height, fext)
        for a in range(m):
            if not dofs[a]:
                f[a] = 0.0
        res = np.max(np.abs(f))
        if not np.isfinite(res):
            return step + 1, n_pairs, 2
        if res < stop:
            return step + 1, n_pairs, 0
        for a in range(m):
            v[a] += 0.5 * dt * f[a]
    return max_steps, n_pairs, 1


@kernel
def output_force(q, k, key, radius, law, rule, periodic, width, free_top, height, a, b):
    """The normal force of one contact: disk a with wall code b (< 0), or disks a and b; 0 where
    they do not touch (an output that lost its contact)."""
    n = radius.size
    if b < 0:
        w = -1 - b
        d = wall_overlap(w, radius[a], q[2 * a], q[2 * a + 1], width, _top(q, n, free_top, height))
        if d <= 0.0:
            return 0.0
        fm, _, _ = wall_law(law, k[a], radius[a], d)
        return fm
    d, _, _, _, fm, _, _ = _pair_contact(q, a, b, k, key, radius, law, rule, periodic, width)
    return fm if d > 0.0 else 0.0


@kernel
def newton_dofs(H, dofs, n, periodic, use, solve):
    """Which dofs Newton moves: the free ones less each rattler's (a disk whose Hessian rows are
    zero: no contact), and under a periodic x the first moved disk's x (the shift's zero mode)."""
    for a in range(dofs.size):
        use[a] = dofs[a]
    for i in range(n):
        touching = False
        for b in range(H.shape[0]):
            if H[2 * i, b] != 0.0 or H[2 * i + 1, b] != 0.0:
                touching = True
                break
        if not touching:
            use[2 * i] = False
            use[2 * i + 1] = False
    for a in range(dofs.size):
        solve[a] = use[a]
    if periodic:
        for i in range(n):
            if use[2 * i]:
                solve[2 * i] = False
                break


@kernel
def cholesky_solve(H, idx, count, rhs, L, x):
    """Solve H[idx, idx] x = rhs[idx] by Cholesky into L; False where a pivot is not positive
    (the submatrix is not positive definite)."""
    for a in range(count):
        for b in range(a + 1):
            s = H[idx[a], idx[b]]
            for c in range(b):
                s -= L[a, c] * L[b, c]
            if a == b:
                if not s > 0.0:
                    return False
                L[a, a] = np.sqrt(s)
            else:
                L[a, b] = s / L[b, b]
    for a in range(count):
        s = rhs[idx[a]]
        for c in range(a):
            s -= L[a, c] * x[c]
        x[a] = s / L[a, a]
    for a in range(count - 1, -1, -1):
        s = x[a]
        for c in range(a + 1, count):
            s -= L[c, a] * x[c]
        x[a] = s / L[a, a]
    return True


@kernel
def newton(q, k, key, radius, active, pairs, ref, n_pairs, law, rule, periodic, width, free_top, height, fext, dofs,
           tol, max_iter):
    """Newton on the energy with residual-halving backtracking from q (in place). Returns
    (iterations, n_pairs, outcome, residual): outcome 0 converged, 1 iteration cap, 3 list
    overflow, 4 an indefinite Hessian (not a minimum's basin), 5 no descent step."""
    n = radius.size
    m = q.size
    f = np.empty(m)
    ft = np.empty(m)
    trial = np.empty(m)
    H = np.empty((m, m))
    L = np.empty((m, m))
    x = np.empty(m)
    use = np.empty(m, dtype=np.bool_)
    solve = np.empty(m, dtype=np.bool_)
    idx = np.empty(m, dtype=np.int64)
    forces(q, f, k, key, radius, active, pairs, n_pairs, law, rule, periodic, width, free_top, height, fext)
    res = 0.0
    for a in range(m):
        if dofs[a]:
            res = max(res, abs(f[a]))
    it = 0
    while True:
        if res < tol:
            return it, n_pairs, 0, res
        if it == max_iter:
            return it, n_pairs, 1, res
        hessian(q, H, k, key, radius, active, pairs, n_pairs, law, rule, periodic, width, free_top, height)
        newton_dofs(H, dofs, n, periodic, use, solve)
        count = 0
        for a in range(m):
            if solve[a]:
                idx[count] = a
                count += 1
        if not cholesky_solve(H, idx, count, f, L, x):
            return it, n_pairs, 4, res
        step = np.zeros(m)
        for c in range(count):
            step[idx[c]] = x[c]
        if periodic:
            shift = 0.0
            moved = 0
            for i in range(n):
                if use[2 * i]:
                    shift += step[2 * i]
                    moved += 1
            if moved:
                shift /= moved
                for i in range(n):
                    if use[2 * i]:
                        step[2 * i] -= shift
        scale = 1.0
        accepted = False
        new_res = res
        for _ in range(30):
            for a in range(m):
                trial[a] = q[a] + scale * step[a]
            if list_stale(trial, ref, radius, active, periodic, width):
                n_pairs = build_pairs(trial, radius, active, periodic, width, pairs, ref)
                if n_pairs > pairs.shape[0]:
                    return it, n_pairs, 3, res
            forces(trial, ft, k, key, radius, active, pairs, n_pairs, law, rule, periodic, width, free_top, height,
                   fext)
            new_res = 0.0
            for a in range(m):
                if dofs[a]:
                    new_res = max(new_res, abs(ft[a]))
            if new_res < res or new_res < tol:
                accepted = True
                break
            scale *= 0.5
        it += 1
        if not accepted:
            return it, n_pairs, 5, res
        for a in range(m):
            q[a] = trial[a]
            f[a] = ft[a]
        res = new_res
