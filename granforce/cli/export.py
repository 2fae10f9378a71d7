"""granforce export: a scene and its solved state as a LAMMPS data file and as VTK for ParaView."""
from __future__ import annotations

from pathlib import Path
from typing import Optional

import numpy as np
import typer

from granforce.cli.app import app
from granforce.cli.common import check_new_output, emit_json, out_console
from granforce.errors import UserError


@app.command("export")
def export_cmd(
    config: Path = typer.Argument(..., help="YAML case definition (a lattice or a scene.disks file)."),
    genome: str = typer.Option(..., "--genome", help="The pattern (N bits, 1 = stiff) or a name: C*, C1*, ..."),
    lammps_out: Optional[Path] = typer.Option(None, "--lammps", help="LAMMPS data file (atom_style sphere, 2D); "
                                              "its input (pair_coeff, walls, point loads) is written beside it as "
                                              "FILE.data.in."),
    vtk_out: Optional[Path] = typer.Option(None, "--vtk", help="VTK for ParaView: .vtp (XML PolyData), .vtu (XML unstructured grid) or .vtk (legacy)."),
    case: Optional[str] = typer.Option(None, "--case",
                                       help="The load case (load_cases' name) to solve; default the first."),
    overwrite: bool = typer.Option(False, "--overwrite", help="Replace existing output files."),
    json_out: bool = typer.Option(False, "--json", help="Print one JSON object instead of a summary."),
):
    """Solve one pattern and export the scene and its state: --lammps FILE.data, --vtk FILE.vtp."""
    from granforce.cli.simulate import resolve_genome_arg
    from granforce.config import case_names, case_scenes, load_config, solver_settings
    from granforce.config.build import check_one_state, refuse_unused_keys
    from granforce.dem.geometry.network import contact_list
    from granforce.dem.solve import solve
    from granforce.io.export import lammps_input_path, vtk_format, write_lammps, write_vtk

    if lammps_out is None and vtk_out is None:
        raise UserError("give --lammps FILE.data and/or --vtk FILE.vtp: export writes nothing else")
    cfg, _text = load_config(config)
    refuse_unused_keys(cfg, "export", config)
    if cfg.scene.is_vibration:
        raise UserError(f"{config}: export takes the force scene (a lattice or scene.disks), not the vibration scene")
    check_one_state(cfg, "export", config)
    bits = resolve_genome_arg(genome, cfg.scene.n_particles)
    names = case_names(cfg)
    if case is not None and case not in names:
        raise UserError(f"--case {case}: {config} has no such load case (its cases: {', '.join(names)})")
    index = 0 if case is None else names.index(case)
    lammps_out = check_new_output(lammps_out, overwrite)
    lammps_in = None
    if lammps_out is not None:
        lammps_in = lammps_input_path(lammps_out)
        if vtk_out is not None and vtk_out.resolve() == lammps_in.resolve():
            raise UserError(f"{vtk_out}: --vtk would write over the LAMMPS input that --lammps {lammps_out} writes "
                            "beside it; name another file")
        check_new_output(lammps_in, overwrite)
    vtk_out = check_new_output(vtk_out, overwrite)
    if vtk_out is not None:
        vtk_format(vtk_out)
    try:
        import meshio  # noqa: F401
    except ImportError:   # pragma: no cover - a dependency; a broken install says so in one line
        raise UserError("export needs meshio (a granforce dependency): pip install meshio") from None
    if cfg.scene.is_composed:
        return _export_composed(cfg, config, bits, lammps_out, vtk_out, json_out, index, names[index])
    if cfg.scene.friction is not None:
        return _export_frictional(cfg, config, bits, lammps_out, vtk_out, json_out,
                                  index if cfg.load_cases else None, names[index])
    settings = solver_settings(cfg, source=config)
    scene = case_scenes(cfg)[index]
    g = (np.frombuffer(bits.encode("ascii"), np.uint8) - 48)[None, :]
    res = solve(scene, g, settings)
    if not res.converged[0]:
        raise UserError(f"{config}: the solve of {bits} did not converge ({res.reason(0)}); nothing was written")
    q = res.q[0]
    k = scene.stiffness(g)[0]
    contacts, loads = contact_list(scene, g, res.q, normals=False)
    pressed = int(np.any(scene.points != 0.0, axis=1).sum())
    title = (f"granforce export {config} --genome {bits}{'' if case is None else f' --case {case}'}; load case "
             f"{names[index]}: top wall load {scene.load!r}, {pressed} point load{'' if pressed == 1 else 's'}; "
             f"k_ratio {scene.k_ratio!r}")
    if lammps_out is not None:
        write_lammps(lammps_out, scene, q, g[0], title)
    if vtk_out is not None:
        write_vtk(vtk_out, scene, q, k, contacts, loads)
    summary = {"genome": bits, "case": names[index], "n": scene.n, "contacts": int(contacts.i.size),
               "wall_contacts": int((contacts.j < 0).sum()), "residual": float(res.residual[0]),
               "lammps": str(lammps_out) if lammps_out else None,
               "lammps_input": str(lammps_in) if lammps_in else None, "vtk": str(vtk_out) if vtk_out else None}
    if json_out:
        emit_json(summary)
        return
    written = ", ".join(str(p) for p in (lammps_out, lammps_in, vtk_out) if p is not None)
    out_console.print(f"{written}: {scene.n} disks, {summary['contacts']} contacts ({summary['wall_contacts']} with "
                      f"walls), residual {summary['residual']:.1e} F_i", highlight=False)


