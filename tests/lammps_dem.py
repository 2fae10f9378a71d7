"""A LAMMPS model of a granforce scene, for checking granforce's frictional DEM from outside.

Nothing in granforce imports this module: LAMMPS is an optional test extra (``pip install
granforce[lammps]``, i.e. ``lammps`` and ``mpich`` from PyPI). Each scene is its own script, written
from docs/solver.md's "Friction" and not from granforce's kernels:

* ``pair_style granular`` per type pair (soft 1, stiff 2): ``hertz k_eff 0 damping velocity``
  (F = k_eff sqrt(R_eff) d^1.5, no contact damping), ``tangential mindlin kt_ratio*k_eff 0 mu``
  (k_t = kt k_eff a, a = sqrt(R_eff d)) or ``linear_history kt_ratio*k_eff 0 mu``;
* side walls and floor: ``fix wall/gran`` for each of the soft and the stiff group (the wall's
  k is the disk's own, R_eff its radius, mu_wall);
* the free top wall: a dummy atom (type 3, mass 5, excluded from the pair list) that moves
  only in y and carries a ``region plane`` (``move`` by its displacement) for
  ``fix wall/gran/region``; the dummy is pushed by the load and by the reaction of every disk's
  contact with that region, summed from the fix's ``contacts`` output;
* ``fix nve/sphere disc`` (I = m R^2 / 2), ``fix viscous`` B m on every atom and
  ``fix viscous/sphere`` B I on the spins (B = 0.5), ``fix enforce2d``, dt = granforce's
  md_timestep (pi / sqrt(k_max) / 10).

The protocol is that of granforce.dem.friction.ramp.frictional_ramp: the first load switched on at t = 0 on
the touching lattice at rest, each next one reached by raising the load linearly over
``ramp_steps`` steps and relaxing until every force (the top wall's included) and every
torque / R is below tol F_i (fix halt, checked every ``check_every`` steps), or a step cap.
"""
from __future__ import annotations

import ctypes
import math
import sys
import time
from pathlib import Path

import numpy as np

from granforce.dem.laws.friction import Friction
from granforce.dem.relax.md import DRAG, md_timestep
from granforce.dem.relax.protocol import roundoff_floor
from granforce.dem.geometry.rearranged import rearranged
from granforce.dem.scene import Scene
from granforce.dem.static.stability import is_stable
from granforce.dem.status import CONVERGED, MAX_STEPS
from granforce.genome import parse_genome
from granforce.dem.friction.ramp import RAMP_MAX_STEPS, RAMP_STEPS, RAMP_TOL, Ramp

_LAMMPS = None


def import_lammps():
    """The ``lammps`` class, or ImportError saying why not. The PyPI wheel links against MPICH's
    libmpi.so.12, which pip puts in the environment's lib/, off the loader's path: it is loaded
    first, globally, so that liblammps finds its symbols."""
    global _LAMMPS
    if _LAMMPS is not None:
        return _LAMMPS
    libmpi = Path(sys.prefix) / "lib" / "libmpi.so.12"
    if libmpi.exists():
        try:
            ctypes.CDLL(str(libmpi), mode=ctypes.RTLD_GLOBAL)
        except OSError as e:
            raise ImportError(f"cannot load {libmpi}: {e}") from e
    try:
        from lammps import lammps
    except Exception as e:   # a missing wheel, or one whose libraries do not load
        raise ImportError(f"lammps is not importable ({e}); pip install 'granforce[lammps]'") from e
    try:
        lmp = lammps(cmdargs=["-log", "none", "-screen", "none", "-nocite"])
        missing = {"GRANULAR", "EXTRA-FIX"} - set(lmp.installed_packages)
        lmp.close()
    except Exception as e:
        raise ImportError(f"lammps does not start ({e})") from e
    if missing:
        raise ImportError(f"this LAMMPS lacks the package(s) {', '.join(sorted(missing))}")
    _LAMMPS = lammps
    return lammps


def lammps_missing() -> str | None:
    """Why LAMMPS cannot run here, or None: the reason a test that needs it skips with."""
    try:
        import_lammps()
    except ImportError as e:
        return str(e)
    return None


def needs_lammps():
    """A pytest mark: skip, saying why, where LAMMPS is not available (CI installs it)."""
    import pytest

    missing = lammps_missing()
    return pytest.mark.skipif(missing is not None, reason=f"LAMMPS is not available: {missing}")


def _num(v) -> str:
    """A float as LAMMPS reads it, to the last bit."""
    return repr(float(v))


