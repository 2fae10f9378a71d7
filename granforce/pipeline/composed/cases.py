"""``simulate`` of a frictionless composed scene (docs/scenes.md): its soft/stiff patterns in every
load case, and one pattern's quasi-static load sweep under a free top.

Load cases: each case is a ComposedScene of its own (granforce.config.build.composed_case_scenes),
all from the same start: under a free top with its own top load and point loads, in a box with
its own point loads. Each pattern is solved from the scene's start in every case by the composed
static solver; its floor forces are over the case's own F_i (the top load plus the points'
downward parts, ComposedScene.f_in) under a free top, in the law's units in a box. The objectives
read their case (``case:``) as on the paper scene.

Sweep: each load of scene.load {start, stop, count} is solved from the state before (Newton from
it, FIRE where Newton reaches no minimum), the first from the scene's start; a state that has
become a saddle at the next load is nudged off it (seeded) as the paper sweep nudges. Each load's
floor forces are over that load (F_i).
"""
from __future__ import annotations

import time
from dataclasses import dataclass, replace

import numpy as np

from granforce.dem.composed.batch import force_unit, force_unit_name
from granforce.errors import UserError

CONTINUATION = "continuation"   # each load from the state before
FRESH = "fresh"                 # each load from the scene's start


def state_json(scene, state, genome: str) -> dict:
    """One solved state's report (the fields simulate has always given a composed pattern, and
    whether its overlap is past the contact law's range, which the searches leave out)."""
    from granforce.dem.geometry.boundary import BOTTOM
    from granforce.dem.solve import OVERLAP_BOUND

    floor = state.wall_forces(BOTTOM)[scene.bottom] / force_unit(scene)
    return {"genome": genome, "forces": floor.tolist(), "converged": state.converged, "status": state.reason,
            "residual": state.residual / state.force_scale, "rattlers": int(state.rattlers.sum()),
            "zero_modes": state.zero_modes, "overlap_max": state.overlap_max, "energy": state.energy,
            "past_contact_law": bool(state.converged and state.overlap_max > OVERLAP_BOUND)}


def case_info(cfg, scenes) -> dict:
    """{name: the case's top load (a free top), point loads and F_i} of a config with load_cases."""
    out = {}
    for case, scene in zip(cfg.load_cases, scenes):
        info = {"points": {str(p): [float(v) for v in f] for p, f in sorted(case.points.items())}}
        if scene.free_top:
            info["top_load"] = float(scene.load)
            info["f_in"] = float(scene.f_in)
        out[case.name] = info
    return out


def simulate_cases(cfg, rows: np.ndarray) -> dict:
    """Every pattern of ``rows`` ((g, n) 0/1) solved in every load case of a frictionless composed
    scene, its objectives valued over the cases (None where a case is no value: not a converged
    minimum, or past the contact law's range, as the searches leave it out)."""
    from granforce.config.build import case_names, composed_case_scenes, objective_specs
    from granforce.config.composed import solve_options
    from granforce.dem.composed.static import static_state
    from granforce.design.objectives import evaluate
    from granforce.genome import genome_to_str
    from granforce.pipeline.gates import scene_label

    scenes = composed_case_scenes(cfg)
    names = case_names(cfg)
    specs = objective_specs(cfg)
    options = solve_options(cfg)
    results = []
    for bits in rows:
        text = genome_to_str(bits)
        per_case = [state_json(sc, static_state(sc, sc.stiffness(bits), **options), text) for sc in scenes]
        usable = all(c["converged"] and not c["past_contact_law"] for c in per_case)
        values = evaluate(specs, np.asarray(bits, dtype=np.uint8)[None, :],
                          [np.array(c["forces"])[None, :] for c in per_case])[0]
        row = dict(per_case[0])
        row["objectives"] = {s.name: (float(v) if usable or not s.solved else None) for s, v in zip(specs, values)}
        if cfg.load_cases:
            row["cases"] = {name: {k: v for k, v in c.items() if k != "genome"} for name, c in zip(names, per_case)}
        results.append(row)
    out = {"scene": scene_label(scenes[0]), "units": force_unit_name(scenes[0]), "bottom": (scenes[0].bottom + 1).tolist(),
           "results": results}
    if cfg.load_cases:
        out["cases"] = case_info(cfg, scenes)
    return out


# ---- a load sweep under a free top ---------------------------------------------------------

@dataclass(frozen=True, eq=False)
class ComposedSweep:
    """One pattern solved at every load of a sweep: each load's floor forces over that load."""
    genome: str
    path: str                    # CONTINUATION or FRESH
    loads: np.ndarray            # (s,) the top load, law units (F_i: no point loads in a sweep)
    q: np.ndarray                # (s, n_dof) each load's state
    forces: np.ndarray           # (s, n_bottom) floor forces / load
    status: np.ndarray           # (s,) granforce.dem.status codes
    reasons: list                # (s,) the status as text
    residual: np.ndarray         # (s,) max |F| / F_i
    network_changed: np.ndarray  # (s,) the force-carrying contacts differ from the step before
    n_contacts: np.ndarray
    buckled: np.ndarray          # (s,) the state before was a saddle here and was nudged off it
    overlap_max: np.ndarray      # (s,) units of D

    @property
    def converged(self) -> np.ndarray:
        from granforce.dem.status import CONVERGED

        return self.status == CONVERGED


