"""Drive ``granforce simulate`` from a config: a batch of genomes solved on every load case, one
genome's load sweep, or one genome's friction ramp on every draw of ``scene.ensemble``; each
with its summary as JSON (and the first two with their file and figure)."""
from __future__ import annotations

import time
from dataclasses import dataclass
from pathlib import Path
from typing import Callable, Optional

import numpy as np

from granforce.config import (HOLDABLE_MAX, bound_specs, case_names, case_scenes, ensemble_scenes, objective_specs,
                              pattern_constraints, scene_from_config, solver_settings)
from granforce.config.build import friction_case_paths
from granforce.dem.solve import OVERLAP_BOUND
from granforce.design.evaluate import Simulation, SweepResult, simulate_genomes, sweep_load
from granforce.design.executor import make_executor
from granforce.design.objectives import quantity_value
from granforce.errors import UserError
from granforce.genome import genome_to_str
from granforce.io.simulate_h5 import write_simulation, write_sweep


def bound_limit(v: float) -> Optional[float]:
    """A bound's end as JSON: None where the bound is open (infinite, or past HOLDABLE_MAX)."""
    return float(v) if np.isfinite(v) and v < HOLDABLE_MAX else None


@dataclass(frozen=True, eq=False)
class BatchSummary:
    cfg: object
    scene: object                 # the first load case's scene, for the figure
    rows: np.ndarray              # (g, n) the genomes as given
    run: Simulation
    seconds: float                # the solves' wall time

    @property
    def cases(self) -> Optional[list]:
        """The load cases' names, where the config has load_cases."""
        return case_names(self.cfg) if self.cfg.load_cases else None

    def to_json(self) -> dict:
        run = self.run
        r = run.result
        out = {"n": len(r), "n_converged": int(run.converged.sum()),
               "max_residual": float(r.residual.max()) if len(r) else 0.0,
               "n_multistable": int(r.multistable.sum()), "n_unstable": int((~r.stable).sum()),
               "n_past_contact_law": int(run.past_law.sum()), "seconds": self.seconds}
        if run.constrained:
            out["n_feasible"] = int(run.feasible.sum())
        if len(r) == 1:
            out.update(self._single_json())
        return out

    def _single_json(self) -> dict:
        run, cases = self.run, self.cases
        r = run.result
        out = {"genome": genome_to_str(r.genomes[0]), "converged": bool(run.converged[0]),
               "rearranged": bool(r.rearranged[0]), "stable": bool(r.stable[0]),
               "multistable": bool(r.multistable[0]), "residual": float(r.residual[0]),
               "iterations": int(r.iterations[0]), "overlap_max": _num(run.overlap_max[0]),
               "past_contact_law": bool(run.past_law[0])}
        if not run.converged[0]:
            out["reason"] = run.reason(0)
        out["forces"] = [float(v) for v in r.forces[0]]
        out["forces_N"] = [float(v) for v in self.cfg.scene.units.force_N(r.forces[0] * r.f_in)]
        first = _case_json(run, 0)
        out["contact_max"] = first["contact_max"]
        out["contact_sum"] = first["contact_sum"]
        out["objectives"] = {s.name: float(run.objectives[0, c]) for c, s in enumerate(run.specs)}
        if run.bounds:
            out["bounds"] = {spec.name: {"value": float(run.bound_values[0, c]), "min": bound_limit(lo),
                                         "max": bound_limit(hi)} for c, (spec, lo, hi) in enumerate(run.bounds)}
        if run.fixed:
            out["fixed"] = {str(p + 1): "stiff" if bit else "soft" for p, bit in sorted(run.fixed.items())}
        if run.constrained:
            out["feasible"] = bool(run.feasible[0])
        if cases is not None:
            out["cases"] = {name: _case_json(run, c) for c, name in enumerate(cases)}
        if r.multistable[0]:
            out["other_state_forces"] = [float(v) for v in r.alt_forces[0]]
        if len(run.rattlers):
            out["rattlers"] = [int(p) + 1 for p in run.rattlers]
        return out

    def write(self, path: Path, config_text: str) -> None:
        write_simulation(path, self.run, self.cfg, config_text, case_names(self.cfg))

    def draw(self, path: Path) -> None:
        """The single genome's packing and force network, the outputs and every named particle marked."""
        from granforce.plots.packing import packing_figure

        run, specs = self.run, self.run.specs
        outputs = sorted({p for s in specs if s.kind == "force" and s.wall == "bottom" and s.case == 0
                          for p in s.particles})
        named = sorted({p for s in specs if s.solved and s.case == 0 for p in s.particles})
        packing_figure(path, self.scene, run.result.q[0], run.result.genomes[0], run.network, run.result.forces[0],
                       outputs, title=genome_to_str(self.rows[0]), carried=run.case_loads(0).contact_sum[0],
                       ringed=named)