def residual_commands(drag: float, dt: float) -> list:
    """LAMMPS lines that make ``v_res`` the largest force or torque / R of the contacts and the
    external forces alone: total f is theirs minus the drag at the half-step velocity
    v - dt/2 f/m, which these undo exactly."""
    b = drag
    return [
        "compute spin all property/atom omegaz tqz",
        f"variable rfx atom abs(fx*(1-{_num(b * dt / 2)})+{_num(b)}*mass*vx)",
        f"variable rfy atom abs(fy*(1-{_num(b * dt / 2)})+{_num(b)}*mass*vy)",
        f"variable rtq atom abs(c_spin[2]*(1-{_num(b * dt / 2)})+{_num(b)}*v_spindrag*c_spin[1])/radius",
        "variable rxy atom ternary(v_rfx>v_rfy,v_rfx,v_rfy)",
        "variable rall atom ternary(v_rxy>v_rtq,v_rxy,v_rtq)",
        "compute rmax all reduce max v_rall",
        "variable res equal c_rmax",
        "thermo 0",
        "velocity all set 0.0 0.0 0.0",
    ]


def _pair_law(friction: Friction, k: float, mu: float) -> str:
    # the Coulomb cap is mu times the normal force; kt, like k, is per pair (k_eff) or per wall (k_i)
    tangential = "mindlin" if friction.mindlin else "linear_history"
    return f"hertz {_num(k)} 0 damping velocity tangential {tangential} {_num(friction.kt_ratio * k)} 0 {_num(mu)}"


