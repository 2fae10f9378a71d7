"""``granforce export`` of a composed scene (docs/scenes.md): the pattern solved by the composed
static solver, written by granforce.io.export's VTK writer (forces over F_i under a load, else
in the law's units: a box has no F_i; the top wall's contact points at its solved height (free)
or at the box's (fixed)) and by granforce.io.lammps_composed as a LAMMPS data file and input.
With friction the pattern is relaxed by granforce.dem.composed.friction, and the LAMMPS files
are that relaxation's start and protocol (its end is where the path leads).

With load_cases, one case (``case``, an index into them; the first by default) is exported:
frictionless, the pattern solved in that case's scene (its top load and point loads,
granforce.config.build.composed_case_scenes), as ``simulate`` solves it there; with friction,
the last state of that case's ramp (granforce.config.composed.case_paths), as ``simulate``
ramps it, as VTK only (the LAMMPS deck's stages carry no presses)."""
from __future__ import annotations

from types import SimpleNamespace

import numpy as np

from granforce.dem.composed.batch import force_unit
from granforce.dem.geometry.boundary import BOTTOM
from granforce.errors import UserError


def _title(cfg, config, bits: str, case: int | None = None) -> str:
    s = cfg.scene
    text = f"granforce export {config} --genome {bits}; {s.composed_label}"
    if case is not None and cfg.load_cases:
        c = cfg.load_cases[case]
        text += f"; load case {c.name} ({len(c.points)} point load{'' if len(c.points) == 1 else 's'})"
    if s.friction is not None:
        f = s.friction
        text += f", friction mu {f.mu!r}, mu_wall {f.mu_wall!r} ({f.tangential}, kt_ratio {f.kt_ratio!r})"
    if s.boundary.top == "load":
        load = float(s.loads()[0])
        if case is not None and cfg.load_cases:
            load = cfg.load_cases[case].top_load(load)
        text += f"; top wall load {load!r}"
    return text


def solve_composed(cfg, config, bits: str, case: int = 0):
    """(scene, k, state) of ``bits`` on the config's composed scene (load case ``case``'s where it
    has load_cases), frictionless; refused where the solve does not reach a stable state."""
    from granforce.config.build import composed_case_scenes
    from granforce.config.composed import solve_options
    from granforce.dem.composed.static import static_state

    scene = composed_case_scenes(cfg)[case]
    g = np.frombuffer(bits.encode("ascii"), np.uint8) - 48
    k = scene.stiffness(g).astype(float)
    state = static_state(scene, k, **solve_options(cfg))
    if not state.converged:
        raise UserError(f"{config}: the solve of {bits} did not reach a stable state ({state.reason}); nothing was "
                        "written")
    return scene, k, state


def composed_export(cfg, config, bits: str, lammps_out, vtk_out, case: int = 0) -> dict:
    """Solve ``bits`` (frictionless; in load case ``case``) and write the LAMMPS files and/or the
    VTK file."""
    from granforce.dem.composed import friction as cf
    from granforce.io.export import write_pair
    from granforce.io.lammps_composed import composed_data, composed_input

    scene, k, state = solve_composed(cfg, config, bits, case)
    n = scene.n
    top = float(state.q[2 * n]) if scene.free_top else float(scene.height)
    if lammps_out is not None:
        from granforce.io.export import lammps_input_path

        title = _title(cfg, config, bits, case)
        note = (f"the state: granforce's solved static state (the composed static solver, residual "
                f"{float(state.residual / state.force_scale):.1e} of the force scale {state.force_scale!r})")
        write_pair(lammps_out, composed_data(scene, k, state.q, top, title, lammps_input_path(lammps_out).name,
                                             note=note),
                   composed_input(scene, k, top, lammps_out.name, title, cf.md_step(scene, k)))
    if vtk_out is not None:
        _write_vtk(scene, k, state, top, vtk_out)
    floor = state.wall_forces(BOTTOM)[scene.bottom] / force_unit(scene)
    return {"contacts": int(state.contact_i.size), "wall_contacts": int((state.contact_j < 0).sum()),
            "residual": float(state.residual / state.force_scale),
            "units": cf.units(scene), "forces": floor.tolist()}


def composed_vtk(cfg, config, bits: str, path) -> dict:
    """Solve ``bits`` on the config's composed scene and write ``path`` (.vtp, .vtu, .vtk)."""
    return composed_export(cfg, config, bits, None, path)


def _write_vtk(scene, k, state, top: float, path) -> None:
    state_vtk(scene, k, state.q, top, state.contact_i, state.contact_j, state.contact_force, None, path)


def state_vtk(scene, k, q, top: float, i, j, force, tangential, path) -> None:
    """One state for ParaView: each contact's normal force (``force``, over F_i under a load,
    else in the law's units; a wall w as j = -1 - w) and, with friction, its tangential spring
    force (``tangential``)."""
    from granforce.io.export import write_vtk

    n = scene.n
    unit = scene.f_in or 1.0
    view_q = np.empty(2 * n + 1)
    view_q[:2 * n] = q[:2 * n]
    view_q[2 * n] = top
    force = force / unit
    contacts = SimpleNamespace(i=i, j=j, force=force, tangential=None if tangential is None else tangential / unit)
    per_disk = np.zeros(n)
    np.add.at(per_disk, i, force)
    pairs = j >= 0
    np.add.at(per_disk, j[pairs], force[pairs])
    view = SimpleNamespace(n=n, radius=scene.radius, width=scene.width, active=scene.active, points=scene.points,
                           f_in=unit)
    write_vtk(path, view, view_q, k, contacts, SimpleNamespace(contact_sum=per_disk[None, :]))