def _export_composed(cfg, config, bits: str, lammps_out, vtk_out, json_out: bool, case: int, name: str) -> None:
    """A composed scene (granforce.pipeline.composed.export), load case ``case`` where it has load cases."""
    from granforce.config.build import refuse_static_gate
    from granforce.io.export import lammps_input_path
    from granforce.pipeline.composed.export import composed_export, composed_friction_export

    refuse_static_gate(cfg)
    s = cfg.scene
    if s.friction is not None:
        if cfg.load_cases and lammps_out is not None:
            raise UserError(f"--lammps {lammps_out}: the deck runs {config}'s relaxation without a load case's "
                            f"presses; --vtk writes the last state of load case {name}'s ramp")
        done = composed_friction_export(cfg, config, bits, lammps_out, vtk_out, case)
    else:
        done = composed_export(cfg, config, bits, lammps_out, vtk_out, case)
    lammps_in = lammps_input_path(lammps_out) if lammps_out is not None else None
    summary = {"genome": bits, "case": name, "n": cfg.scene.n_particles, **done,
               "lammps": str(lammps_out) if lammps_out else None,
               "lammps_input": str(lammps_in) if lammps_in else None, "vtk": str(vtk_out) if vtk_out else None}
    if json_out:
        emit_json(summary)
        return
    written = ", ".join(str(p) for p in (lammps_out, lammps_in, vtk_out) if p is not None)
    stages = summary.get("stages", 1)
    path = f"a ramp of {stages} stages" if stages > 1 else "a relaxation"
    what = (f"{path} of {summary['md_steps']} md steps (the LAMMPS files its start, the VTK file its end), "
            "whose end has " if s.friction is not None else "")
    out_console.print(f"{written}: {summary['n']} disks, {what}{summary['contacts']} contacts "
                      f"({summary['wall_contacts']} with walls), forces in {summary['units']}, residual "
                      f"{summary['residual']:.1e}", highlight=False)


def _export_frictional(cfg, config, bits: str, lammps_out, vtk_out, json_out: bool, case: int | None,
                       name: str) -> None:
    """The paper's scene with friction: its ramp as a LAMMPS deck
    (granforce.pipeline.friction.lammps) and its ramp's last state as VTK
    (granforce.pipeline.friction.states.frictional_export); with load cases, load case ``case``'s
    last state as VTK."""
    from granforce.io.export import lammps_input_path
    from granforce.pipeline.friction.lammps import frictional_ramp_deck
    from granforce.pipeline.friction.states import frictional_export

    if case is not None and lammps_out is not None:
        raise UserError(f"--lammps {lammps_out}: the deck runs the ramp of {config}'s scene itself, without a load "
                        f"case's presses; --vtk writes the state of load case {name}")
    deck = frictional_ramp_deck(cfg, config, bits, lammps_out) if lammps_out is not None else {}
    done = frictional_export(cfg, bits, vtk_out, case) if vtk_out is not None else {}
    lammps_in = lammps_input_path(lammps_out) if lammps_out is not None else None
    summary = {"genome": bits, "case": name, "n": cfg.scene.n_particles, "units": "F_i", **done, **deck,
               "lammps": str(lammps_out) if lammps_out else None,
               "lammps_input": str(lammps_in) if lammps_in else None, "vtk": str(vtk_out) if vtk_out else None}
    if json_out:
        emit_json(summary)
        return
    lines = []
    if lammps_out is not None:
        lines.append(f"{lammps_out}, {lammps_in}: {summary['n']} disks, the frictional ramp's {deck['stages']} stages "
                     f"({deck['md_steps']} md steps) from the touching lattice")
    if vtk_out is not None:
        whose = "the frictional ramp's" if case is None else f"load case {name}'s frictional ramp's"
        lines.append(f"{vtk_out}: {whose} last state (F_i = {done['f_in']:g}): {done['contacts']} "
                     f"contacts ({done['wall_contacts']} with walls), forces over F_i")
    out_console.print("\n".join(lines), highlight=False)