class LammpsScene:
    """One scene and genome in a LAMMPS instance, at rest in the touching lattice; ``stage``
    runs one step of the protocol."""

    def __init__(self, scene: Scene, genome: str, friction: Friction):
        if scene.has_points:
            raise ValueError("point loads are not modelled here")
        lammps = import_lammps()
        self.scene = scene
        self.friction = friction
        g = parse_genome(genome, scene.n)
        k = scene.stiffness(g).astype(float)
        self.dt = md_timestep(max(scene.k_ratio, float(k.max())))
        n = scene.n
        x, y, top = scene.q0[0:2 * n:2], scene.q0[1:2 * n:2], float(scene.q0[2 * n])
        self.disks = np.flatnonzero(scene.active)
        self.dummy = len(self.disks) + 1   # the top wall's atom id
        ks, kh = 1.0, float(scene.k_ratio)   # a genome's two stiffnesses: LAMMPS types 1 and 2
        types = np.where(k == ks, 1, 2)
        m_top = float(scene.mass[2 * n])
        lmp = lammps(cmdargs=["-log", "none", "-screen", "none", "-nocite"])
        self.lmp = lmp
        margin = 2.0
        c = [
            "units lj", "dimension 2", "atom_style sphere", "boundary f f p",
            "atom_modify map array sort 0 0.0", "comm_modify vel yes",
            f"region box block {-margin} {scene.width + margin} {-margin} {top + margin} -0.5 0.5",
            "create_box 3 box",
        ]
        for i in self.disks:
            c.append(f"create_atoms {types[i]} single {_num(x[i])} {_num(y[i])} 0.0")
        c.append(f"create_atoms 3 single {_num(scene.width / 2)} {_num(top)} 0.0")
        for a, i in enumerate(self.disks, start=1):
            # diameter first: set diameter resets the mass from a density
            c.append(f"set atom {a} diameter {_num(2 * scene.radius[i])}")
            c.append(f"set atom {a} mass {_num(scene.mass[2 * i])}")
        c += [f"set atom {self.dummy} diameter 0.1", f"set atom {self.dummy} mass {_num(m_top)}",
              "group soft type 1", "group stiff type 2", "group disks type 1 2", "group plate type 3"]
        mu, mu_w = friction.mu, friction.mu_wall
        c += [
            "pair_style granular",
            f"pair_coeff 1 1 {_pair_law(friction, ks * ks / (ks + ks), mu)}",
            f"pair_coeff 1 2 {_pair_law(friction, ks * kh / (ks + kh), mu)}",
            f"pair_coeff 2 2 {_pair_law(friction, kh * kh / (kh + kh), mu)}",
            f"pair_coeff * 3 {_pair_law(friction, 1.0, 0.0)}",   # never used: the dummy is excluded
            "neighbor 0.3 bin",
            "neigh_modify delay 0 every 1 check yes exclude type 1 3 exclude type 2 3 exclude type 3 3",
            f"timestep {_num(self.dt)}",
            f"variable ytop equal y[{self.dummy}]",
            f"variable dy equal v_ytop-{_num(top)}",
            # inside is below the plane; the region follows the dummy
            f"region plate plane 0 {_num(top)} 0 0 -1 0 move NULL v_dy NULL units box",
        ]
        self.floor = []
        reactions = []
        for group, kg in (("soft", ks), ("stiff", kh)):
            law = _pair_law(friction, kg, mu_w)
            c += [f"fix wx{group} {group} wall/gran granular {law} xplane 0.0 {_num(scene.width)}",
                  f"fix wy{group} {group} wall/gran granular {law} yplane 0.0 NULL contacts",
                  f"fix wt{group} {group} wall/gran/region granular {law} region plate contacts",
                  f"compute rt{group} {group} reduce sum f_wt{group}[3]"]
            self.floor.append(f"wy{group}")
            reactions.append(f"c_rt{group}")
        b = DRAG
        c += [
            "variable load equal 0.0",
            # the wall's own equation: the load down, every disk's push on it up (minus what it gets)
            f"variable fplate equal -v_load-{'-'.join(reactions)}",
            "fix push plate addforce 0.0 v_fplate 0.0",
            "fix guide plate setforce 0.0 NULL 0.0",
            "fix move all nve/sphere disc",
            f"fix drag all viscous {_num(b)} scale 3 {_num(m_top)}",
            "variable spindrag atom 0.5*mass*radius^2",
            f"fix spin disks viscous/sphere {_num(b)} scale v_spindrag",
            "fix flat all enforce2d",
            # the residual of the contact and external forces alone: total f is theirs minus the
            # drag at the half-step velocity v - dt/2 f/m, which this undoes exactly
            *residual_commands(b, self.dt),
        ]
        for line in c:
            lmp.command(line)
        self.load = None

    def stage(self, load: float, ramp_steps: int, tol_abs: float, max_steps: int, check_every: int = 10):
        """Raise the load from the present one to ``load`` over ``ramp_steps`` steps (0: switched
        on at once), then relax to ``tol_abs``. Returns (status, steps, residual)."""
        lmp = self.lmp
        start = lmp.get_thermo("step")
        if self.load is not None and ramp_steps > 0:
            # step s of the ramp (1..ramp_steps) carries from + (to - from) s / ramp_steps
            lmp.command(f"variable load equal {_num(self.load)}+({_num(float(load) - self.load)})"
                        f"*(step-{int(start)})/{int(ramp_steps)}")
            lmp.command(f"run {int(ramp_steps)} pre yes post no")
        lmp.command(f"variable load equal {_num(load)}")
        self.load = float(load)
        lmp.command(f"fix stop all halt {int(check_every)} v_res < {_num(tol_abs)} error continue message no")
        lmp.command(f"run {int(max_steps)} pre yes post no")
        lmp.command("unfix stop")
        used = int(lmp.get_thermo("step") - start)
        res = float(lmp.extract_variable("res"))
        status = CONVERGED if res < tol_abs else MAX_STEPS
        return status, used, res

    def state(self) -> np.ndarray:
        """q as granforce interleaves it (x0, y0, x1, y1, ..., Y_wall)."""
        n = self.scene.n
        ids = np.asarray(self.lmp.numpy.extract_atom("id"))[:self.dummy]
        x = np.asarray(self.lmp.numpy.extract_atom("x"))[:self.dummy]
        xyz = np.empty((self.dummy, 2))
        xyz[ids - 1] = x[:, :2]
        q = self.scene.q0.copy()   # a vacancy keeps its lattice site, as in granforce
        q[2 * self.disks] = xyz[:-1, 0]
        q[2 * self.disks + 1] = xyz[:-1, 1]
        q[2 * n] = xyz[-1, 1]
        return q

    def floor_forces(self) -> np.ndarray:
        """Each bottom-row disk's normal force on the floor, from LAMMPS's own wall contacts."""
        from lammps import LMP_STYLE_ATOM, LMP_TYPE_ARRAY

        ids = np.asarray(self.lmp.numpy.extract_atom("id"))[:self.dummy]
        fy = np.zeros(self.dummy)
        for fix in self.floor:
            arr = np.asarray(self.lmp.numpy.extract_fix(fix, LMP_STYLE_ATOM, LMP_TYPE_ARRAY))[:self.dummy]
            fy[ids - 1] += arr[:, 2]
        by_disk = np.zeros(self.scene.n)
        by_disk[self.disks] = fy[:-1]
        return by_disk[self.scene.bottom]

    def nudge(self, rng) -> None:
        """granforce's nudge off a saddle: every disk moved by 1e-6 D (seeded normal), at rest."""
        ids = np.asarray(self.lmp.numpy.extract_atom("id"))[:self.dummy]
        x = self.lmp.numpy.extract_atom("x")   # LAMMPS's own array: written in place
        # drawn as granforce draws it, one number per dof, so that a seed moves the same disks alike
        noise = 1e-6 * rng.standard_normal(self.scene.n_dof)
        for local, atom in enumerate(ids):
            if atom != self.dummy:
                i = self.disks[atom - 1]
                x[local, :2] += noise[2 * i:2 * i + 2]
        self.lmp.command("velocity all set 0.0 0.0 0.0")
        self.lmp.command("set group all omega 0.0 0.0 0.0")

    def close(self):
        self.lmp.close()


