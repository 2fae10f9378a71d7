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


def _num(v) -> str:
    """A float as LAMMPS reads it, to the last bit."""
    return repr(float(v))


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
            "compute spin all property/atom omegaz tqz",
            f"variable rfx atom abs(fx*(1-{_num(b * self.dt / 2)})+{_num(b)}*mass*vx)",
            f"variable rfy atom abs(fy*(1-{_num(b * self.dt / 2)})+{_num(b)}*mass*vy)",
            f"variable rtq atom abs(c_spin[2]*(1-{_num(b * self.dt / 2)})+{_num(b)}*v_spindrag*c_spin[1])/radius",
            "variable rxy atom ternary(v_rfx>v_rfy,v_rfx,v_rfy)",
            "variable rall atom ternary(v_rxy>v_rtq,v_rxy,v_rtq)",
            "compute rmax all reduce max v_rall",
            "variable res equal c_rmax",
            "thermo 0",
            "velocity all set 0.0 0.0 0.0",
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


if __name__ == "__main__":   # a quick look: python tests/lammps_dem.py [mu] [genome]
    from granforce.dem.scene import paper_scene

    mu = float(sys.argv[1]) if len(sys.argv) > 1 else 0.3
    genome = sys.argv[2] if len(sys.argv) > 2 else "00100011001010100110001"
    loads = np.round(np.arange(1, 41) * 0.005, 10)
    r = lammps_ramp(paper_scene(0.005), genome, Friction(mu=mu, mu_wall=mu), loads)
    print(f"first rearranged {r.first_rearranged}, slope {r.slope(2, 0.08, 0.2):.4f}, {r.seconds:.2f} s CPU, "
          f"{int(r.steps.sum())} steps")
