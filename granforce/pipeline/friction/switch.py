"""``granforce switch --from A --to B`` (the plan, not in place) on a friction scene: the paper's
protocol for a freshly assembled packing, each pattern relaxed along the scene's own ramp (or a
fixed box's one relaxation) as ``simulate`` relaxes it, its springs included. The plan reports
what to heat and to let cool, each packing's floor forces and objectives (as the searches value
them), and the heat model's schedule on the two frictional states' contact networks.

No TOPSIS pick: a friction scene's searches value one objective along the ramp, so they have no
flips front to pick from; the target is named.
"""
from __future__ import annotations

import numpy as np

from granforce.genome import genome_to_str, parse_genome
from granforce.pipeline.friction.states import ramp_options, ramped_states


def friction_switch_plan(cfg, start: str, target: str, source) -> dict:
    """The plan's JSON (as ``switch --json`` prints it): from, to, heat, cool, changes,
    forces_before, forces_after (over F_i under a load, the law's units in a box), the config's
    objectives of each, and the heat model's schedule (granforce.pipeline.switch.heat_json)."""
    from granforce.config import problem_from_config, thermal_params
    from granforce.design.heat import network_of
    from granforce.design.switching import particle_changes
    from granforce.pipeline.switch import heat_json
    from granforce.thermal import plan_switch

    prob = problem_from_config(cfg, what="switch")
    genomes = [parse_genome(g, prob.n) for g in (start, target)]
    if cfg.scene.is_composed:
        from granforce.pipeline.composed.thermal import relaxed_stage, scene_keys

        scene = prob.scene
        stages = [relaxed_stage(cfg, scene, genome_to_str(g), source) for g in genomes]
        qs, forces = [s.state.q for s in stages], [np.asarray(s.floor, float) for s in stages]
        extra = {**scene_keys(scene), "load": None if not scene.free_top else float(stages[-1].load)}
    else:
        from granforce.dem.friction.ramp import bottom_forces

        scene = prob.scene
        options = ramp_options(cfg)
        states = ramped_states(scene, prob.friction, genomes, options)
        qs = [st.q for st in states]
        f_in = scene.with_load(float(options["loads"][-1])).f_in   # the ramp's last load's, not the sweep's first
        forces = [bottom_forces(scene, scene.stiffness(g), st.q, f_in) for g, st in zip(genomes, states)]
        extra = {"load": float(options["loads"][-1])}
    thermal = thermal_params(cfg)
    nets = [network_of(thermal, scene, g, q) for g, q in zip(genomes, qs)]
    active = scene.active
    heat = plan_switch(nets[0], nets[1], thermal, (genomes[0] == 0) & active, (genomes[1] == 0) & active)
    values, ok = prob.evaluator(np.stack(genomes))
    heat_p, cool_p = particle_changes(start, target)
    fr = prob.friction
    return {
        "from": genome_to_str(genomes[0]), "to": genome_to_str(genomes[1]), "heat": heat_p, "cool": cool_p,
        "changes": len(heat_p) + len(cool_p),
        "forces_before": forces[0].tolist(), "forces_after": forces[1].tolist(),
        "objectives_before": {nm: (float(v) if ok[0] else None) for nm, v in zip(prob.names, values[0])},
        "objectives_after": {nm: (float(v) if ok[1] else None) for nm, v in zip(prob.names, values[1])},
        **heat_json(heat),
        "friction": {"mu": fr.mu, "mu_wall": fr.mu_wall, "tangential": fr.tangential, "kt_ratio": fr.kt_ratio},
        **extra,
    }


def friction_switch_from_front(cfg, front, start: str, weights, source) -> dict:
    """The plan (friction_switch_plan) to the TOPSIS pick of ``front`` (a force-against-flips
    front, granforce.io.switch_h5.RunFront) with ``weights`` (W_flips, W_force), and the ranking's
    keys beside it."""
    from granforce.search.topsis import rank_front

    ranking = rank_front(list(front.genomes), front.flips, front.values, weights, cfg.switch.normalize)
    payload = friction_switch_plan(cfg, start, ranking.genomes[ranking.best], source)
    return {**payload, "weights": list(weights), "normalize": cfg.switch.normalize,
            "score": float(ranking.result.scores[ranking.best]), "candidates": len(ranking.genomes)}
