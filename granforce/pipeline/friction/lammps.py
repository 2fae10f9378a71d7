"""The paper scene's frictional ramp as a LAMMPS data file and input (``export --lammps``).

LAMMPS's ``fix viscous`` takes the drag at the half-step velocity, granforce's paper-scene md
(granforce.dem.friction.md) implicitly. The same scene as a composed one (composed_from_scene)
relaxes with LAMMPS's drag, and its ramp is the paper's md ramp within 3e-5 F_i
(tests/test_composed_friction.py, 1.0e-5 measured on C*), so the deck is that ramp's, written by
granforce.pipeline.composed.export.relaxation_deck: LAMMPS running it stops each stage at the md
step granforce's composed ramp stops at (tests/test_export_friction_ramp_lammps.py). A
quasi-static ``ramp_solver`` is md's path at its increments' ends (docs/solver.md, "Friction");
the deck is md's."""
from __future__ import annotations

import numpy as np

from granforce.errors import UserError


def frictional_ramp_deck(cfg, config, bits: str, lammps_out) -> dict:
    """Run the pattern's ramp as the deck runs it and write the deck; its md steps, the last
    stage's floor forces / F_i and how many stages its ramp has."""
    from granforce.config import scene_from_config
    from granforce.dem.composed import friction as cf
    from granforce.dem.composed.scene import composed_from_scene
    from granforce.io.export import write_pair
    from granforce.io.lammps_composed import refuse_buckled
    from granforce.pipeline.composed.export import relaxation_deck

    scene = composed_from_scene(scene_from_config(cfg))
    friction = cfg.scene.friction.law()
    k = scene.stiffness(np.frombuffer(bits.encode("ascii"), np.uint8) - 48).astype(float)
    loads = np.asarray(cfg.scene.loads(), dtype=float)
    options = {"ramp_steps": int(cfg.scene.ramp_steps), "tol": float(cfg.solver.tol),
               "max_steps": int(cfg.solver.max_steps)}
    run = cf.relax(scene, k, friction, loads, **options)
    last = run.stages[-1]
    if not run.converged:
        raise UserError(f"{config}: the md ramp of {bits} that the LAMMPS input runs does not converge at load "
                        f"{last.load!r} ({last.reason}); nothing was written")
    refuse_buckled(run, config, bits)
    s = cfg.scene
    f = s.friction
    title = (f"granforce export {config} --genome {bits}; the paper's scene with friction mu {f.mu!r}, mu_wall "
             f"{f.mu_wall!r} ({f.tangential}, kt_ratio {f.kt_ratio!r}); its Instron ramp over {loads.size} loads "
             f"from {float(loads[0])!r} to {float(loads[-1])!r}, each reached over {options['ramp_steps']} md steps")
    write_pair(lammps_out, *relaxation_deck(scene, k, friction, run, options, title, lammps_out))
    return {"md_steps": int(sum(st.md_steps for st in run.stages)), "stages": len(run.stages),
            "md_ramp_forces": last.floor.tolist()}
