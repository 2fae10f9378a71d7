"""Drive ``granforce simulate`` from a config: a batch of genomes solved on every load case, or
one genome's load sweep; each with its file, its figure and its summary as JSON."""
from __future__ import annotations

import time
from dataclasses import dataclass
from pathlib import Path
from typing import Callable, Optional

import numpy as np

from granforce.config import (HOLDABLE_MAX, bound_specs, case_names, case_scenes, objective_specs,
                              pattern_constraints, scene_from_config, solver_settings)
from granforce.design.evaluate import Simulation, SweepResult, simulate_genomes, sweep_load
from granforce.design.executor import make_executor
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
               "n_multistable": int(r.multistable.sum()), "n_unstable": int((~r.stable).sum()), "seconds": self.seconds}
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
               "iterations": int(r.iterations[0])}
        if not run.converged[0]:
            out["reason"] = r.reason(0)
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
           "converged": bool(r.converged[0]), "rearranged": bool(r.rearranged[0]), "f_in": float(r.f_in)}
    if not r.converged[0]:
        out["reason"] = r.reason(0)
    return out


@dataclass(frozen=True, eq=False)
class SweepSummary:
    cfg: object
    sweep: SweepResult
    seconds: float

    def to_json(self) -> dict:
        sweep = self.sweep
        return {"n": len(sweep.loads), "n_converged": int(sweep.converged.sum()),
                "max_residual": float(sweep.residual.max()), "loads": sweep.loads.tolist(),
                "forces": sweep.forces.tolist(), "network_changed": np.flatnonzero(sweep.network_changed).tolist(),
                "seconds": self.seconds}

    def write(self, path: Path, config_text: str) -> None:
        write_sweep(path, self.sweep, self.cfg, config_text)

    def draw(self, path: Path) -> None:
        from granforce.plots.packing import sweep_figure

        sweep_figure(path, self.sweep, self.cfg.scene.units)


def _setup(cfg, threads):
    return objective_specs(cfg), solver_settings(cfg, threads), scene_from_config(cfg)


def simulate_sweep(cfg, genome: str, threads: Optional[int] = None) -> SweepSummary:
    """One genome solved at every load of the config's sweep (scene.load with start/stop/count)."""
    _, settings, scene = _setup(cfg, threads)
    t0 = time.perf_counter()
    sweep = sweep_load(scene, genome, cfg.scene.loads(), settings)
    return SweepSummary(cfg, sweep, time.perf_counter() - t0)


def simulate_batch(cfg, rows: np.ndarray, threads: Optional[int] = None, scheduler: Optional[str] = None,
                   with_contacts: bool = False, progress: Callable[[int, int], None] | None = None,
                   source="the config") -> BatchSummary:
    """Every genome of ``rows`` solved on every load case, with the config's objectives, bounds and
    fixed particles; a single genome keeps its network and loads (``with_contacts``: every
    genome's contacts, for the file)."""
    specs, settings, scene = _setup(cfg, threads)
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