def _write_frictional_vtk(scene, k, friction, state, path) -> None:
    from granforce.dem.composed import friction as cf

    n = scene.n
    i, j, fn, ft = cf.frictional_contacts(scene, k, friction, state)
    top = state.q[2 * n] if scene.free_top else scene.height
    state_vtk(scene, k, state.q, top, i, np.where(j >= n, -1 - (j - n), j), fn, ft, path)


def composed_friction_export(cfg, config, bits: str, lammps_out, vtk_out, case: int | None = None) -> dict:
    """Relax ``bits`` on the config's composed scene with friction (as simulate does) and write
    the LAMMPS files of that relaxation (its start in the data file, its protocol in the input)
    and/or its relaxed state as VTK. With load cases, ``case``'s ramp (its presses raised with
    the top load), its last state as VTK only."""
    from granforce.config.composed import case_paths, composed_scene_from_config, relax_options
    from granforce.dem.composed import friction as cf
    from granforce.io.export import write_pair
    from granforce.io.lammps_composed import refuse_buckled

    scene = composed_scene_from_config(cfg)
    friction = cfg.scene.friction.law()
    g = np.frombuffer(bits.encode("ascii"), np.uint8) - 48
    k = scene.stiffness(g).astype(float)
    options = relax_options(cfg)
    points = None
    if cfg.load_cases:
        if lammps_out is not None:   # the CLI refuses it before anything is written
            raise UserError(f"--lammps {lammps_out}: the deck's stages carry no load case's presses")
        _, loads, points = case_paths(cfg, scene)[0 if case is None else case]
    else:
        # under a free top a load sweep is the relaxation's ramp (as simulate relaxes it)
        loads = np.asarray(cfg.scene.loads(), dtype=float) if scene.free_top and len(cfg.scene.loads()) > 1 else None
    run = cf.relax(scene, k, friction, loads, points=points, **options)
    last = run.stages[-1]
    if not run.converged:
        raise UserError(f"{config}: the relaxation of {bits} did not converge ({last.reason}); nothing was written")
    refuse_buckled(run, config, bits)
    if vtk_out is not None:
        _write_frictional_vtk(scene, k, friction, last.state, vtk_out)
    if lammps_out is not None:
        title = _title(cfg, config, bits)
        write_pair(lammps_out, *relaxation_deck(scene, k, friction, run, options, title, lammps_out))
    contacts = cf.contact_forces_of(scene, k, friction, last.state)
    n = scene.n
    return {"contacts": len(contacts), "wall_contacts": sum(j >= n for _, j in contacts),
            "residual": float(last.residual), "units": run.units, "stages": len(run.stages),
            "md_steps": int(sum(s.md_steps for s in run.stages)), "sliding": int(last.sliding),
            "forces": last.floor.tolist()}


def relaxation_deck(scene, k, friction, run, options: dict, title: str, lammps_out) -> tuple[str, str]:
    """(data file, input) of a frictional relaxation ``run`` (granforce.dem.composed.friction.relax's,
    with ``options`` its ramp_steps, tol and max_steps): its start in the data file, its stages in
    the input, and where granforce's stages ended in the data file's header, to compare."""
    from granforce.dem.composed import friction as cf
    from granforce.dem.composed.friction import with_load
    from granforce.io.export import lammps_input_path
    from granforce.io.lammps_composed import composed_data, composed_input

    dt = cf.md_step(scene, k)
    n = scene.n
    top = float(scene.top_start) if scene.free_top else float(scene.height)
    stages = [(s.load, options["tol"] * cf.force_scale(with_load(scene, s.load), k)) for s in run.stages]
    last = run.stages[-1]
    end = ("top y " + repr(float(last.state.q[2 * n])) + ", ") if scene.free_top else ""
    if len(stages) == 1:
        note = (f"the state: the start of granforce's frictional relaxation (at rest, every spring unstretched); the "
                f"input relaxes it, as granforce.dem.composed.friction.relax does in {last.md_steps} md steps of "
                f"{dt!r} to {end}residual {last.residual:.1e} of the force scale {cf.force_scale(scene, k)!r}")
    else:
        done = np.cumsum([s.md_steps for s in run.stages])
        note = (f"the state: the start of granforce's frictional ramp (at rest, every spring unstretched); the input "
                f"runs its {len(stages)} stages, each one's load reached over {options['ramp_steps']} md steps of "
                f"{dt!r} and relaxed, as granforce.dem.composed.friction.relax does; granforce's stages end at md "
                "step, top y: " + "; ".join(f"{int(d)}, {float(s.state.q[2 * n])!r}"
                                             for d, s in zip(done, run.stages)))
    data = composed_data(scene, k, scene.q0, top, title, lammps_input_path(lammps_out).name, friction, note)
    deck = composed_input(scene, k, top, lammps_out.name, title, dt, friction,
                          {"tol_abs": stages[0][1] if len(stages) == 1 else stages[-1][1],
                           "max_steps": options["max_steps"], "stages": stages,
                           "ramp_steps": options["ramp_steps"]})
    return data, deck