def _case_json(run: Simulation, case: int) -> dict:
    r = run.results[case]
    loads = run.case_loads(case)
    out = {"forces": [float(v) for v in r.forces[0]],
           "contact_max": [float(v) for v in loads.contact_max[0]],
           "contact_sum": [float(v) for v in loads.contact_sum[0]],
           "converged": bool(r.usable[0]), "rearranged": bool(r.rearranged[0]), "f_in": float(r.f_in),
           "overlap_max": _num(r.overlap_max[0]), "past_contact_law": bool(r.converged[0] and r.past_law[0])}
    if not r.usable[0]:
        out["reason"] = r.unusable_reason(0)
    return out


@dataclass(frozen=True, eq=False)
class SweepSummary:
    cfg: object
    sweep: SweepResult
    seconds: float
    specs: list = ()              # the objectives, valued at every load step

    def objective_values(self) -> dict:
        """{name: one value per load step (NaN where the step did not converge)}."""
        sweep = self.sweep
        g = np.frombuffer(sweep.genome.encode("ascii"), np.uint8)[None, :] - np.uint8(48)
        return {spec.name: np.array([quantity_value(spec, g, f[None, :])[0] if ok else np.nan
                                     for f, ok in zip(sweep.forces, sweep.converged)]) for spec in self.specs}

    def to_json(self) -> dict:
        sweep = self.sweep
        return {"n": len(sweep.loads), "n_converged": int(sweep.converged.sum()),
                "max_residual": float(sweep.residual.max()), "loads": sweep.loads.tolist(),
                "forces": sweep.forces.tolist(), "network_changed": np.flatnonzero(sweep.network_changed).tolist(),
                "overlap_max": [_num(v) for v in sweep.overlap_max],
                "past_contact_law": np.flatnonzero(sweep.overlap_max > OVERLAP_BOUND).tolist(),
                "objectives": {name: [_num(v) for v in values] for name, values in self.objective_values().items()},
                "seconds": self.seconds}

    def write(self, path: Path, config_text: str) -> None:
        write_sweep(path, self.sweep, self.cfg, config_text)

    def draw(self, path: Path) -> None:
        from granforce.plots.packing import sweep_figure

        sweep_figure(path, self.sweep, self.cfg.scene.units)


def _setup(cfg, threads, source=None):
    return objective_specs(cfg), solver_settings(cfg, threads, source), scene_from_config(cfg)


def _num(v: float) -> Optional[float]:
    return float(v) if np.isfinite(v) else None


def simulate_sweep(cfg, genome: str, threads: Optional[int] = None, source="the config") -> SweepSummary:
    """One genome solved at every load of the config's sweep (scene.load with start/stop/count),
    its objectives valued at every step."""
    specs, settings, scene = _setup(cfg, threads, source)
    for c, spec in enumerate(specs):
        if spec.needs_loads:
            # a sweep step keeps the bottom wall's forces only, not the contact report
            raise UserError(f"{source}: key 'objectives.{c}': simulate's load sweep values objectives of the "
                            f"bottom wall's forces, counts and flips, not {spec.name} ({spec.kind}"
                            f"{' on the ' + spec.wall + ' wall' if spec.kind == 'force' else ''}); simulate it "
                            "at one load")
    t0 = time.perf_counter()
    sweep = sweep_load(scene, genome, cfg.scene.loads(), settings)
    return SweepSummary(cfg, sweep, time.perf_counter() - t0, specs)