def lammps_ramp(scene: Scene, genome: str, friction: Friction, loads, ramp_steps: int = RAMP_STEPS,
                tol: float = RAMP_TOL, max_steps: int = RAMP_MAX_STEPS, check_every: int = 10,
                nudge_saddles: bool = True) -> Ramp:
    """frictional_ramp's protocol run by LAMMPS, as a granforce Ramp (``sliding`` is not counted:
    -1). Without friction a stage's state that is a saddle (granforce's Hessian test, the one
    thing taken from granforce besides the scene) is nudged off it as frictional_ramp does; with
    friction nothing is probed, so a comparison must check that granforce buckled nothing
    either. Its ``seconds`` attribute is the CPU time of the runs, set-up excluded."""
    loads = np.asarray(loads, dtype=float).reshape(-1)
    g = parse_genome(genome, scene.n)
    k = scene.stiffness(g).astype(float)
    s = len(loads)
    out = dict(forces=np.full((s, scene.n_bottom), np.nan), converged=np.zeros(s, bool),
               status=np.full(s, -1, np.int64), residual=np.full(s, np.nan), steps=np.zeros(s, np.int64),
               rearranged=np.zeros(s, bool), top=np.full(s, np.nan), sliding=np.full(s, -1, np.int64),
               q=np.full((s, scene.n_dof), np.nan), buckled=np.zeros(s, bool))
    model = LammpsScene(scene, genome, friction)
    frictionless = friction.mu == 0.0 and friction.mu_wall == 0.0
    rng = np.random.default_rng(0)
    cpu = 0.0
    try:
        for step, load in enumerate(loads):
            f_in = scene.with_load(load).f_in
            tol_abs = max(tol * f_in, roundoff_floor(f_in, k, scene.radius, scene.n_bottom, scene.width,
                                                     scene.q0[-1]))
            t = time.process_time()
            status, used, res = model.stage(load, 0 if step == 0 else ramp_steps, tol_abs, max_steps, check_every)
            cpu += time.process_time() - t
            out["status"][step], out["steps"][step], out["residual"][step] = status, used, res / f_in
            if status != CONVERGED:
                break
            if frictionless and nudge_saddles and not is_stable(scene.with_load(load), g, model.state())[0]:
                # md keeps a mirror symmetry to the bit and can stop on a saddle; granforce's
                # ramp nudges it off (seeded) and relaxes, and so does this one
                model.nudge(rng)
                t = time.process_time()
                status, more, res = model.stage(load, 0, tol_abs, max_steps, check_every)
                cpu += time.process_time() - t
                out["buckled"][step] = True
                out["status"][step], out["residual"][step] = status, res / f_in
                out["steps"][step] += more
                if status != CONVERGED:
                    break
            out["converged"][step] = True
            out["q"][step] = model.state()
            out["forces"][step] = model.floor_forces() / f_in
            out["top"][step] = out["q"][step][-1]
    finally:
        model.close()
    ok = out["converged"]
    out["rearranged"][ok] = rearranged(scene, out["q"][ok])
    ramp = Ramp(genome, friction, loads, **out)
    object.__setattr__(ramp, "seconds", cpu)
    return ramp


# ---- LAMMPS FIRE: the frictionless Hertz scene as an energy that ``minimize`` sees -------------
#
# pair granular and fix wall/gran are velocity-based contact models: they add their forces during
# ``run`` only, and a ``minimize`` with them stops at step 1 (nothing moves it). The energy of a
# frictionless granforce scene is a sum of pair and wall terms, so LAMMPS can minimise it with
# potentials of its own: ``pair_style table`` of the Hertz pair energy and ``fix wall/table`` of
# the Hertz wall energy, both splined from HERTZ_TABLE_POINTS points.

