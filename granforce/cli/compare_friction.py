"""``granforce compare --config FRICTION.yaml``: the experiments against the frictional ramp."""
from __future__ import annotations

import numpy as np
from rich.table import Table

from granforce.cli.common import check_new_output, emit_json, out_console
from granforce.errors import UserError

TRAVEL_N = (4.0, 10.0)


def compare_friction(config, cfg, experiments, threshold: float, plot, overwrite: bool, json_out: bool) -> None:
    from granforce.experiments.compare_friction import friction_comparison
    from granforce.config import scene_from_config
    from granforce.config.build import refuse_unused_keys

    refuse_unused_keys(cfg, "compare --config of a friction scene", config)
    if len(cfg.scene.loads()) < 3:
        raise UserError(f"{config}: a friction scene is compared along its ramp: give scene.load as "
                        "{start, stop, count} (configs/friction_ramp.yaml)")
    if not threshold >= 0:
        raise UserError(f"--threshold {threshold}: must be >= 0")
    plot = check_new_output(plot, overwrite, figure=True)
    friction = cfg.scene.friction.law()
    units = cfg.scene.units
    from granforce.config import ensemble_scenes

    draws = ensemble_scenes(cfg) if cfg.scene.ensemble is not None else []
    rows = friction_comparison(experiments, scene_from_config(cfg), friction, cfg.scene.loads(), cfg.scene.ramp_steps,
                               cfg.solver.tol, cfg.solver.max_steps, units, threshold, TRAVEL_N, draws)
    if plot is not None:
        from granforce.plots.compare import friction_compare_figure

        friction_compare_figure(plot, rows, friction.mu, threshold, TRAVEL_N)
    mu = friction.mu

    def num(v):
        return None if v is None or not np.isfinite(v) else float(v)

    payload = {
        "threshold_N": threshold, "friction": {"mu": mu, "mu_wall": friction.mu_wall,
                                               "tangential": friction.tangential, "kt_ratio": friction.kt_ratio},
        "travel_N": list(TRAVEL_N), "k_soft_MPa": units.k_soft_MPa,
        "packings": [{
            "name": r.packing.name, "genome": r.packing.genome,
            "O0_exp": r.exp.slope, "O0_exp_err": r.exp.slope_err, "O0_exp_paper": r.packing.o_exp_paper,
            "slope_mu0": None if r.slope[0.0] is None else r.slope[0.0].slope,
            "slope_mu": None if r.slope[mu] is None else r.slope[mu].slope,
            "first_rearranged_N_mu0": r.first_rearranged_N[0.0], "first_rearranged_N_mu": r.first_rearranged_N[mu],
            "travel_exp_mm": [num(t) for t in r.travel_exp_mm], "travel_sim_mm": num(r.travel_sim_mm),
            "modulus_scale_for_travel": num(r.travel_scale),
            "ensemble": None if not draws else _spread(r.ensemble_slopes),
            "ramp_loads_N": r.loads_N.tolist(),
            "ramp_O0_mu0": [num(v) for v in r.fo3[0.0]], "ramp_O0_mu": [num(v) for v in r.fo3[mu]],
        } for r in rows],
    }
    if json_out:
        emit_json(payload)
        return

    t = Table(title=f"granforce compare: Fig. 4 against the Instron ramp (mu {mu:g}, mu_wall {friction.mu_wall:g}; "
                    f"slopes above {threshold:g} N; travel {TRAVEL_N[0]:g}-{TRAVEL_N[1]:g} N)")
    for col in ("packing", "O0_exp", "slope mu 0", f"slope mu {mu:g}", "rearranged mu 0", f"rearranged mu {mu:g}",
                "travel exp (mm)", "travel sim (mm)", "modulus x for travel"):
        t.add_column(col, justify="left" if col == "packing" else "right")
    for r in rows:
        exp_t = [v for v in r.travel_exp_mm if np.isfinite(v)]
        t.add_row(r.packing.name, f"{r.exp.slope:.3f} ± {r.exp.slope_err:.3f}",
                  "-" if r.slope[0.0] is None else f"{r.slope[0.0].slope:.3f}",
                  "-" if r.slope[mu] is None else f"{r.slope[mu].slope:.3f}",
                  "never" if r.first_rearranged_N[0.0] is None else f"{r.first_rearranged_N[0.0]:.2f} N",
                  "never" if r.first_rearranged_N[mu] is None else f"{r.first_rearranged_N[mu]:.2f} N",
                  f"{min(exp_t):.2f}-{max(exp_t):.2f}" if exp_t else "-",
                  "-" if not np.isfinite(r.travel_sim_mm) else f"{r.travel_sim_mm:.2f}",
                  "-" if not np.isfinite(r.travel_scale) else f"{r.travel_scale:.2f}")
    out_console.print(t)
    if draws:
        e = Table(title=f"ensemble: {len(draws)} draws of polydispersity {cfg.scene.polydispersity:g} "
                        f"(seeds {cfg.scene.seed}..{cfg.scene.seed + len(draws) - 1}), slope mu {mu:g} above "
                        f"{threshold:g} N")
        for col in ("packing", "mean", "std", "min", "max", "rearranged draws"):
            e.add_column(col, justify="left" if col == "packing" else "right")
        for r in rows:
            sp = _spread(r.ensemble_slopes)
            e.add_row(r.packing.name, *(("-" if sp[k] is None else f"{sp[k]:.3f}") for k in ("mean", "std", "min", "max")),
                      str(sp["rearranged"]))
        out_console.print(e)
    out_console.print("slope mu 0 is fitted over every converged step, rearranged or not; with friction over the "
                      "steps before any rearrangement. 'modulus x for travel': the common stiffness scale at which "
                      "the simulated top wall travels what the Instron crosshead did")


def _spread(slopes: np.ndarray) -> dict:
    ok = slopes[np.isfinite(slopes)]
    stat = (lambda f: float(f(ok)) if ok.size else None)   # noqa: E731
    return {"mean": stat(np.mean), "std": stat(np.std), "min": stat(np.min), "max": stat(np.max),
            "rearranged": int((~np.isfinite(slopes)).sum()), "slopes": [None if not np.isfinite(v) else float(v)
                                                                        for v in slopes]}
