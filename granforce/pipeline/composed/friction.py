"""``granforce simulate`` of a composed scene with friction (docs/scenes.md, "Friction on composed
scenes"): each pattern relaxed by granforce.dem.composed.friction, under a free top along the
config's load ramp, in a fixed box at once."""
from __future__ import annotations

import numpy as np

from granforce.config.composed import case_paths, relax_options


def simulate_composed_friction(cfg, rows: np.ndarray, progress=None) -> dict:
    """simulate's JSON of soft/stiff patterns on the config's composed scene with friction: per
    pattern its last stage's floor forces (over F_i under a load, else in the law's units),
    status, residual and sliding contacts, and every stage of the ramp."""
    from granforce.config.composed import composed_scene_from_config
    from granforce.dem.composed import friction as cf
    from granforce.genome import genome_to_str

    scene = composed_scene_from_config(cfg)
    friction = cfg.scene.friction.law()
    loads = np.asarray(cfg.scene.loads(), dtype=float) if scene.free_top else None
    options = relax_options(cfg)
    if cfg.load_cases:
        return _summary(cfg, scene, loads, options, _simulate_cases(cfg, scene, rows, loads, options, progress))
    problem = None
    if cfg.objectives:
        from granforce.config.build import composed_friction_problem

        problem = composed_friction_problem(cfg)
    out = []
    for r, bits in enumerate(rows):
        run = cf.relax(scene, scene.stiffness(bits), friction, loads, **options)
        last = run.stages[-1]
        values = {}
        if problem is not None:
            # the searches' own values of this relaxation (None where they would exclude it)
            row, why = problem.values(bits, run)
            values = {"objectives": {s.name: (None if why or not np.isfinite(v) else float(v))
                                     for s, v in zip(problem.specs, row)}}
        out.append({"genome": genome_to_str(bits), **values, **_run_json(run)})
        if progress is not None:
            progress(r + 1, len(rows))
    return _summary(cfg, scene, loads, options, out)


def _summary(cfg, scene, loads, options, results: list) -> dict:
    from granforce.dem.composed import friction as cf
    from granforce.pipeline.gates import scene_label

    f = cfg.scene.friction.law()
    return {"scene": scene_label(scene) + f", friction mu {f.mu:g}, mu_wall {f.mu_wall:g} ({f.tangential})",
            "units": cf.units(scene), "bottom": (scene.bottom + 1).tolist(),
            "friction": {"mu": f.mu, "mu_wall": f.mu_wall, "tangential": f.tangential, "kt_ratio": f.kt_ratio},
            "loads": None if loads is None else loads.tolist(), **options, "results": results}


def _run_json(run) -> dict:
    last = run.stages[-1]
    return {"forces": last.floor.tolist(), "converged": run.converged, "status": last.reason,
            "residual": last.residual, "sliding": last.sliding, "md_steps": sum(s.md_steps for s in run.stages),
            "stages": [{"load": s.load, "forces": s.floor.tolist(), "converged": s.converged, "status": s.reason,
                        "residual": s.residual, "sliding": s.sliding, "md_steps": s.md_steps, "buckled": s.buckled}
                       for s in run.stages]}


def _simulate_cases(cfg, scene, rows, loads, options, progress) -> list:
    """Each pattern ramped along every load case's path: {"genome", "converged", "cases": {name:
    that case's relaxation, its forces over its own F_i}}."""
    from granforce.dem.composed import friction as cf
    from granforce.genome import genome_to_str

    paths = case_paths(cfg, scene)
    problem = None
    if cfg.objectives:
        from granforce.config.build import composed_friction_problem

        problem = composed_friction_problem(cfg)
    out = []
    for r, bits in enumerate(rows):
        k = scene.stiffness(bits)
        runs = [cf.relax(scene, k, cfg.scene.friction.law(), case_loads, points=points, **options)
                for _, case_loads, points in paths]
        values = {}
        if problem is not None:
            row, why = problem.values(bits, runs=runs)
            values = {"objectives": {s.name: (None if why or not np.isfinite(v) else float(v))
                                     for s, v in zip(problem.specs, row)}}
        cases = {name: _run_json(run) for (name, _, _), run in zip(paths, runs)}
        out.append({"genome": genome_to_str(bits), **values,
                    "converged": all(c["converged"] for c in cases.values()), "cases": cases})
        if progress is not None:
            progress(r + 1, len(rows))
    return out


def sensitivity_of(cfg, spec, bits: str):
    """(scene, pattern, moduli, relaxation, granforce.design.sensitivity.composed_friction's result)
    of one pattern: its relaxation as simulate's, differentiated at its final state through the
    sticking tangent."""
    from granforce.config.composed import composed_scene_from_config
    from granforce.dem.composed import friction as cf
    from granforce.design.sensitivity.composed_friction import composed_frictional_sensitivity

    scene = composed_scene_from_config(cfg)
    g = np.frombuffer(bits.encode("ascii"), np.uint8) - np.uint8(48)
    k = scene.stiffness(g).astype(float)
    loads = np.asarray(cfg.scene.loads(), dtype=float) if scene.free_top else None
    run = cf.relax(scene, k, cfg.scene.friction.law(), loads, **relax_options(cfg))
    return scene, g, k, run, composed_frictional_sensitivity(run, spec)
