"""Sensitivities of a converged equilibrium to every particle's modulus, by the adjoint.

At an equilibrium the net force F(q, k) on every degree of freedom vanishes, and its Jacobian in
q is minus the energy's Hessian H. Moving a modulus moves the state by dq/dk = H^-1 dF/dk, so the
derivative of any quantity O(q, k) is

    dO/dk_p = dO/dk_p (at fixed q) + lambda . dF/dk_p,      H lambda = dO/dq,

one more linear solve for every quantity, whatever the number of particles. k_p is the
particle's own modulus (units of k_soft: soft 1, stiff k_ratio); it enters a pair through
k_eff = k_i k_j / (k_i + k_j) and a wall through k_i (granforce.dem.forces).

The derivative holds while the contact network stays as it is: a contact that opens or closes
under a small change of k makes O kinked there, and the derivative is the one-sided slope of the
current network (``near_opening`` lists the contacts within a hair of opening).
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np

# a contact whose overlap is below this fraction of its disk's radius is about to open
OPENING = 1e-9
# contacts whose forces agree to this relative difference tie for a particle's largest
TIE = 1e-9

_WALLS = {-1: "left", -2: "right", -3: "bottom", -4: "top"}


@dataclass(frozen=True, eq=False)
class StateContacts:
    """Every contact of one state with what its derivatives need. ``j`` is a particle or a wall
    code (-1 left, -2 right, -3 bottom, -4 top)."""

    i: np.ndarray
    j: np.ndarray
    force: np.ndarray        # c d^1.5, units of k_soft D^2
    overlap: np.ndarray
    c: np.ndarray            # k_eff sqrt(R_eff)
    dc_dki: np.ndarray       # dc/dk_i
    dc_dkj: np.ndarray       # dc/dk_j (0 for a wall)
    grad_d: np.ndarray       # (m, 5): d(overlap)/d of the dofs in ``dofs``
    dofs: np.ndarray         # (m, 5): x_i, y_i, x_j, y_j, Y_wall (-1 where not involved)
    push: np.ndarray         # (m, 5): the contact's force on each of those dofs per unit force


def state_contacts(scene, k: np.ndarray, q: np.ndarray) -> StateContacts:
    """The contacts of a state: pairs from a k-d tree (O(N log N)), walls checked per particle."""
    from scipy.spatial import cKDTree

    n = scene.n
    x, y, wall = q[0:2 * n:2], q[1:2 * n:2], q[2 * n]
    r = scene.radius
    act = np.flatnonzero(scene.active)
    tree = cKDTree(np.column_stack([x[act], y[act]]))
    cand = tree.query_pairs(2.0 * r.max(), output_type="ndarray")
    i, j = act[cand[:, 0]], act[cand[:, 1]]
    swap = i > j
    i, j = np.where(swap, j, i), np.where(swap, i, j)
    dx, dy = x[j] - x[i], y[j] - y[i]
    dist = np.hypot(dx, dy)
    d = r[i] + r[j] - dist
    keep = d > 0
    i, j, dx, dy, dist, d = i[keep], j[keep], dx[keep], dy[keep], dist[keep], d[keep]
    nx, ny = dx / dist, dy / dist
    r_eff = r[i] * r[j] / (r[i] + r[j])
    k_eff = k[i] * k[j] / (k[i] + k[j])
    c = k_eff * np.sqrt(r_eff)
    m = i.size
    pair = dict(i=i, j=j, overlap=d, c=c, dc_dki=np.sqrt(r_eff) * (k[j] / (k[i] + k[j])) ** 2,
                dc_dkj=np.sqrt(r_eff) * (k[i] / (k[i] + k[j])) ** 2,
                grad_d=np.column_stack([nx, ny, -nx, -ny, np.zeros(m)]),
                dofs=np.column_stack([2 * i, 2 * i + 1, 2 * j, 2 * j + 1, np.full(m, -1)]),
                push=np.column_stack([-nx, -ny, nx, ny, np.zeros(m)]))
    parts = [pair]
    for code, (d_w, grad, push) in {
        -1: (r - x, (-1.0, 0.0, 0.0), (1.0, 0.0, 0.0)),
        -2: (x + r - scene.width, (1.0, 0.0, 0.0), (-1.0, 0.0, 0.0)),
        -3: (r - y, (0.0, -1.0, 0.0), (0.0, 1.0, 0.0)),
        -4: (y + r - wall, (0.0, 1.0, -1.0), (0.0, -1.0, 1.0)),
    }.items():
        w = np.flatnonzero(scene.active & (d_w > 0))
        mw = w.size
        z = np.zeros(mw)
        parts.append(dict(
            i=w, j=np.full(mw, code), overlap=d_w[w], c=k[w] * np.sqrt(r[w]), dc_dki=np.sqrt(r[w]), dc_dkj=z,
            grad_d=np.column_stack([z + grad[0], z + grad[1], z, z, z + grad[2]]),
            dofs=np.column_stack([2 * w, 2 * w + 1, np.full(mw, -1), np.full(mw, -1),
                                  np.full(mw, 2 * n if code == -4 else -1)]),
            push=np.column_stack([z + push[0], z + push[1], z, z, z + push[2]])))
    cat = {key: np.concatenate([p[key] for p in parts]) for key in parts[0]}
    force = cat["c"] * cat["overlap"] ** 1.5
    return StateContacts(cat["i"], cat["j"], force, cat["overlap"], cat["c"], cat["dc_dki"], cat["dc_dkj"],
                         cat["grad_d"], cat["dofs"].astype(np.int64), cat["push"])


@dataclass(frozen=True)
class Gradient:
    """A quantity's value and its partial derivatives at fixed state (``dq``) and at fixed moduli
    (``dk``), or ``reason`` where it has none."""

    value: float
    dq: np.ndarray | None
    dk: np.ndarray | None
    reason: str = ""


def contact_gradients(sc: StateContacts, rows: np.ndarray, n_dof: int, n: int):
    """(dq (len(rows), n_dof), dk (len(rows), n)) of the listed contacts' forces."""
    dq = np.zeros((rows.size, n_dof))
    dk = np.zeros((rows.size, n))
    for a, c in enumerate(rows):
        slope = 1.5 * sc.c[c] * np.sqrt(sc.overlap[c])
        for col in range(5):
            dof = sc.dofs[c, col]
            if dof >= 0:
                dq[a, dof] += slope * sc.grad_d[c, col]
        dk[a, sc.i[c]] += sc.dc_dki[c] * sc.overlap[c] ** 1.5
        if sc.j[c] >= 0:
            dk[a, sc.j[c]] += sc.dc_dkj[c] * sc.overlap[c] ** 1.5
    return dq, dk


