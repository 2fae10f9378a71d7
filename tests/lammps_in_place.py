"""A LAMMPS switch in place of a granforce scene's pattern: the check of
granforce.design.in_place_friction from outside (issue 34, item 5).

Nothing in granforce imports this module. The scene is tests/lammps_dem.py's script (pair
granular Hertz-Mindlin, fix wall/gran walls, the free top wall a dummy atom under the load), with
four disk types in place of two: the disks that keep their modulus (soft 1, stiff 2), those that
go soft to stiff (3) and stiff to soft (4); the top wall's dummy is type 5. The changing disks of
one kind share one stiffness at every step of a linear schedule, so a type each is enough.

The protocol: A ramped to the load (lammps_dem's stages, as lammps_ramp runs them); then, at
each of ``steps`` steps, the stiffnesses of types 3 and 4 ramped linearly from the step before's
to the step's over ``ramp_steps`` md steps, as the Instron stage ramps its load: their pair
coefficients re-issued (and their wall fixes redefined) every ``every`` md steps (default 10:
100 sub-increments of 1,000 md steps), each sub-increment at the stiffness of its last md step
(at every = 1, md step s of the ramp at k_from + (k_to - k_from) s / ramp_steps, the load
ramp's rule), then relaxed to tol F_i at the step's k. ``every=0`` is the jump: the new
coefficients at the step's start, ``ramp_steps`` md steps and relaxed (the protocol before
2026-12-26). granforce's md step with ``stiffness_ramp_every=every`` is the same protocol
(granforce.design.in_place_friction). The springs of the disk-disk
contacts are pair granular's history (fix NEIGH_HISTORY), which a new pair_coeff keeps; a
redefined fix wall/gran starts with no history, so a wall's springs are lost at every step:
compare at mu_wall = 0.
"""
from __future__ import annotations

import time

import numpy as np

from granforce.dem.laws.friction import Friction
from granforce.dem.relax.md import DRAG, md_timestep
from granforce.dem.relax.protocol import roundoff_floor
from granforce.dem.scene import Scene
from granforce.dem.status import CONVERGED
from granforce.dem.friction.ramp import RAMP_MAX_STEPS, RAMP_STEPS, RAMP_TOL
from granforce.genome import parse_genome
from tests.lammps_dem import LammpsScene, _num, _pair_law, import_lammps, lammps_ramp, residual_commands

KINDS = ("keep_soft", "keep_stiff", "rising", "falling")   # LAMMPS types 1..4