def simulate_batch(cfg, rows: np.ndarray, threads: Optional[int] = None, scheduler: Optional[str] = None,
                   with_contacts: bool = False, progress: Callable[[int, int], None] | None = None,
                   source="the config") -> BatchSummary:
    """Every genome of ``rows`` solved on every load case, with the config's objectives, bounds and
    fixed particles; a single genome keeps its network and loads (``with_contacts``: every
    genome's contacts, for the file)."""
    specs, settings, scene = _setup(cfg, threads, source)
    t0 = time.perf_counter()
    executor = make_executor("dask" if scheduler else cfg.executor.kind, scheduler or cfg.executor.address)
    try:
        run = simulate_genomes(case_scenes(cfg), rows, settings, specs, with_network=len(rows) == 1,
                               executor=executor, bounds=bound_specs(cfg), with_loads=len(rows) == 1,
                               with_contacts=with_contacts, progress=progress, fixed=pattern_constraints(cfg).fixed)
    except NotImplementedError as exc:
        raise UserError(f"{source}: {exc}") from None
    finally:
        executor.close()
    return BatchSummary(cfg, scene, rows, run, time.perf_counter() - t0)


def ramp_specs(cfg) -> list:
    """The objectives valued on a friction scene's ramps: the config's own (the paper's O0-O2 are
    static values, not a ramp's)."""
    return objective_specs(cfg) if cfg.objectives else []


def slope_values(spec, ramps) -> tuple[list, Optional[str]]:
    """(the slope on every ramp, None where a ramp has none; why the pattern has no value, or
    None). The search's rule (granforce.design.problems.friction): a ramp that did not converge
    up to the range's top, or rearranged inside it, gives the pattern no value."""
    lo, hi = spec.loads
    values, why = [], None
    ramp_of, which = ("a draw's ramp", "a draw") if len(ramps) > 1 else ("the ramp", "the ramp")
    for ramp in ramps:
        inside = (ramp.loads >= lo - 1e-12) & (ramp.loads <= hi + 1e-12)
        if not ramp.converged[ramp.loads <= hi + 1e-12].all():
            values.append(None)
            why = why or f"{ramp_of} did not converge up to the range's top"
        elif ramp.rearranged[inside].any():
            values.append(None)
            why = why or f"{which} rearranged inside the range"
        else:
            values.append(float(np.mean([ramp.slope(p, lo, hi) for p in spec.particles])))
    return values, why


def end_values(spec, g: np.ndarray, ramps: list) -> tuple[list, str]:
    """(a force objective's value on each ramp's last state, None where that ramp did not reach
    it; why not, or "")."""
    values = [float(quantity_value(spec, g, r.forces[-1:])[0]) if r.converged.all() else None for r in ramps]
    return values, ("" if all(v is not None for v in values) else "the ramp did not converge to its last load")


def ramp_objectives(specs, genome: str, ramps: list, over_draws: bool = True) -> dict:
    """{name: {value, reason}} of ``genome``'s objectives on its friction ramps: a slope's value
    over the ramps by its ``over`` (the draws of scene.ensemble), with ``over_draws`` its
    ``over`` and every ramp's value (``draws``) too; a count's or flips' ``value`` alone."""
    out = {}
    g = np.frombuffer(genome.encode("ascii"), np.uint8)[None, :] - np.uint8(48)
    for spec in specs:
        if not spec.solved:
            out[spec.name] = {"value": float(quantity_value(spec, g, None)[0])}
            continue
        values, why = slope_values(spec, ramps) if spec.kind == "slope" else end_values(spec, g, ramps)
        v = np.array([np.nan if x is None else x for x in values])
        value = None if why else float((v.min() if spec.maximize else v.max()) if spec.over == "worst"
                                       else v.mean())
        out[spec.name] = ({"value": value, "over": spec.over, "draws": values, "reason": why} if over_draws
                          else {"value": value, "reason": why})
    return out