def quantity_gradient(spec, scene, sc: StateContacts, f_in: float) -> Gradient:
    """The value of an objective spec (granforce.design.objectives.ObjectiveSpec) of one state and
    its partial derivatives; counts, flips and powers have none in k."""
    n, n_dof = scene.n, scene.n_dof
    if spec.kind in ("count", "flips"):
        return Gradient(np.nan, None, None, f"a {spec.kind} does not change with a modulus until a particle flips")
    if spec.kind == "power":
        return Gradient(np.nan, None, None, "the holding power's derivative is not implemented")
    if spec.kind == "force":
        code = {v: k for k, v in _WALLS.items()}[spec.wall]
        values, dqs, dks = [], [], []
        for p in spec.particles:
            rows = np.flatnonzero((sc.i == p) & (sc.j == code))
            if rows.size == 0:
                return Gradient(0.0, None, None, f"particle {p + 1} has lost its contact with the {spec.wall} wall")
            dq, dk = contact_gradients(sc, rows, n_dof, n)
            values.append(sc.force[rows[0]] / f_in)
            dqs.append(dq[0] / f_in)
            dks.append(dk[0] / f_in)
        values = np.array(values)
        g = float(np.prod(values) ** (1.0 / values.size))
        weights = g / (values.size * values)   # d(geometric mean) / d(each value)
        return Gradient(g, weights @ np.array(dqs), weights @ np.array(dks))
    # contact: each particle's largest (or summed) contact force, the largest over the particles
    per = []
    for p in spec.particles:
        rows = np.flatnonzero((sc.i == p) | (sc.j == p))
        if rows.size == 0:
            return Gradient(0.0, None, None, f"particle {p + 1} carries no force (a rattler)")
        dq, dk = contact_gradients(sc, rows, n_dof, n)
        forces = sc.force[rows]
        if spec.measure == "sum":
            per.append((forces.sum() / f_in, dq.sum(axis=0) / f_in, dk.sum(axis=0) / f_in, ""))
            continue
        order = np.argsort(-forces)
        tie = rows.size > 1 and forces[order[1]] >= forces[order[0]] * (1 - TIE)
        per.append((forces[order[0]] / f_in, dq[order[0]] / f_in, dk[order[0]] / f_in,
                    f"two contacts of particle {p + 1} tie for its largest force" if tie else ""))
    best = max(range(len(per)), key=lambda a: per[a][0])
    values = sorted((v[0] for v in per), reverse=True)
    if len(values) > 1 and values[1] >= values[0] * (1 - TIE):
        return Gradient(values[0], None, None, "two of the particles tie for the largest load")
    value, dq, dk, reason = per[best]
    return Gradient(float(value), None if reason else dq, None if reason else dk, reason)


def force_derivatives(sc: StateContacts, n_dof: int, n: int) -> np.ndarray:
    """dF/dk (n_dof, n) at fixed state: each contact's force scales with its c."""
    out = np.zeros((n_dof, n))
    scale = sc.overlap ** 1.5
    for col in range(5):
        dof = sc.dofs[:, col]
        use = dof >= 0
        np.add.at(out, (dof[use], sc.i[use]), sc.push[use, col] * sc.dc_dki[use] * scale[use])
        pair = use & (sc.j >= 0)
        np.add.at(out, (dof[pair], sc.j[pair]), sc.push[pair, col] * sc.dc_dkj[pair] * scale[pair])
    return out