class LammpsSwitch(LammpsScene):
    """A's pattern in LAMMPS at rest in the touching lattice; ``set_fraction`` moves the
    changing disks' moduli a fraction of the way to B's, ``stage`` (lammps_dem's) runs a stage."""

    def __init__(self, scene: Scene, genome_a: str, genome_b: str, friction: Friction):
        if scene.has_points:
            raise ValueError("point loads are not modelled here")
        lammps = import_lammps()
        self.scene, self.friction = scene, friction
        a, b = parse_genome(genome_a, scene.n), parse_genome(genome_b, scene.n)
        self.ks, self.kh = 1.0, float(scene.k_ratio)
        ka, kb = scene.stiffness(a).astype(float), scene.stiffness(b).astype(float)
        kind = np.where(ka == kb, np.where(ka == self.ks, 0, 1), np.where(ka == self.ks, 2, 3))
        self.dt = md_timestep(self.kh)
        n = scene.n
        x, y, top = scene.q0[0:2 * n:2], scene.q0[1:2 * n:2], float(scene.q0[2 * n])
        self.disks = np.flatnonzero(scene.active)
        self.dummy = len(self.disks) + 1
        m_top = float(scene.mass[2 * n])
        self.lmp = lmp = lammps(cmdargs=["-log", "none", "-screen", "none", "-nocite"])
        margin = 2.0
        c = ["units lj", "dimension 2", "atom_style sphere", "boundary f f p",
             "atom_modify map array sort 0 0.0", "comm_modify vel yes",
             f"region box block {-margin} {scene.width + margin} {-margin} {top + margin} -0.5 0.5",
             "create_box 5 box"]
        for i in self.disks:
            c.append(f"create_atoms {kind[i] + 1} single {_num(x[i])} {_num(y[i])} 0.0")
        c.append(f"create_atoms 5 single {_num(scene.width / 2)} {_num(top)} 0.0")
        for atom, i in enumerate(self.disks, start=1):
            # diameter first: set diameter resets the mass from a density
            c += [f"set atom {atom} diameter {_num(2 * scene.radius[i])}",
                  f"set atom {atom} mass {_num(scene.mass[2 * i])}"]
        c += [f"set atom {self.dummy} diameter 0.1", f"set atom {self.dummy} mass {_num(m_top)}"]
        c += [f"group {name} type {t}" for t, name in enumerate(KINDS, start=1)]
        c += ["group disks type 1 2 3 4", "group plate type 5", "pair_style granular",
              f"pair_coeff * 5 {_pair_law(friction, 1.0, 0.0)}",   # never used: the dummy is excluded
              "neighbor 0.3 bin",
              "neigh_modify delay 0 every 1 check yes " + " ".join(f"exclude type {t} 5" for t in range(1, 6)),
              f"timestep {_num(self.dt)}", f"variable ytop equal y[{self.dummy}]",
              f"variable dy equal v_ytop-{_num(top)}",
              f"region plate plane 0 {_num(top)} 0 0 -1 0 move NULL v_dy NULL units box"]
        for line in c:
            lmp.command(line)
        self.k = [self.ks, self.kh, self.ks, self.kh]
        # the walls' forces on the disks, floor (1) and top (2), read as the differences of the
        # forces stored (fix store/force) before and after their fixes: the wall fixes' own
        # ``contacts`` output would do, but LAMMPS (2025-07-22) does not free its per-atom array
        # when such a fix is redefined, 1 MB (16,384 atoms' room) at each of a ramp's thousands of
        # redefinitions. A fix redefined under its ID keeps its place in this order.
        self._coefficients(range(4), face="wx")
        lmp.command("fix sf0 disks store/force")
        self._coefficients(range(4), face="wy", pairs=False)
        lmp.command("fix sf1 disks store/force")
        self._coefficients(range(4), face="wt", pairs=False)
        lmp.command("fix sf2 disks store/force")
        b_ = DRAG
        reactions = "-".join(f"c_rt{name}" for name in KINDS)
        c = ["variable ftop atom f_sf2[2]-f_sf1[2]"]
        c += [f"compute rt{name} {name} reduce sum v_ftop" for name in KINDS]
        c += [
            "variable load equal 0.0",
            f"variable fplate equal -v_load-{reactions}",
            "fix push plate addforce 0.0 v_fplate 0.0",
            "fix guide plate setforce 0.0 NULL 0.0",
            "fix move all nve/sphere disc",
            f"fix drag all viscous {_num(b_)} scale 5 {_num(m_top)}",
            "variable spindrag atom 0.5*mass*radius^2",
            f"fix spin disks viscous/sphere {_num(b_)} scale v_spindrag",
            "fix flat all enforce2d",
            *residual_commands(b_, self.dt),
        ]
        for line in c:
            lmp.command(line)
        self.load = None

    def _coefficients(self, kinds, face: str | None = None, pairs: bool = True) -> None:
        """(Re-)issue the pair coefficients of every type pair touching ``kinds`` (``pairs``) and
        (re)define those kinds' wall fixes (``face`` "wx" the side walls, "wy" the floor, "wt" the
        top wall; None all three), at the present moduli ``self.k``."""
        f, lmp = self.friction, self.lmp
        kinds = set(kinds)
        if pairs:
            for t in range(4):
                for u in range(t, 4):
                    if t in kinds or u in kinds:
                        k_eff = self.k[t] * self.k[u] / (self.k[t] + self.k[u])
                        lmp.command(f"pair_coeff {t + 1} {u + 1} {_pair_law(f, k_eff, f.mu)}")
        for t in sorted(kinds):
            name, law = KINDS[t], _pair_law(f, self.k[t], f.mu_wall)
            # a fix redefined under its ID replaces the old one in its place; its history is lost
            spec = {"wx": f"wall/gran granular {law} xplane 0.0 {_num(self.scene.width)}",
                    "wy": f"wall/gran granular {law} yplane 0.0 NULL",
                    "wt": f"wall/gran/region granular {law} region plate"}
            for which in (("wx", "wy", "wt") if face is None else (face,)):
                lmp.command(f"fix {which}{name} {name} {spec[which]}")

    def floor_forces(self) -> np.ndarray:
        """Each bottom-row disk's normal force on the floor: the floor fixes' y force on it."""
        from lammps import LMP_STYLE_ATOM, LMP_TYPE_ARRAY

        ids = np.asarray(self.lmp.numpy.extract_atom("id"))[:self.dummy]
        before, after = (np.asarray(self.lmp.numpy.extract_fix(fix, LMP_STYLE_ATOM, LMP_TYPE_ARRAY))[:self.dummy]
                         for fix in ("sf0", "sf1"))
        fy = np.zeros(self.dummy)
        fy[ids - 1] = after[:, 1] - before[:, 1]
        by_disk = np.zeros(self.scene.n)
        by_disk[self.disks] = fy[:-1]
        return by_disk[self.scene.bottom]

    def ramp_fraction(self, start: float, end: float, ramp_steps: int, every: int) -> int:
        """The changing disks' fraction raised linearly from ``start`` to ``end`` over
        ``ramp_steps`` md steps, the coefficients re-issued every ``every`` md steps (the last
        sub-increment shorter where ``every`` does not divide ``ramp_steps``), each sub-increment at
        the fraction of its last md step; no relaxation. Returns the md steps run."""
        done = 0
        while done < ramp_steps:
            stop = min(done + every, ramp_steps)
            self.set_fraction(end if stop == ramp_steps else start + (end - start) * (stop / ramp_steps))
            # pre yes: the new coefficients and the redefined fixes are set up (the pair springs
            # carried by fix NEIGH_HISTORY, the setup's force call stretching none)
            self.lmp.command(f"run {int(stop - done)} pre yes post no")
            done = stop
        return done

    def set_fraction(self, fraction: float) -> None:
        """The rising disks at ks + (kh - ks) fraction, the falling at kh - (kh - ks) fraction
        (exactly B's moduli at 1)."""
        if fraction == 1.0:
            self.k[2], self.k[3] = self.kh, self.ks
        else:
            self.k[2] = self.ks + (self.kh - self.ks) * fraction
            self.k[3] = self.kh + (self.ks - self.kh) * fraction
        self._coefficients((2, 3))


