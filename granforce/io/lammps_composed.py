"""A composed scene (docs/scenes.md, "One scene model") as a LAMMPS data file and input deck
(``granforce export --lammps`` of a composed scene): the same scene in LAMMPS's own terms.

* atoms: one per disk (atom ids the particle numbers without the vacancies), ``atom_style
  sphere`` in 2D, each disk's diameter and the density that gives it mass 1, the box the walls
  (x from 0 to the width, or the period of a periodic x; y from the floor to the top wall);
* atom types: one per distinct stiffness k (k / k_soft, ascending) under the linear and Hertz
  laws, one per distinct (k, radius) under the harmonic law (whose k_n = k_ij / (R_i + R_j)^2
  depends on the radii), so that every pair of disks has its own ``pair_coeff``;
* ``pair_style granular``: ``hooke k_n`` (linear: k_n = k_ij; harmonic: k_ij / (R_i + R_j)^2)
  or ``hertz k_ij`` (F = k_ij sqrt(R_eff) d^1.5), k_ij by the scene's pair rule (series
  k_i k_j / (k_i + k_j), or equal_same: k_i where k_i = k_j), no contact damping, and the
  tangential law: none (``linear_nohistory 0 0``), or granforce's Coulomb history spring
  (``linear_history kt_ratio k_n`` or Hertz's ``mindlin kt_ratio k_ij``, mu);
* walls: per type a ``fix wall/gran`` for each of the left and right walls (none under a
  periodic x, ``boundary p f p``), the floor and the top, the wall's k the disk's own (linear
  k_i, harmonic k_i / R_i^2, Hertz k_i sqrt(R_i)), mu_wall; each with ``contacts``, so that every
  disk's force on every wall can be read;
* frictionless: the data file holds granforce's solved static state, the input ends with ``run
  0`` (the forces, which balance) as the paper scene's does; a free top is held at its solved
  height (its load is in the header);
* with friction the state is where the path ends, so the data file holds the start of
  granforce.dem.composed.friction.relax (the scene's disks at rest, every spring unstretched)
  and the input is that relaxation: ``fix nve/sphere disc``, ``fix viscous`` and
  ``viscous/sphere`` B = 0.5, granforce's md step, a free top wall as a dummy atom that carries
  a ``region plane`` pushed by the load (tests/lammps_dem.py's), and ``fix halt`` where every
  force and torque / R, and every drag force and torque / R, is below the tolerance.

tests/test_export_composed_lammps.py runs the decks in LAMMPS.
"""
from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import numpy as np

from granforce.dem.composed.batch import law_force_unit
from granforce.dem.disks import format_number as _num
from granforce.errors import UserError

WALLS = ("left", "right", "floor", "top")
# granforce's units in LAMMPS's lj: k_soft = D = 1, mass 1 a disk
UNITS = "# granforce's units: lengths in D (the mean diameter), stiffness in k_soft, mass 1 per disk, forces in {f}"


@dataclass(frozen=True)
class ComposedTypes:
    """The atom types of one design on a composed scene: type t (1..T) holds the disks of the
    t-th distinct k (and, under the harmonic law, radius), ascending."""

    k: np.ndarray                 # (T,) each type's k / k_soft
    radius: np.ndarray | None     # (T,) each type's radius (harmonic), else None
    of_disk: np.ndarray           # (n,) every particle's type (0 at a vacancy)

    @classmethod
    def of(cls, scene, k) -> "ComposedTypes":
        k = np.asarray(k, float)
        harmonic = scene.laws.normal == "harmonic"
        active = np.flatnonzero(scene.active)
        key = [(float(k[i]), float(scene.radius[i]) if harmonic else 0.0) for i in active]
        kinds = sorted(set(key))
        index = {kind: t for t, kind in enumerate(kinds, 1)}
        of_disk = np.zeros(scene.n, np.int64)
        of_disk[active] = [index[kk] for kk in key]
        return cls(np.array([kk for kk, _ in kinds]), np.array([r for _, r in kinds]) if harmonic else None, of_disk)

    @property
    def count(self) -> int:
        return int(self.k.size)

    def describe(self, t: int) -> str:
        size = "" if self.radius is None else f", radius {_num(self.radius[t - 1])}"
        return f"type {t}: k {_num(self.k[t - 1])} k_soft{size}, {int((self.of_disk == t).sum())} disks"