HERTZ_TABLE_POINTS = 20_001
# the tables start at this fraction of the contact distance (2R for a pair, R for a wall): an
# overlap of up to 0.9 R, far beyond any this scene reaches (LAMMPS stops with an error there)
TABLE_INNER = 0.1
# ... and end this far (units of D) inside the contact distance, where they are cut off: a table
# lookup at its very last knot rounds out of the table (pair table stops with an error; fix
# wall/table would read past its end), and the touching lattice puts contacts exactly there.
# What is cut, the force of an overlap below 1e-12, is below 1e-18.
TABLE_EDGE = 1e-12
FIRE_MAX_ITER = 10_000_000


def hertz_pair_table(c: float, contact: float, points: int = HERTZ_TABLE_POINTS, inner: float = TABLE_INNER):
    """(r, E, F) of the Hertz pair law E = 0.4 c (s - r)^2.5, F = -dE/dr = c (s - r)^1.5 (s the
    contact distance R_i + R_j), at ``points`` values evenly spaced in r^2 from ``inner`` s to
    s - TABLE_EDGE:
    LAMMPS's own internal grid for ``pair_style table spline points`` with ``RSQ``, so it uses
    these values at its knots, splined once."""
    end = contact - TABLE_EDGE
    r = np.sqrt(np.linspace((inner * contact) ** 2, end ** 2, points))
    r[-1] = end
    d = contact - r
    return r, 0.4 * c * d * d * np.sqrt(d), c * d * np.sqrt(d)


def hertz_wall_table(c: float, radius: float, points: int = HERTZ_TABLE_POINTS, inner: float = TABLE_INNER):
    """(h, E, F) of the Hertz wall law in a disk's centre distance h from the wall:
    E = 0.4 c (R - h)^2.5, F = c (R - h)^1.5 with c = k sqrt(R), evenly spaced from ``inner`` R to
    R - TABLE_EDGE."""
    h = np.linspace(inner * radius, radius - TABLE_EDGE, points)
    d = radius - h
    return h, 0.4 * c * d * d * np.sqrt(d), c * d * np.sqrt(d)


def _write_table(out, keyword: str, x, e, f, head: str, fp: str) -> None:
    # fp: the force's exact slope at both ends (dF/dx = -1.5 c sqrt(d)), so that the spline
    # needs no finite-difference guess there (pair_style table calls it FPRIME, fix wall/table FP)
    out.write(f"\n{keyword}\n{head} {fp}\n\n")
    out.write("".join(f"{i} {_num(a)} {_num(b)} {_num(g)}\n" for i, (a, b, g) in enumerate(zip(x, e, f), start=1)))