@dataclass(frozen=True)
class Sensitivity:
    value: float
    dk: np.ndarray              # (n,) dO/dk_p; NaN where ``reasons`` says why
    reasons: dict               # 0-based particle -> why its derivative is not a number
    reason: str                 # why none is (the quantity has no derivative), or ""
    near_opening: list          # (i, j) contacts about to open: the derivative is one-sided there


def hessian(scene, k: np.ndarray, q: np.ndarray):
    """The energy's Hessian at q with moduli k, sparse (scipy CSR), from the large packings'
    sparse kernel (granforce.dem.linalg.sparse_hessian): O(N), where a dense matrix of 4,001 disks
    would be half a gigabyte. Its values are the band's (tests/test_sparse_newton.py)."""
    from scipy import sparse

    from granforce.dem.static.large import SparsePacking

    pk = SparsePacking(scene, np.ascontiguousarray(k, dtype=float))
    q = np.ascontiguousarray(q, dtype=float)
    if not pk.rebuild(q):
        raise ValueError("the state's candidate list overflowed: disks far inside each other")
    pk.evaluate(q, np.zeros(scene.n_dof))
    upper = pk.pattern.matrix(pk.data)
    return (upper + sparse.triu(upper, 1).T).tocsr()


def forceless(scene, sc: StateContacts) -> tuple[np.ndarray, np.ndarray]:
    """(rattlers, single): the active particles with no contact, and those with one contact and
    no point load on them. A single contact carries no force in equilibrium (nothing balances
    it), but the disk can turn about it at no cost: a zero mode that makes the Hessian singular
    (one such disk in a 1,000-disk pack file made every state's derivative NaN)."""
    n = scene.n
    count = np.zeros(n, np.int64)
    np.add.at(count, sc.i, 1)
    np.add.at(count, sc.j[sc.j >= 0], 1)
    pressed = np.any(np.asarray(scene.points) != 0.0, axis=1)
    rattlers = np.flatnonzero(scene.active & (count == 0))
    single = np.flatnonzero(scene.active & (count == 1) & ~pressed)
    return rattlers, single


def carrying(scene, k: np.ndarray, q: np.ndarray):
    """(scene, contacts, rattlers, single) for the adjoint: where disks are held by a single
    contact, the scene without them. Their contact's force is zero in the exact equilibrium and
    round-off in the solved one, and so is its Hertz stiffness (sqrt of the overlap): kept, a
    pinned disk would hold its neighbour by that spring, 3e-4 off the finite differences on a
    150-disk pack file; dropped, the neighbour moves as the re-solved states' does. Dropping one
    can leave its neighbour with a single contact, which then carries no force either: repeated
    until none is left."""
    from dataclasses import replace

    sc = state_contacts(scene, k, q)
    rattlers, single = forceless(scene, sc)
    dropped = single
    while single.size:
        active = scene.active.copy()
        active[single] = False
        scene = replace(scene, active=active)
        sc = state_contacts(scene, k, q)
        rattlers, single = forceless(scene, sc)
        dropped = np.r_[dropped, single]
    return scene, sc, rattlers, dropped


def sensitivity(scene, k: np.ndarray, q: np.ndarray, spec) -> Sensitivity:
    """dO/dk_p of a converged state q with moduli k (units of k_soft) for objective ``spec``."""
    from scipy.sparse.linalg import splu

    n, n_dof = scene.n, scene.n_dof
    vacancies = np.flatnonzero(~scene.active)
    f_in = float(getattr(scene, "f_in", scene.load))
    scene, sc, rattlers, single = carrying(scene, k, q)
    grad = quantity_gradient(spec, scene, sc, f_in)
    if grad.dq is None:
        return Sensitivity(grad.value, np.full(n, np.nan), {}, grad.reason, [])
    free = np.ones(n_dof, bool)
    for p in np.r_[rattlers, np.flatnonzero(~scene.active)].astype(int):
        free[[2 * p, 2 * p + 1]] = False
    h = hessian(scene, k, q)[free][:, free].tocsc()
    lam = np.zeros(n_dof)
    try:
        lam[free] = splu(h).solve(grad.dq[free])
    except RuntimeError:   # SuperLU: exactly singular
        # a disk held by a single frictionless contact turns freely about it: the state has a
        # zero mode, and a derivative of it along that mode has no first-order value
        return Sensitivity(grad.value, np.full(n, np.nan), {},
                           "the Hessian is singular at this state (a disk free to move along a zero mode, "
                           "for example one held by a single contact): no first-order derivative", [])
    dk = grad.dk + lam @ force_derivatives(sc, n_dof, n)
    reasons = {}
    for p in rattlers:
        dk[p] = np.nan
        reasons[int(p)] = "a rattler: it carries no force, so its modulus enters nothing"
    for p in single:
        dk[p] = np.nan
        reasons[int(p)] = "held by a single contact, which carries no force in equilibrium: its modulus enters nothing"
    for p in vacancies:
        dk[p] = np.nan
        reasons[int(p)] = "a vacancy"
    opening = sc.overlap < OPENING * scene.radius[sc.i]
    near = [(int(a), int(b)) for a, b in zip(sc.i[opening], sc.j[opening])]
    return Sensitivity(grad.value, dk, reasons, "", near)