def _style(scene) -> str:
    return "hertz" if scene.laws.normal == "hertz" else "hooke"


def pair_constant(scene, types: ComposedTypes, a: int, b: int) -> float:
    """The normal model's constant of types a and b: k_ij by the pair rule (linear, Hertz), or
    k_ij / (R_i + R_j)^2 (harmonic), as granforce.dem.laws.normal's pair_law has it."""
    ka, kb = float(types.k[a - 1]), float(types.k[b - 1])
    kij = ka if scene.laws.pair_rule == "equal_same" and ka == kb else ka * kb / (ka + kb)
    if scene.laws.normal == "harmonic":
        s = float(types.radius[a - 1]) + float(types.radius[b - 1])
        return kij / (s * s)
    return kij


def wall_constant(scene, types: ComposedTypes, t: int) -> float:
    """The wall's constant for type t: its k (linear, Hertz), k / R^2 (harmonic)."""
    kt = float(types.k[t - 1])
    if scene.laws.normal == "harmonic":
        r = float(types.radius[t - 1])
        return kt / (r * r)
    return kt


def _law(scene, kn: float, friction, mu: float) -> str:
    if friction is None:
        return f"{_style(scene)} {_num(kn)} 0 damping velocity tangential linear_nohistory 0 0"
    tangential = "mindlin" if friction.mindlin else "linear_history"
    return (f"{_style(scene)} {_num(kn)} 0 damping velocity tangential {tangential} {_num(friction.kt_ratio * kn)} 0 "
            f"{_num(mu)}")


def _law_comment(scene) -> str:
    rule = ("k_ij = k_i where k_i = k_j, else k_i k_j / (k_i + k_j)" if scene.laws.pair_rule == "equal_same"
            else "k_ij = k_i k_j / (k_i + k_j)")
    return {"linear": f"linear contacts: F = k_ij d (hooke k_ij), {rule}; a wall: F = k_i d",
            "harmonic": f"harmonic contacts: F = k_ij d / (R_i + R_j)^2 (hooke k_n = k_ij / (R_i + R_j)^2), {rule}; "
                        "a wall: F = k_i d / R_i^2",
            "hertz": f"Hertz contacts: F = k_ij sqrt(R_eff) d^1.5 (hertz k_ij), {rule}; a wall: F = k_i sqrt(R_i) "
                     "d^1.5"}[scene.laws.normal]


def _friction_comment(friction) -> str:
    if friction is None:
        return "frictionless, undamped (tangential linear_nohistory 0 0)"
    model = ("mindlin: k_t = kt_ratio k_ij sqrt(R_eff d)" if friction.mindlin
             else "linear_history: k_t = kt_ratio k_n")
    return (f"friction: a Coulomb history spring, mu {_num(friction.mu)} between disks, mu_wall "
            f"{_num(friction.mu_wall)} at the walls, {model}, kt_ratio {_num(friction.kt_ratio)}")


def _top_mass(scene) -> float:
    # granforce.dem.composed.friction's: a free top wall as heavy as the box is wide
    return float(scene.width)


def _walls_comment(scene, top: float, friction) -> str:
    x = (f"periodic x, period {_num(scene.width)}" if scene.periodic
         else f"side walls x = 0 and x = {_num(scene.width)}")
    if not scene.free_top:
        t = f"top fixed at y = {_num(top)}"
    elif friction is None:
        t = (f"top y = {_num(top)} (solved) under load {_num(scene.load)} {law_force_unit(scene)}, held there in the "
             "input")
    else:
        t = (f"top free under load {_num(scene.load)} {law_force_unit(scene)} from y = {_num(top)} (mass "
             f"{_num(_top_mass(scene))}), a dummy atom carrying a region plane in the input")
    return f"walls: {x}, floor y = 0, {t}; a wall's k is the disk's own"


