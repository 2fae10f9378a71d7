"""A LAMMPS model of a composed frictional scene with a fixed top (granforce.dem.composed.friction),
for checking it from outside: a box of fixed size (side walls or a periodic x), the linear or
the harmonic law, a linear-history Coulomb spring at every contact.

Nothing in granforce imports this module (LAMMPS is a test extra). Written from docs/scenes.md
and docs/solver.md, not from granforce's kernels:

* one atom type per disk, so that every pair has its own ``pair_coeff``: ``pair_style granular``
  ``hooke k_n 0 damping velocity tangential linear_history k_t 0 mu`` with k_n the law's pair
  stiffness (linear: k_ij = k_i k_j / (k_i + k_j); harmonic: k_ij / (R_i + R_j)^2) and
  k_t = kt_ratio k_n;
* walls: ``fix wall/gran`` per disk with its own k_n (linear: k_i; harmonic: k_i / R_i^2), the
  floor and the lid each a fix of its own (``yplane``), the side walls one (``xplane``) unless x is
  periodic;
* ``fix nve/sphere disc``, ``fix viscous`` and ``viscous/sphere`` B = 0.5 (tests/lammps_dem.py's
  integrator), unit masses, dt = granforce's md step for the scene;
* the protocol: every disk at rest at the scene's start, every spring unstretched, relaxed
  until every force and torque / R, and every drag force and torque / R (at rest), is below tol
  (fix halt every ``check_every`` steps).
"""
from __future__ import annotations

import numpy as np

from granforce.dem.relax.md import DRAG
from tests.lammps_dem import _num, import_lammps, residual_commands


def _pair_k(scene, k, i, j) -> float:
    kij = k[i] * k[j] / (k[i] + k[j])
    if scene.laws.normal == "harmonic":
        return kij / (scene.radius[i] + scene.radius[j]) ** 2
    return kij


def _wall_k(scene, k, i) -> float:
    return k[i] / scene.radius[i] ** 2 if scene.laws.normal == "harmonic" else k[i]


def _law(kn: float, friction, mu: float) -> str:
    return (f"hooke {_num(kn)} 0 damping velocity tangential linear_history {_num(friction.kt_ratio * kn)} 0 "
            f"{_num(mu)}")


def lammps_box(scene, k, friction, tol: float, max_steps: int = 2_000_000, check_every: int = 1) -> dict:
    """The relaxed box in LAMMPS: {"q": positions (2n,), "floor": the bottom particles' floor
    forces, "converged": bool, "steps": md steps}."""
    from lammps import LMP_STYLE_ATOM, LMP_TYPE_ARRAY

    from granforce.dem.composed.friction import md_step
    from granforce.dem.composed.static import force_scale

    if scene.free_top or scene.laws.normal == "hertz" or friction.mindlin or scene.laws.pair_rule != "series":
        raise ValueError("this model is a fixed box with the linear or harmonic law, series pairs, linear history")
    if np.any(scene.points != 0):
        raise ValueError("point loads are not modelled here")
    lammps = import_lammps()
    k = np.asarray(k, dtype=float)
    disks = np.flatnonzero(scene.active)
    n = len(disks)
    dt = md_step(scene, k)
    x, y = scene.positions[0::2], scene.positions[1::2]
    lmp = lammps(cmdargs=["-log", "none", "-screen", "none", "-nocite"])
    margin = 2.0
    xlo, xhi = (0.0, scene.width) if scene.periodic else (-margin, scene.width + margin)
    c = ["units lj", "dimension 2", "atom_style sphere", f"boundary {'p' if scene.periodic else 'f'} f p",
         "atom_modify map array sort 0 0.0", "comm_modify vel yes",
         f"region box block {_num(xlo)} {_num(xhi)} {-margin} {_num(scene.height + margin)} -0.5 0.5",
         f"create_box {n} box"]
    for t, i in enumerate(disks, start=1):
        c.append(f"create_atoms {t} single {_num(x[i])} {_num(y[i])} 0.0")
    for t, i in enumerate(disks, start=1):
        c += [f"set atom {t} diameter {_num(2 * scene.radius[i])}", f"set atom {t} mass 1.0", f"group g{t} type {t}"]
    c.append("pair_style granular")
    for a, i in enumerate(disks, start=1):
        for b, j in enumerate(disks, start=1):
            if b >= a:
                c.append(f"pair_coeff {a} {b} {_law(_pair_k(scene, k, i, j), friction, friction.mu)}")
    c += ["neighbor 0.3 bin", "neigh_modify delay 0 every 1 check yes", f"timestep {_num(dt)}"]
    floor = []
    for t, i in enumerate(disks, start=1):
        law = _law(_wall_k(scene, k, i), friction, friction.mu_wall)
        if not scene.periodic:
            c.append(f"fix wx{t} g{t} wall/gran granular {law} xplane 0.0 {_num(scene.width)}")
        c += [f"fix wf{t} g{t} wall/gran granular {law} yplane 0.0 NULL contacts",
              f"fix wl{t} g{t} wall/gran granular {law} yplane NULL {_num(scene.height)}"]
        floor.append(f"wf{t}")
    c += ["fix move all nve/sphere disc", f"fix drag all viscous {_num(DRAG)}",
          "variable spindrag atom 0.5*mass*radius^2", f"fix spin all viscous/sphere {_num(DRAG)} scale v_spindrag",
          "fix flat all enforce2d", *residual_commands(DRAG, dt),
          # at rest too (granforce.dem.composed.friction): every drag force and torque / R below tol
          f"variable dvx atom {_num(DRAG)}*mass*abs(vx)", f"variable dvy atom {_num(DRAG)}*mass*abs(vy)",
          f"variable dw atom {_num(DRAG)}*v_spindrag*abs(c_spin[1])/radius",
          "variable dxy atom ternary(v_dvx>v_dvy,v_dvx,v_dvy)", "variable dall atom ternary(v_dxy>v_dw,v_dxy,v_dw)",
          "compute dmax all reduce max v_dall", "variable rest equal ternary(c_dmax>v_res,c_dmax,v_res)"]
    for line in c:
        lmp.command(line)
    tol_abs = tol * force_scale(scene, k)
    lmp.command(f"fix stop all halt {int(check_every)} v_rest < {_num(tol_abs)} error continue message no")
    lmp.command(f"run {int(max_steps)} pre yes post no")
    steps = int(lmp.get_thermo("step"))
    res = float(lmp.extract_variable("rest"))
    ids = np.asarray(lmp.numpy.extract_atom("id"))[:n]
    pos = np.asarray(lmp.numpy.extract_atom("x"))[:n]
    q = scene.positions.copy()
    q[2 * disks[ids - 1]] = pos[:, 0]
    q[2 * disks[ids - 1] + 1] = pos[:, 1]
    fy = np.zeros(scene.n)
    for t, fix in enumerate(floor, start=1):
        arr = np.asarray(lmp.numpy.extract_fix(fix, LMP_STYLE_ATOM, LMP_TYPE_ARRAY))[:n]
        mine = ids == t
        fy[disks[ids[mine] - 1]] += arr[mine, 2]
    lmp.close()
    # the floor forces in the law's units, as a box reports them (no F_i to divide by)
    return {"q": q, "floor": fy[scene.bottom], "converged": res < tol_abs, "steps": steps,
            "residual": res / force_scale(scene, k)}
