"""The seeds of an evolve command, decided before any run file is made: the file each writes,
how far a resumed one got, whether the machine can hold and finish them in time; and the
figures of their run files once they are done."""
from __future__ import annotations

import math
from dataclasses import dataclass, field
from pathlib import Path
from typing import Optional

from granforce.errors import UserError
from granforce.io.run_h5 import check_resumable, read_run
from granforce.pipeline import evolve as afpo_run
from granforce.pipeline.durations import human_duration
from granforce.pipeline.seeds import seed_path


@dataclass
class SeedPlan:
    seeds: list
    paths: list              # each seed's run file (None: none is kept)
    totals: dict             # seed -> generations of its whole run
    left: dict               # seed -> (population, generations still to run)
    complete: set            # seeds whose resumed run file already holds every generation
    fresh: set = field(default_factory=set)   # seeds of a --resume that had not started: no file yet

    @property
    def running(self) -> list:
        return [s for s in self.seeds if s not in self.complete]


def plan_seeds(cfg, config_text: str, seeds: list, out: Optional[Path], resume: bool = False,
               population: Optional[int] = None, generations: Optional[int] = None) -> SeedPlan:
    """Each seed's run file (``out`` holds {seed} for several) and what is left of its run;
    ``resume``: each file is checked to continue this config's run of that seed."""
    paths = [seed_path(out, s, len(seeds) > 1) for s in seeds]
    if out is not None and len({str(p) for p in paths}) != len(paths):
        raise UserError(f"--out {out}: several seeds would write the same file")
    plan = SeedPlan(list(seeds), paths, {}, {}, set())
    for s, p in zip(seeds, paths):
        plan.totals[s] = generations or cfg.afpo.generations
        plan.left[s] = (population or cfg.afpo.population, plan.totals[s])
        if p is None or not resume:
            continue
        if len(seeds) > 1 and not p.exists():
            # a run stopped before this seed began: it starts, and the others continue
            plan.fresh.add(s)
            continue
        attrs = check_resumable(p, "evolve", config_text, s, population, generations)
        if str(attrs.get("algorithm", "afpo")) != "afpo":
            raise UserError(f"{p}: is a {attrs['algorithm']} run file; resume it with --algorithm {attrs['algorithm']}")
        plan.totals[s] = generations or int(attrs["generations"])
        done = int(attrs["generations_complete"])
        plan.left[s] = (int(attrs["population"]), plan.totals[s] - done)
        if done >= plan.totals[s]:
            plan.complete.add(s)
    if resume and out is not None and plan.fresh == set(seeds):
        raise UserError(f"--out {out}: no run file of seeds {', '.join(map(str, seeds))} to --resume")
    return plan


def check_run_size(cfg, plan: SeedPlan, jobs: int, threads: Optional[int], forces, max_minutes: float) -> None:
    """Refuse, before any file is made, seeds that cannot fit in memory or would take longer
    than ``max_minutes`` (a generation of a huge population gives no progress for hours)."""
    if not math.isfinite(max_minutes) or max_minutes <= 0:
        raise UserError(f"--max-minutes {max_minutes:g}: expected a positive number of minutes")
    left = {s: v for s, v in plan.left.items() if s not in plan.complete}
    if not left:
        return
    P = max(p for p, _ in left.values())
    G = max(g for _, g in left.values())
    # through the module: the memory a machine has is the module's to change
    est = afpo_run.estimate_run(cfg, P, G, threads, forces)
    free = afpo_run.available_memory()
    at_once = min(len(left), jobs)
    if est.bytes * at_once > free:
        runs = f" ({at_once} runs at once)" if at_once > 1 else ""
        raise UserError(f"--population {P:,}{runs} would need about {_gb(est.bytes * at_once)} of memory "
                        f"(Pareto tournaments of {est.pool:,} genomes), more than the {_gb(free)} available")
    seconds = est.seconds * math.ceil(len(left) / jobs)
    if seconds > max_minutes * 60:
        raise UserError(f"--population {P:,} over {G:,} generations would take up to about {human_duration(seconds)} "
                        f"(limit --max-minutes {max_minutes:g})")


def _gb(n: float) -> str:
    return f"{n / 1e9:,.1f} GB" if n < 1e12 else f"{n / 1e12:,.0f} TB"


def figure_paths(prefix: Path) -> list[Path]:
    """The PNGs ``draw_runs`` may write for a prefix (a run's histogram is random-search's)."""
    from granforce.plots.evolution import FIGURES

    return [Path(f"{prefix}_{name}.png") for name in FIGURES if name != "histogram"]


def draw_runs(prefix: Path, paths: list) -> list[str]:
    """The figures of the finished run files (PREFIX_curves.png, ...): the paths written."""
    from granforce.plots.evolution import planned, write_figures

    drawn = [read_run(p) for p in paths]
    figs = planned(prefix, drawn, [])
    write_figures(figs, drawn, [])
    return [str(v) for v in figs.values()]