def _positions(scene, q):
    n = scene.n
    x, y = np.array(q[0:2 * n:2], float), np.array(q[1:2 * n:2], float)
    if scene.periodic:
        x = np.mod(x, scene.width)
        x[x >= scene.width] -= scene.width
    return x, y


def point_loads(scene) -> list[tuple[int, int, float, float]]:
    """(particle 1..N, LAMMPS atom id, fx, fy) of every point load of the scene."""
    atom = np.cumsum(np.asarray(scene.active, bool))
    pts = np.asarray(scene.points, float)
    return [(int(i) + 1, int(atom[i]), float(pts[i, 0]), float(pts[i, 1]))
            for i in np.flatnonzero(np.any(pts != 0.0, axis=1))]


def composed_data(scene, k, q, top: float, title: str, input_name: str, friction=None, note: str = "") -> str:
    """The data file: the title, the scene's types, pair constants, walls and friction as header
    comments, the counts, the box and one atom per disk at ``q``."""
    types = ComposedTypes.of(scene, k)
    active = np.flatnonzero(scene.active)
    x, y = _positions(scene, q)
    head = [f"LAMMPS data file (atom_style sphere, dimension 2): {title}", "",
            f"# {input_name}: the LAMMPS input that reads this file and sets the scene's model on it (below)"]
    if note:
        head.append(f"# {note}")
    head += [f"# atom {types.describe(t)}" for t in range(1, types.count + 1)]
    head.append(f"# {_law_comment(scene)}; {_friction_comment(friction)}")
    head += [f"# pair_coeff {a} {b} {_style(scene)} {_num(pair_constant(scene, types, a, b))}"
             for a in range(1, types.count + 1) for b in range(a, types.count + 1)]
    head.append(f"# {_walls_comment(scene, top, friction)}")
    pts = point_loads(scene)
    if pts:
        head.append(f"# point loads ({law_force_unit(scene)}, y up): {len(pts)}")
        head += [f"# point load: particle {p} (atom {a}): fx {_num(fx)} fy {_num(fy)}" for p, a, fx, fy in pts]
    from granforce.io.export import data_file_body

    return data_file_body(head, types.count, scene.width, top, active, scene.radius, x, y, types.of_disk)


