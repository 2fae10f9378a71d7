"""``granforce export --vtk`` of a composed scene (docs/scenes.md): the pattern solved by the
composed static solver, written by granforce.io.export's VTK writer. Forces are over F_i
under a load, else in the law's units (a box has no F_i); the top wall's contact points sit at
its solved height (free) or at the box's (fixed). The LAMMPS data file and input are the paper
scene's model (Hertz pairs, side walls, a loaded top), so a composed scene exports VTK only."""
from __future__ import annotations

from types import SimpleNamespace

import numpy as np

from granforce.errors import UserError


def composed_vtk(cfg, config, bits: str, path) -> dict:
    """Solve ``bits`` on the config's composed scene and write ``path`` (.vtp, .vtu, .vtk)."""
    from granforce.config.composed import composed_scene_from_config, solve_options
    from granforce.dem.composed.static import static_state
    from granforce.io.export import write_vtk

    scene = composed_scene_from_config(cfg)
    g = np.frombuffer(bits.encode("ascii"), np.uint8) - 48
    k = scene.stiffness(g).astype(float)
    state = static_state(scene, k, **solve_options(cfg))
    if not state.converged:
        raise UserError(f"{config}: the solve of {bits} did not reach a stable state ({state.reason}); nothing was "
                        "written")
    n = scene.n
    unit = scene.f_in or 1.0
    q = np.empty(2 * n + 1)
    q[:2 * n] = state.q[:2 * n]
    q[2 * n] = state.q[2 * n] if scene.free_top else scene.height
    force = state.contact_force / unit
    contacts = SimpleNamespace(i=state.contact_i, j=state.contact_j, force=force)
    per_disk = np.zeros(n)
    np.add.at(per_disk, state.contact_i, force)
    pairs = state.contact_j >= 0
    np.add.at(per_disk, state.contact_j[pairs], force[pairs])
    view = SimpleNamespace(n=n, radius=scene.radius, width=scene.width, active=scene.active, points=scene.points,
                           f_in=unit)
    write_vtk(path, view, q, k, contacts, SimpleNamespace(contact_sum=per_disk[None, :]))
    return {"contacts": int(state.contact_i.size), "wall_contacts": int((state.contact_j < 0).sum()),
            "residual": float(state.residual / state.force_scale),
            "units": "F_i" if scene.f_in is not None else ("k_soft D^2" if scene.laws.normal == "hertz" else "k_soft D")}