@dataclass(frozen=True, eq=False)
class EnsembleSummary:
    """One genome's friction ramp on every draw of scene.ensemble (seeds seed .. seed + size - 1)."""
    cfg: object
    genome: str
    seeds: list
    ramps: list                   # granforce.dem.friction.ramp.Ramp, one per draw
    specs: list                   # the config's objectives (slope, count, flips)
    seconds: float

    def objectives_json(self) -> dict:
        return ramp_objectives(self.specs, self.genome, self.ramps)

    def spread_json(self) -> dict:
        """Per load step and bottom particle, F_o,p / F_i over the draws converged there."""
        forces = np.stack([r.forces for r in self.ramps])                  # (draws, steps, n_bottom)
        ok = np.stack([r.converged for r in self.ramps])                   # (draws, steps)
        stats = {"mean": np.mean, "std": np.std, "min": np.min, "max": np.max}
        out = {k: [f(forces[ok[:, s], s], axis=0).tolist() if ok[:, s].any() else None
                   for s in range(ok.shape[1])] for k, f in stats.items()}
        out["n_draws"] = ok.sum(axis=0).tolist()
        return out

    def to_json(self) -> dict:
        fr, first = self.ramps[0].friction, [r.first_rearranged for r in self.ramps]
        hit = [f for f in first if f is not None]
        draws = []
        for seed, r in zip(self.seeds, self.ramps):
            d = {"seed": seed, "n_converged": int(r.converged.sum()),
                 "forces": [row.tolist() if c else None for row, c in zip(r.forces, r.converged)],
                 "converged": r.converged.tolist(), "rearranged": r.rearranged.tolist(),
                 "first_rearranged": r.first_rearranged, "top": [_num(t) for t in r.top],
                 "md_steps": int(r.steps.sum())}
            if r.quasistatic is not None:
                d["quasistatic"] = r.quasistatic.tolist()
            draws.append(d)
        s = self.cfg.scene
        return {"genome": self.genome,
                "friction": {"mu": fr.mu, "mu_wall": fr.mu_wall, "tangential": fr.tangential, "kt_ratio": fr.kt_ratio},
                "ramp_steps": int(s.ramp_steps), "ramp_solver": s.ramp_solver, "n": len(self.ramps[0].loads),
                "loads": self.ramps[0].loads.tolist(),
                "ensemble": {"size": len(self.ramps), "polydispersity": s.polydispersity, "seeds": list(self.seeds)},
                "draws": draws, "spread": self.spread_json(),
                "first_rearranged": {"draws": len(hit), "min": min(hit) if hit else None,
                                     "max": max(hit) if hit else None},
                "objectives": self.objectives_json(),
                "md_steps": int(sum(d["md_steps"] for d in draws)), "seconds": self.seconds}


def simulate_ensemble(cfg, genome: str, progress: Callable[[int, int], None] | None = None) -> EnsembleSummary:
    """The friction ramp of ``genome`` on every draw of the config's scene.ensemble, with its
    objectives on every draw and over them (their ``over``); ``progress(done, total)`` counts the
    load steps of every draw."""
    from granforce.dem.friction.ramp import frictional_ramp

    s = cfg.scene
    scenes, loads = ensemble_scenes(cfg), s.loads()
    t0 = time.perf_counter()
    ramps, total = [], len(scenes) * len(loads)
    for d, scene in enumerate(scenes):
        step = None if progress is None else (lambda k, _, d=d: progress(d * len(loads) + k, total))
        ramps.append(frictional_ramp(scene, genome, s.friction.law(), loads, s.ramp_steps, cfg.solver.tol,
                                     cfg.solver.max_steps, step, solver=s.ramp_solver))
    return EnsembleSummary(cfg, genome, [s.seed + d for d in range(len(scenes))], ramps, ramp_specs(cfg),
                           time.perf_counter() - t0)