class LammpsFire:
    """The frictionless scene and one genome in LAMMPS, as a potential energy for ``minimize``
    (``min_style fire``), from the touching lattice at rest.

    * disk-disk: ``pair_style table spline N`` per type pair (soft 1, stiff 2), the Hertz energy
      0.4 k_eff sqrt(R_eff) d^2.5 (granforce.dem.laws.normal: c = k_eff sqrt(R_eff), energy
      (2/5) F d), tabulated in r^2 (``RSQ``) to TABLE_EDGE short of the contact distance;
    * side walls, floor: ``fix wall/table spline N`` for each of the soft and the stiff group,
      0.4 k_i sqrt(R_i) (R_i - h)^2.5 in the centre distance h, at x = 0, x = width, y = 0;
    * the free top wall: a dummy atom (type 3, excluded from the pair list) whose y is the
      wall's position, a degree of freedom of the minimiser. ``fix wall/table`` ``yhi v_ytop``
      (the equal-style variable y[dummy]) pushes each disk down; the wall fixes' total force on
      the top face (their global vector) pushes the dummy up, by ``fix addforce`` with an
      equal-style variable; the load is a constant ``fix addforce`` (energy load * Y, counted
      with ``fix_modify energy yes`` as the walls' are); ``fix setforce`` keeps the dummy's x.
      The minimiser's energy (``pe``) is then granforce's: pairs + walls + load Y.
    * 2D: ``dimension 2``, ``fix enforce2d``; masses granforce's (1 a disk, L the top wall),
      dt0 = granforce's dt (pi / sqrt(k_max) / 10); FIRE's parameters are LAMMPS's defaults,
      FIRE 2.0's, as granforce's (delay 20, dt x1.1 / x0.5, alpha0 0.25 x0.99, dtmin 0.02 dt0,
      2,000 uphill steps at most, half step back, the initial delay), dtmax granforce's (10 dt0,
      more below F_i = 0.01), plus LAMMPS's dmax (0.1 D a step); ``min_modify norm inf``: the
      stop is the largest force component, granforce's residual. LAMMPS mixes the velocity with
      its norm before the step's kick, granforce after it: the paths differ by that, the
      minimum they reach does not.

    ``law="lepton"`` replaces the tables by the same energies as ``pair_style lepton`` and
    ``fix wall/lepton`` expressions (evaluated exactly, slower): a check on the tables.
    """

    def __init__(self, scene: Scene, genome: str, law: str = "table", points: int = HERTZ_TABLE_POINTS):
        import tempfile

        if scene.has_points:
            raise ValueError("point loads are not modelled here")
        if scene.modulus is not None:
            raise ValueError("a disk file's per-particle moduli are not modelled here")
        if law not in ("table", "lepton"):
            raise ValueError(f"law {law!r}: 'table' or 'lepton'")
        self.disks = np.flatnonzero(scene.active)
        radii = np.unique(scene.radius[self.disks])
        if radii.size != 1:
            raise ValueError("one disk radius only (the tables are per stiffness type)")
        lammps = import_lammps()
        self.scene = scene
        self.law = law
        n = scene.n
        g = parse_genome(genome, n)
        k = scene.stiffness(g).astype(float)
        self.k = k
        self.dt = md_timestep(max(scene.k_ratio, float(k.max())))
        x, y, top = scene.q0[0:2 * n:2], scene.q0[1:2 * n:2], float(scene.q0[2 * n])
        self.dummy = len(self.disks) + 1
        R = float(radii[0])
        ks, kh = 1.0, float(scene.k_ratio)
        types = np.where(k == ks, 1, 2)
        m_top = float(scene.mass[2 * n])
        self._dir = tempfile.TemporaryDirectory(prefix="granforce-lammps-fire-")
        # c of each contact, as granforce computes it (series stiffness, reduced radius)
        pair_c = {(1, 1): ks * ks / (ks + ks) * np.sqrt(R * R / (R + R)),
                  (1, 2): ks * kh / (ks + kh) * np.sqrt(R * R / (R + R)),
                  (2, 2): kh * kh / (kh + kh) * np.sqrt(R * R / (R + R))}
        wall_c = {"soft": ks * np.sqrt(R), "stiff": kh * np.sqrt(R)}
        table = Path(self._dir.name) / "hertz.table"
        if law == "table":
            with open(table, "w") as out:
                out.write("# granforce's frictionless Hertz laws (tests/lammps_dem.py LammpsFire)\n")
                for (a, b), c in pair_c.items():
                    r, e, f = hertz_pair_table(c, 2 * R, points)
                    _write_table(out, f"PAIR_{a}{b}", r, e, f, f"N {points} RSQ {_num(r[0])} {_num(r[-1])}",
                                 f"FPRIME {_num(-1.5 * c * np.sqrt(2 * R - r[0]))} 0.0")
                for group, c in wall_c.items():
                    h, e, f = hertz_wall_table(c, R, points)
                    _write_table(out, f"WALL_{group}", h, e, f, f"N {points}",
                                 f"FP {_num(-1.5 * c * np.sqrt(R - h[0]))} 0.0")
        lmp = lammps(cmdargs=["-log", "none", "-screen", "none", "-nocite"])
        self.lmp = lmp
        margin = 2.0
        c = [
            "units lj", "dimension 2", "atom_style sphere", "boundary f f p",
            "atom_modify map array sort 0 0.0",
            f"region box block {-margin} {scene.width + margin} {-margin} {top + margin} -0.5 0.5",
            "create_box 3 box",
        ]
        for i in self.disks:
            c.append(f"create_atoms {types[i]} single {_num(x[i])} {_num(y[i])} 0.0")
        c.append(f"create_atoms 3 single {_num(scene.width / 2)} {_num(top)} 0.0")
        for a, i in enumerate(self.disks, start=1):
            c.append(f"set atom {a} diameter {_num(2 * scene.radius[i])}")
            c.append(f"set atom {a} mass {_num(scene.mass[2 * i])}")
        c += [f"set atom {self.dummy} diameter 0.1", f"set atom {self.dummy} mass {_num(m_top)}",
              "group soft type 1", "group stiff type 2", "group disks type 1 2", "group plate type 3"]
        s = 2 * R
        cut, cut_w = s - TABLE_EDGE, R - TABLE_EDGE   # the tables' ends (pair_coeff checks)
        if law == "table":
            c.append(f"pair_style table spline {int(points)}")
            for (a, b) in pair_c:
                c.append(f"pair_coeff {a} {b} {table} PAIR_{a}{b} {_num(cut)}")
            c.append(f"pair_coeff * 3 {table} PAIR_11 {_num(cut)}")   # never used: the dummy is excluded
        else:
            c.append(f"pair_style lepton {_num(cut)}")
            for (a, b), cc in pair_c.items():
                c.append(f"pair_coeff {a} {b} \"0.4*{_num(cc)}*({_num(s)}-r)^2.5\"")
            c.append("pair_coeff * 3 \"0.0\"")
        c += ["neighbor 0.3 bin",
              "neigh_modify delay 0 every 1 check yes exclude type 1 3 exclude type 2 3 exclude type 3 3",
              f"timestep {_num(self.dt)}",
              f"variable ytop equal y[{self.dummy}]"]
        faces = (("side", f"xlo 0.0 {{}} xhi {_num(scene.width)} {{}}"), ("floor", "ylo 0.0 {}"),
                 ("top", "yhi v_ytop {}"))
        reactions = []
        for group, cw in wall_c.items():
            if law == "table":
                arg = f"{table} WALL_{group} {_num(cut_w)}"
                style = f"wall/table spline {int(points)}"
            else:
                arg = f"\"0.4*{_num(cw)}*({_num(R)}-r)^2.5\" {_num(cut_w)}"
                style = "wall/lepton"
            for face, spec in faces:
                c += [f"fix w{face}{group} {group} {style} {spec.format(arg, arg)}",
                      f"fix_modify w{face}{group} energy yes"]
            # the fix's global vector: the force on the wall for wall/table, on the disks for
            # wall/lepton (its source: ewall += the force it adds to the particle)
            reactions.append(f"{'+' if law == 'table' else '-'}f_wtop{group}[1]")
        self.floor_fixes = [f"wfloor{g_}" for g_ in wall_c]
        c += [
            # the top face's reaction on the dummy: the wall fixes' total force on it, upward
            f"variable react equal 0.0{''.join(reactions)}",
            # minimize wants an energy with a variable force: none here, the walls' fix_modify
            # energy already counts this contact's energy (and react's is not fix_modified in)
            "variable noenergy atom 0.0",
            "fix react plate addforce 0.0 v_react 0.0 energy v_noenergy",
            "fix load plate addforce 0.0 0.0 0.0",   # set by set_load
            "fix guide plate setforce 0.0 NULL 0.0",
            "fix flat all enforce2d",
            "min_style fire",
            # granforce's dtmax: 10 dt0, more below F_i = 0.01 (granforce.dem.relax.fire.fire_state)
            f"min_modify norm inf tmax {_num(10.0 * max(1.0, (0.01 / scene.f_in) ** (1.0 / 6.0)))}",
            "thermo_style custom step pe fnorm fmax",
            "thermo_modify norm no",
            "thermo 0",
        ]
        for line in c:
            lmp.command(line)
        self.load = None
        self.set_load(scene.load)

    def set_load(self, load: float) -> None:
        # a constant fix addforce has the energy -f . x = load * Y, which the minimiser counts
        self.lmp.command(f"fix load plate addforce 0.0 {_num(-float(load))} 0.0")
        # (a fix redefined under its ID keeps its place in the order the fixes act: before
        # setforce and enforce2d; its fix_modify is reset with it)
        self.lmp.command("fix_modify load energy yes")
        self.load = float(load)

    def minimize(self, tol_abs: float, max_iter: int = FIRE_MAX_ITER, timeout_s: float | None = None):
        """FIRE to the largest force component below ``tol_abs`` (etol 0: no energy stop).
        Returns (converged, iterations, residual, CPU seconds of the minimize)."""
        lmp = self.lmp
        if timeout_s is not None:
            lmp.command(f"timer timeout {int(math.ceil(timeout_s))} every 100")
        start = int(lmp.extract_global("ntimestep"))
        t = time.process_time()
        lmp.command(f"minimize 0.0 {_num(tol_abs)} {int(max_iter)} {int(4 * max_iter)}")
        cpu = time.process_time() - t
        if timeout_s is not None:
            lmp.command("timer timeout off")
        steps = int(lmp.extract_global("ntimestep")) - start
        res = self.residual()
        return res < tol_abs, steps, res, cpu

    def _by_id(self, name: str) -> np.ndarray:
        ids = np.asarray(self.lmp.numpy.extract_atom("id"))[:self.dummy]
        a = np.asarray(self.lmp.numpy.extract_atom(name))[:self.dummy]
        out = np.empty((self.dummy, a.shape[1]))
        out[ids - 1] = a
        return out

    def residual(self) -> float:
        """The largest force component (disks' x and y, the top wall's y) in LAMMPS's own forces."""
        f = self._by_id("f")
        return float(max(np.abs(f[:-1, :2]).max(), abs(f[-1, 1])))

    def forces(self) -> np.ndarray:
        """LAMMPS's forces as granforce's f (x0, y0, ..., the top wall's), 0 at a vacancy."""
        f = self._by_id("f")
        n = self.scene.n
        out = np.zeros(self.scene.n_dof)
        out[2 * self.disks] = f[:-1, 0]
        out[2 * self.disks + 1] = f[:-1, 1]
        out[2 * n] = f[-1, 1]
        return out

    def energy(self) -> float:
        """The minimiser's energy at the last force evaluation: pairs, walls, load * Y."""
        from lammps import LMP_STYLE_GLOBAL, LMP_TYPE_SCALAR

        return float(self.lmp.extract_compute("thermo_pe", LMP_STYLE_GLOBAL, LMP_TYPE_SCALAR))

    def state(self) -> np.ndarray:
        """q as granforce interleaves it (x0, y0, x1, y1, ..., Y_wall)."""
        xyz = self._by_id("x")
        n = self.scene.n
        q = self.scene.q0.copy()
        q[2 * self.disks] = xyz[:-1, 0]
        q[2 * self.disks + 1] = xyz[:-1, 1]
        q[2 * n] = xyz[-1, 1]
        return q

    def set_state(self, q: np.ndarray) -> None:
        """Put the disks and the top wall at granforce's q and evaluate the forces and energy
        there (``run 0``), at rest."""
        ids = np.asarray(self.lmp.numpy.extract_atom("id"))[:self.dummy]
        x = self.lmp.numpy.extract_atom("x")
        n = self.scene.n
        for local, atom in enumerate(ids):
            if atom == self.dummy:
                x[local, 1] = q[2 * n]
            else:
                i = self.disks[atom - 1]
                x[local, 0], x[local, 1] = q[2 * i], q[2 * i + 1]
        self.lmp.command("velocity all set 0.0 0.0 0.0")
        self.lmp.command("run 0 post no")

    def floor_forces(self) -> np.ndarray:
        """Each bottom-row disk's force on the floor: Hertz's k_i sqrt(R_i) d^1.5 at LAMMPS's
        positions (fix wall/table reports only the wall's total)."""
        q = self.state()
        b = self.scene.bottom
        r = self.scene.radius[b]
        d = np.maximum(r - q[2 * b + 1], 0.0)
        out = self.k[b] * np.sqrt(r) * d * np.sqrt(d)
        return np.where(self.scene.active[b], out, 0.0)

    def close(self):
        self.lmp.close()
        self._dir.cleanup()