def _contacts(state) -> set:
    on = state.contact_force > 0.0
    return set(zip(state.contact_i[on].tolist(), state.contact_j[on].tolist()))


def composed_sweep(scene, genome, loads, options: dict | None = None, path: str = CONTINUATION) -> ComposedSweep:
    """``genome`` (0/1 of the scene's n) solved at every load of ``loads`` under the scene's free
    top: each from the state before (``path`` CONTINUATION; the first from the scene's start) or
    each from the scene's start (FRESH)."""
    from granforce.dem.composed.static import static_state
    from granforce.dem.status import CONVERGED, SADDLE
    from granforce.genome import genome_to_str

    if not scene.free_top:
        raise UserError("a load sweep loads the top wall, and boundary.top: fixed holds it in place")
    if path not in (CONTINUATION, FRESH):
        raise ValueError(f"path {path!r}: expected {CONTINUATION} or {FRESH}")
    options = dict(options or {})
    bits = np.asarray(genome, dtype=np.uint8)
    k = scene.stiffness(bits)
    loads = np.asarray(loads, dtype=float)
    s = loads.size
    nb = scene.bottom.size
    q = np.full((s, scene.n_dof), np.nan)
    forces = np.full((s, nb), np.nan)
    status = np.zeros(s, dtype=np.int64)
    reasons, residual = [], np.full(s, np.nan)
    changed = np.zeros(s, dtype=bool)
    ncont = np.zeros(s, dtype=np.int64)
    buckled = np.zeros(s, dtype=bool)
    overlaps = np.full(s, np.nan)
    rng = np.random.default_rng(0)
    before, keys_before = None, None
    from granforce.dem.geometry.boundary import BOTTOM

    for i, load in enumerate(loads):
        step = replace(scene, load=float(load))
        start = before if path == CONTINUATION else None
        state = static_state(step, k, start=start, **options)
        if state.status == SADDLE:
            # an exactly symmetric packing would sit on the saddle; a real one falls to one side
            origin = step.q0 if start is None else start
            state = static_state(step, k, start=origin + 1e-6 * rng.standard_normal(origin.size), **options)
            buckled[i] = True
        status[i] = state.status
        reasons.append(state.reason)
        residual[i] = state.residual / state.force_scale
        if state.status != CONVERGED:
            continue
        q[i] = state.q
        forces[i] = state.wall_forces(BOTTOM)[scene.bottom] / force_unit(step)
        overlaps[i] = state.overlap_max
        keys = _contacts(state)
        ncont[i] = len(keys)
        changed[i] = keys_before is not None and keys != keys_before
        keys_before = keys
        before = state.q.copy()
    return ComposedSweep(genome_to_str(bits), path, loads, q, forces, status, reasons, residual, changed, ncont,
                         buckled, overlaps)


def _num(v):
    return float(v) if np.isfinite(v) else None


def simulate_composed_sweep(cfg, genome, path: str = CONTINUATION) -> dict:
    """simulate's load sweep of one pattern on a frictionless composed scene under a free top, as
    the paper sweep reports it (granforce.pipeline.simulate.SweepSummary): every load's forces
    over F_i, status, residual and the objectives of the bottom wall's forces, counts and flips."""
    from granforce.config.build import composed_case_scenes, objective_specs
    from granforce.config.composed import solve_options
    from granforce.design.objectives import quantity_value
    from granforce.dem.solve import OVERLAP_BOUND
    from granforce.pipeline.gates import scene_label

    if cfg.load_cases:   # the schema refuses it first
        raise UserError("key 'load_cases': a scene.load sweep (start/stop/count) cannot be combined with load_cases")
    scene = composed_case_scenes(cfg)[0]
    specs = objective_specs(cfg)
    t0 = time.perf_counter()
    sweep = composed_sweep(scene, genome, cfg.scene.loads(), solve_options(cfg), path)
    g = np.asarray(genome, dtype=np.uint8)[None, :]
    objectives = {spec.name: [(_num(quantity_value(spec, g, f[None, :])[0]) if ok else None)
                              for f, ok in zip(sweep.forces, sweep.converged)] for spec in specs}
    return {"scene": scene_label(scene), "units": "F_i", "bottom": (scene.bottom + 1).tolist(),
            "genome": sweep.genome,
            "path": "each load from the state before (Newton from it, FIRE where Newton reaches no minimum); the "
                    "first from the scene's start" if path == CONTINUATION else "each load from the scene's start",
            "n": int(sweep.loads.size), "n_converged": int(sweep.converged.sum()),
            "max_residual": float(np.nanmax(sweep.residual)), "loads": sweep.loads.tolist(),
            "forces": [row.tolist() if ok else None for row, ok in zip(sweep.forces, sweep.converged)],
            "converged": sweep.converged.tolist(), "status": list(sweep.reasons),
            "residual": [_num(r) for r in sweep.residual],
            "network_changed": np.flatnonzero(sweep.network_changed).tolist(),
            "n_contacts": sweep.n_contacts.tolist(), "buckled": np.flatnonzero(sweep.buckled).tolist(),
            "overlap_max": [_num(v) for v in sweep.overlap_max],
            "past_contact_law": np.flatnonzero(sweep.overlap_max > OVERLAP_BOUND).tolist(),
            "objectives": objectives, "seconds": round(time.perf_counter() - t0, 3)}