def composed_input(scene, k, top: float, data_name: str, title: str, dt: float, friction=None,
                   relax: dict | None = None) -> str:
    """The input beside the data file (module doc). ``relax`` (with friction): {"tol_abs",
    "max_steps"} of granforce's relaxation, and for the Instron ramp of a free top "stages":
    [(load, tol_abs)] and "ramp_steps" (module doc)."""
    from granforce.dem.relax.md import DRAG

    types = ComposedTypes.of(scene, k)
    T = types.count
    n_atoms = int(np.count_nonzero(scene.active))
    plate = friction is not None and scene.free_top
    mu, mu_w = (0.0, 0.0) if friction is None else (friction.mu, friction.mu_wall)
    c = [f"# LAMMPS input for {data_name}: {title}",
         f"# run it in the folder of {data_name}: lmp -in {Path(data_name).name}.in (or include its lines in your own)",
         UNITS.format(f=law_force_unit(scene)),
         "units lj", "dimension 2", "atom_style sphere", f"boundary {'p' if scene.periodic else 'f'} f p",
         "atom_modify map array sort 0 0.0", "comm_modify vel yes",
         f"read_data {data_name}" + (" extra/atom/types 1" if plate else ""), ""]
    c += [f"# {types.describe(t)}" for t in range(1, T + 1)]
    c += [f"group t{t} type {t}" for t in range(1, T + 1)]
    c += [f"# {_law_comment(scene)}", f"# {_friction_comment(friction)}", "pair_style granular"]
    c += [f"pair_coeff {a} {b} {_law(scene, pair_constant(scene, types, a, b), friction, mu)}"
          for a in range(1, T + 1) for b in range(a, T + 1)]
    if plate:
        pid, ptype = n_atoms + 1, T + 1
        c += ["", f"# the free top wall: atom {pid} (type {ptype}, mass {_num(_top_mass(scene))}) at its start "
              f"y = {_num(top)}, moving in y only, out of the pair list; it carries the region plane 'lid' that the "
              "disks meet, pushed down by the load and up by their contacts with the lid",
              f"change_box all y final 0.0 {_num(top + 1.0)} units box",
              f"create_atoms {ptype} single {_num(scene.width / 2)} {_num(top)} 0.0 units box",
              f"set atom {pid} diameter 0.1", f"set atom {pid} mass {_num(_top_mass(scene))}",
              f"group plate id {pid}", f"group disks type 1:{T}",
              f"pair_coeff * {ptype} {_law(scene, 1.0, friction, 0.0)}",
              "neighbor 0.3 bin", "neigh_modify delay 0 every 1 check yes exclude group plate all",
              f"variable ytop equal y[{pid}]", f"variable dy equal v_ytop-{_num(top)}",
              f"region lid plane 0 {_num(top)} 0 0 -1 0 move NULL v_dy NULL units box"]
    else:
        c += ["neighbor 0.3 bin", "neigh_modify delay 0 every 1 check yes"]
    c.append(f"timestep {_num(dt)}")
    c += ["", f"# {_walls_comment(scene, top, friction)}",
          "# every wall fix has 'contacts': f_ID[2..4] is the wall's force on each disk"]
    if scene.free_top and friction is None:
        c.append(f"# the top wall is held at its solved height; in granforce it is free under load "
                 f"{_num(scene.load)}: to free it, carry the plane on a dummy atom pushed by the load "
                 "(fix wall/gran/region, as the frictional export's input does)")
    for t in range(1, T + 1):
        law = _law(scene, wall_constant(scene, types, t), friction, mu_w)
        if not scene.periodic:
            c += [f"fix left{t} t{t} wall/gran granular {law} xplane 0.0 NULL contacts",
                  f"fix right{t} t{t} wall/gran granular {law} xplane NULL {_num(scene.width)} contacts"]
        c.append(f"fix floor{t} t{t} wall/gran granular {law} yplane 0.0 NULL contacts")
        if plate:
            c += [f"fix top{t} t{t} wall/gran/region granular {law} region lid contacts",
                  f"compute lid{t} t{t} reduce sum f_top{t}[3]"]
        else:
            c.append(f"fix top{t} t{t} wall/gran granular {law} yplane NULL {_num(top)} contacts")
    pts = point_loads(scene)
    if pts:
        c += ["", f"# point loads ({law_force_unit(scene)}, y up): {len(pts)}"]
        for p, a, fx, fy in pts:
            c += [f"# particle {p}", f"group point{p} id {a}",
                  f"fix load{p} point{p} addforce {_num(fx)} {_num(fy)} 0.0"]
    if friction is None:
        c += ["", "fix flat all enforce2d",
              "# the solved state's forces, which balance; to relax it yourself: fix nve/sphere disc, fix viscous",
              "run 0"]
        return "\n".join(c) + "\n"
    b, tol_abs, max_steps = DRAG, float(relax["tol_abs"]), int(relax["max_steps"])
    disks = "disks" if plate else "all"
    c += ["", "# granforce.dem.composed.friction.relax: from rest, every spring unstretched; velocity Verlet with "
          f"I = m R^2 / 2, drag B = {_num(b)} on v and omega (explicit, at the half-step velocity)"]
    if plate:
        c += [f"variable load equal {_num(scene.load)}",
              "variable fplate equal -v_load" + "".join(f"-c_lid{t}" for t in range(1, T + 1)),
              "fix push plate addforce 0.0 v_fplate 0.0", "fix guide plate setforce 0.0 NULL 0.0"]
    c += ["fix move all nve/sphere disc",
          f"fix drag all viscous {_num(b)}" + (f" scale {T + 1} {_num(_top_mass(scene))}" if plate else ""),
          "variable spindrag atom 0.5*mass*radius^2", f"fix spin {disks} viscous/sphere {_num(b)} scale v_spindrag",
          "fix flat all enforce2d",
          "# v_res: the largest force or torque / R of the contacts and loads alone (the drag at the half-step "
          "velocity undone)",
          "compute spin all property/atom omegaz tqz",
          f"variable rfx atom abs(fx*(1-{_num(b * dt / 2)})+{_num(b)}*mass*vx)",
          f"variable rfy atom abs(fy*(1-{_num(b * dt / 2)})+{_num(b)}*mass*vy)",
          f"variable rtq atom abs(c_spin[2]*(1-{_num(b * dt / 2)})+{_num(b)}*v_spindrag*c_spin[1])/radius",
          "variable rxy atom ternary(v_rfx>v_rfy,v_rfx,v_rfy)", "variable rall atom ternary(v_rxy>v_rtq,v_rxy,v_rtq)",
          "compute rmax all reduce max v_rall", "variable res equal c_rmax",
          "# at rest too: every drag force and torque / R below the tolerance",
          f"variable dvx atom {_num(b)}*mass*abs(vx)", f"variable dvy atom {_num(b)}*mass*abs(vy)",
          f"variable dw atom {_num(b)}*v_spindrag*abs(c_spin[1])/radius",
          "variable dxy atom ternary(v_dvx>v_dvy,v_dvx,v_dvy)", "variable dall atom ternary(v_dxy>v_dw,v_dxy,v_dw)",
          "compute dmax all reduce max v_dall", "variable rest equal ternary(c_dmax>v_res,c_dmax,v_res)",
          "thermo 0", "velocity all set 0.0 0.0 0.0"]
    stages = relax.get("stages")
    if not stages or len(stages) == 1:
        c += [f"fix stop all halt 1 v_rest < {_num(tol_abs)} error continue message no",
              f"run {max_steps} pre yes post no"]
    else:
        c += ramp_stages(stages, int(relax["ramp_steps"]), max_steps)
    return "\n".join(c) + "\n"