def fire_tolerance(scene: Scene, genome: str, tol: float) -> float:
    """granforce's FIRE stop for this scene: max(tol F_i, the round-off floor)."""
    k = scene.stiffness(parse_genome(genome, scene.n)).astype(float)
    return max(tol * scene.f_in, roundoff_floor(scene.f_in, k, scene.radius, scene.n_bottom, scene.width,
                                                scene.q0[-1]))


def lammps_fire(scene: Scene, genome: str, tol: float = 1e-8, law: str = "table", timeout_s: float | None = None,
                max_iter: int = FIRE_MAX_ITER) -> dict:
    """LAMMPS FIRE of one genome from the touching lattice under the scene's load, to granforce
    FIRE's own stop. Returns converged, steps (FIRE iterations), residual / F_i, the floor forces
    / F_i, q, the energy, and seconds: the CPU time of the ``minimize`` (set-up, the tables
    included, not counted)."""
    tol_abs = fire_tolerance(scene, genome, tol)
    model = LammpsFire(scene, genome, law=law)
    try:
        ok, steps, res, cpu = model.minimize(tol_abs, max_iter=max_iter, timeout_s=timeout_s)
        return dict(converged=bool(ok), steps=steps, residual=res / scene.f_in, tol_abs=tol_abs,
                    forces=model.floor_forces() / scene.f_in, q=model.state(), energy=model.energy(), seconds=cpu)
    finally:
        model.close()


if __name__ == "__main__":   # a quick look: python tests/lammps_dem.py [mu] [genome]
    from granforce.dem.scene import paper_scene

    mu = float(sys.argv[1]) if len(sys.argv) > 1 else 0.3
    genome = sys.argv[2] if len(sys.argv) > 2 else "00100011001010100110001"
    loads = np.round(np.arange(1, 41) * 0.005, 10)
    r = lammps_ramp(paper_scene(0.005), genome, Friction(mu=mu, mu_wall=mu), loads)
    print(f"first rearranged {r.first_rearranged}, slope {r.slope(2, 0.08, 0.2):.4f}, {r.seconds:.2f} s CPU, "
          f"{int(r.steps.sum())} steps")