def lammps_switch(scene: Scene, friction: Friction, genome_a: str, genome_b: str, loads, steps: int,
                  ramp_steps: int = RAMP_STEPS, tol: float = RAMP_TOL, max_steps: int = RAMP_MAX_STEPS,
                  check_every: int = 10, fresh: bool = True, every: int = 10) -> dict:
    """A ramped over ``loads`` and switched to B in ``steps`` linear steps at the last load
    (module doc: each step's stiffnesses ramped over ``ramp_steps`` md steps in sub-increments
    of ``every`` md steps; ``every=0`` the jump), and B ramped fresh over ``loads`` (``fresh``).
    Returns forces ((steps + 1,
    n_bottom) F_o,p / F_i, row 0 A's state), converged, md_steps per step, q_end, forces_fresh,
    and seconds: CPU time of the in-place runs (A's ramp and the switch; set-up excluded) and
    of the fresh ramp."""
    if every < 0:
        raise ValueError(f"every {every}: md steps per sub-increment, >= 0 (0: the jump)")
    loads = np.asarray(loads, dtype=float).reshape(-1)
    a, b = parse_genome(genome_a, scene.n), parse_genome(genome_b, scene.n)
    ka, kb = scene.stiffness(a).astype(float), scene.stiffness(b).astype(float)
    load = float(loads[-1])
    f_in = scene.with_load(load).f_in

    def tol_abs(k, at):
        fi = scene.with_load(at).f_in
        return max(tol * fi, roundoff_floor(fi, k, scene.radius, scene.n_bottom, scene.width, scene.q0[-1]))

    forces = np.full((steps + 1, scene.n_bottom), np.nan)
    converged = np.zeros(steps + 1, bool)
    used = np.zeros(steps + 1, np.int64)
    model = LammpsSwitch(scene, genome_a, genome_b, friction)
    cpu = 0.0
    try:
        t = time.process_time()
        for s, at in enumerate(loads):
            status, _, _ = model.stage(at, 0 if s == 0 else ramp_steps, tol_abs(ka, at), max_steps, check_every)
            if status != CONVERGED:
                raise RuntimeError(f"LAMMPS's ramp of {genome_a} does not converge at {at}")
        cpu += time.process_time() - t
        forces[0], converged[0] = model.floor_forces() / f_in, True
        for s in range(1, steps + 1):
            frac = s / steps
            k = kb if s == steps else ka + (kb - ka) * frac
            t = time.process_time()
            if every == 0:
                model.set_fraction(1.0 if s == steps else frac)
                status, used[s], _ = model.stage(load, ramp_steps, tol_abs(k, load), max_steps, check_every)
            else:
                ramped = model.ramp_fraction((s - 1) / steps, 1.0 if s == steps else frac, ramp_steps, every)
                status, relaxed, _ = model.stage(load, 0, tol_abs(k, load), max_steps, check_every)
                used[s] = ramped + relaxed
            cpu += time.process_time() - t
            converged[s] = status == CONVERGED
            forces[s] = model.floor_forces() / f_in
        q_end = model.state()
    finally:
        model.close()
    out = dict(forces=forces, converged=converged, md_steps=used, q_end=q_end, seconds=cpu, every=every)
    if fresh:
        ramp = lammps_ramp(scene, genome_b, friction, loads, ramp_steps, tol, max_steps, check_every)
        out.update(forces_fresh=ramp.forces[-1], fresh_converged=bool(ramp.converged.all()),
                   seconds_fresh=ramp.seconds)
    return out