def ramp_stages(stages, ramp_steps: int, max_steps: int) -> list[str]:
    """The Instron ramp (granforce.dem.composed.friction.relax's stages): the first load switched
    on at once and relaxed, each next one reached from the last linearly over ``ramp_steps`` md
    steps (md step j of the ramp carries from + (to - from) j / ramp_steps, as granforce's) and
    relaxed to its own tolerance, the halt test off while the load rises; a line printed at each
    stage's end. A stage is one run: a new run's set-up takes the drag at the whole-step velocity,
    which mid-ramp, where the disks still move, put a 50-step ramp 3e-9 D off granforce's."""
    c = []
    count = len(stages)
    for s, (load, tol_abs) in enumerate(stages, 1):
        if s == 1:
            c += ["", f"# stage 1 of {count}: the load {_num(load)} switched on at once, relaxed",
                  f"variable load equal {_num(load)}",
                  f"fix stop all halt 1 v_rest < {_num(tol_abs)} error continue message no",
                  f"run {max_steps} pre yes post no"]
        else:
            before = float(stages[s - 2][0])
            c += ["", f"# stage {s} of {count}: the load from {_num(before)} to {_num(load)} over {ramp_steps} md "
                  "steps, relaxed",
                  "variable s0 equal $(step)",
                  f"variable load equal ternary(step-v_s0<={ramp_steps},{_num(before)}+({_num(float(load) - before)})"
                  f"*(step-v_s0)/{ramp_steps},{_num(load)})",
                  f"variable settled equal ternary(step-v_s0>{ramp_steps},v_rest,1.0e300)",
                  f"fix stop all halt 1 v_settled < {_num(tol_abs)} error continue message no",
                  f"run {ramp_steps + max_steps} pre yes post no"]
        c += ["unfix stop",
              f'print "granforce stage {s} of {count}: load {_num(load)}, md step $(step), top y $(v_ytop:%.17g)"']
    return c


def refuse_buckled(run, config, bits: str) -> None:
    """A frictional relaxation that granforce nudged off a saddle (a seeded random push) is not
    the plain run the deck makes."""
    if any(s.buckled for s in run.stages):
        raise UserError(f"{config}: the relaxation of {bits} stopped on a mirror-symmetric saddle and granforce nudged "
                        "it off with a seeded random push, which the LAMMPS input's plain run does not make; nothing "
                        "was written")
