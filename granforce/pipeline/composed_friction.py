"""``granforce simulate`` of a composed scene with friction (docs/scenes.md, "Friction on composed
scenes"): each pattern relaxed by granforce.dem.composed.friction, under a free top along the
config's load ramp, in a fixed box at once."""
from __future__ import annotations

import numpy as np


def relax_options(cfg) -> dict:
    """The solver and ramp keys the composed frictional md takes."""
    from granforce.dem.composed import friction as cf

    given = cfg.solver.model_fields_set
    s = cfg.scene
    return {"ramp_steps": s.ramp_steps if "ramp_steps" in s.model_fields_set else cf.RAMP_STEPS,
            "tol": cfg.solver.tol if "tol" in given else cf.TOL,
            "max_steps": cfg.solver.max_steps if "max_steps" in given else cf.MAX_MD_STEPS}


def simulate_composed_friction(cfg, rows: np.ndarray, progress=None) -> dict:
    """simulate's JSON of soft/stiff patterns on the config's composed scene with friction: per
    pattern its last stage's floor forces (over F_i under a load, else in the law's units),
    status, residual and sliding contacts, and every stage of the ramp."""
    from granforce.config.composed import composed_scene_from_config
    from granforce.dem.composed import friction as cf
    from granforce.genome import genome_to_str
    from granforce.pipeline.gates import scene_label

    scene = composed_scene_from_config(cfg)
    friction = cfg.scene.friction.law()
    loads = np.asarray(cfg.scene.loads(), dtype=float) if scene.free_top else None
    options = relax_options(cfg)
    out = []
    for r, bits in enumerate(rows):
        run = cf.relax(scene, scene.stiffness(bits), friction, loads, **options)
        last = run.stages[-1]
        out.append({"genome": genome_to_str(bits), "forces": last.floor.tolist(), "converged": run.converged,
                    "status": last.reason, "residual": last.residual, "sliding": last.sliding,
                    "md_steps": sum(s.md_steps for s in run.stages),
                    "stages": [{"load": s.load, "forces": s.floor.tolist(), "converged": s.converged,
                                "status": s.reason, "residual": s.residual, "sliding": s.sliding,
                                "md_steps": s.md_steps, "buckled": s.buckled} for s in run.stages]})
        if progress is not None:
            progress(r + 1, len(rows))
    f = friction
    return {"scene": scene_label(scene) + f", friction mu {f.mu:g}, mu_wall {f.mu_wall:g} ({f.tangential})",
            "units": cf.units(scene), "bottom": (scene.bottom + 1).tolist(),
            "friction": {"mu": f.mu, "mu_wall": f.mu_wall, "tangential": f.tangential, "kt_ratio": f.kt_ratio},
            "loads": None if loads is None else loads.tolist(), **options, "results": out}