def ramp_json(ramp) -> dict:
    """One friction ramp's steps as JSON: a step that did not converge has no value (null), with
    its residual; where it broke, ``ramp_tail_json``'s not_converged says why."""
    return {"n": len(ramp.loads), "n_converged": int(ramp.converged.sum()), "loads": ramp.loads.tolist(),
            "forces": [row.tolist() if ok else None for row, ok in zip(ramp.forces, ramp.converged)],
            "converged": ramp.converged.tolist(), "residual": [_num(r) for r in ramp.residual],
            "rearranged": ramp.rearranged.tolist(), "first_rearranged": ramp.first_rearranged,
            "top": [_num(t) for t in ramp.top], "sliding": ramp.sliding.tolist(), "md_steps": int(ramp.steps.sum())}


def ramp_tail_json(ramp) -> dict:
    """Which steps the static increment gave (quasistatic ramps), and the step the path broke at."""
    out = {}
    if ramp.quasistatic is not None:
        # md took the others (the switch-on and fallbacks)
        out["quasistatic"] = ramp.quasistatic.tolist()
    broken = np.flatnonzero(~ramp.converged)
    if broken.size:
        out["not_converged"] = {"step": int(broken[0]), "load": float(ramp.loads[broken[0]]),
                                "reason": ramp.reason(int(broken[0]))}
    return out


@dataclass(frozen=True, eq=False)
class CaseRampsSummary:
    """One genome's friction ramp on every load case of the config."""
    cfg: object
    genome: str
    names: list
    ramps: list                   # granforce.dem.friction.ramp.Ramp, one per case (``points``, ``f_in`` set)
    specs: list                   # the config's objectives (count, flips: no slope with load_cases)
    seconds: float

    def case_json(self, c: int) -> dict:
        ramp, case = self.ramps[c], self.cfg.load_cases[c]
        points = {str(p): [float(v) for v in f] for p, f in sorted(case.points.items())}
        return {"top_load": float(ramp.loads[-1]), "points": points, **ramp_json(ramp),
                "f_in": [float(v) for v in ramp.f_in], **ramp_tail_json(ramp)}

    def to_json(self) -> dict:
        fr, s = self.ramps[0].friction, self.cfg.scene
        out = {"genome": self.genome,
               "friction": {"mu": fr.mu, "mu_wall": fr.mu_wall, "tangential": fr.tangential, "kt_ratio": fr.kt_ratio},
               "ramp_steps": int(s.ramp_steps), "ramp_solver": s.ramp_solver, "start": float(s.loads()[0]),
               "cases": {name: self.case_json(c) for c, name in enumerate(self.names)},
               "md_steps": int(sum(r.steps.sum() for r in self.ramps)), "seconds": self.seconds}
        if self.specs:
            out["objectives"] = case_objectives(self.specs, self.genome, self.ramps)
        return out


def case_objectives(specs, genome: str, ramps: list) -> dict:
    """ramp_objectives with load cases: each solved objective read off its own ``case``'s ramp
    (``ramps`` one per case), a count's or flips' from the pattern."""
    out = {}
    for spec in specs:
        on = [ramps[spec.case]] if spec.solved else []
        out.update(ramp_objectives([spec], genome, on, over_draws=False))
    return out


def simulate_friction_cases(cfg, genome: str, progress: Callable[[int, int], None] | None = None) -> CaseRampsSummary:
    """The friction ramp of ``genome`` on every load case of the config (friction_case_paths);
    ``progress(done, total)`` counts the load steps of every case."""
    from granforce.dem.friction.ramp import frictional_ramp

    s = cfg.scene
    scene, paths = friction_case_paths(cfg)
    t0 = time.perf_counter()
    ramps, total = [], sum(len(loads) for _, loads, _ in paths)
    done = 0
    for _, loads, points in paths:
        step = None if progress is None else (lambda k, _, d=done: progress(d + k, total))
        ramps.append(frictional_ramp(scene, genome, s.friction.law(), loads, s.ramp_steps, cfg.solver.tol,
                                     cfg.solver.max_steps, step, solver=s.ramp_solver, points=points))
        done += len(loads)
    return CaseRampsSummary(cfg, genome, [name for name, _, _ in paths], ramps, ramp_specs(cfg),
                            time.perf_counter() - t0)
