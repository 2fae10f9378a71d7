"""The paper's AFPO figures from run files: convergence curves averaged over seeds (Figs. 4B,
5B, 5F), the random-search histogram with the EA marked (4C, 5C, 5G), the best packing with its
force network (4D, 5D, 5H) and, for bi-objective runs, the flips fronts."""
from __future__ import annotations

import json
from pathlib import Path

import numpy as np

from granforce.errors import UserError
from granforce.plots.base import pyplot, save_figure
from granforce.plots.packing import packing_figure
from granforce.io.run_h5 import RunData

FIGURES = ("curves", "histogram", "best", "front")


def primary_objective(run: RunData) -> int:
    """Column of the objective the figures show: the first force objective of the config."""
    from granforce.config import parse_config

    cfg = parse_config(run.config_text, str(run.path))
    kinds = [o.kind for o in cfg.objectives]
    return kinds.index("force") if "force" in kinds else 0


def planned(prefix: str | Path, evolve_runs: list, random_runs: list) -> dict:
    """Which PNGs ``write_figures`` will write for these files: name -> path."""
    prefix = str(prefix)
    out = {}
    if evolve_runs:
        out["curves"] = Path(f"{prefix}_curves.png")
        if any(r.best_group is not None for r in evolve_runs):
            out["best"] = Path(f"{prefix}_best.png")
        if any("front_archive" in r.fronts for r in evolve_runs):
            out["front"] = Path(f"{prefix}_front.png")
    if random_runs:
        out["histogram"] = Path(f"{prefix}_histogram.png")
    return out


def check_compatible(runs: list) -> None:
    algorithms = {r.algorithm for r in runs}
    if len(algorithms) > 1:
        raise UserError("the run files were written by different algorithms: " + "; ".join(
            f"{r.path}: {r.algorithm}" for r in runs) + "; draw each algorithm's files apart")
    names = {tuple(r.objective_names) for r in runs}
    if len(names) > 1:
        raise UserError("the run files optimise different objectives: " + "; ".join(
            f"{r.path}: {', '.join(r.objective_names)}" for r in runs))


def check_drawable(evolve_runs: list, random_runs: list) -> None:
    """Refuse files that cannot be drawn together, before any figure is written."""
    if evolve_runs:
        check_compatible(evolve_runs)
    if random_runs:
        check_compatible(random_runs)
    if evolve_runs and random_runs:
        name = random_runs[0].objective_names[primary_objective(random_runs[0])]
        if name not in evolve_runs[0].objective_names:
            raise UserError(f"{random_runs[0].path}: objective {name} is not an objective of {evolve_runs[0].path}")


def write_figures(paths: dict, evolve_runs: list, random_runs: list) -> dict:
    check_drawable(evolve_runs, random_runs)
    if "curves" in paths:
        curves_figure(paths["curves"], evolve_runs)
    if "best" in paths:
        best_figure(paths["best"], evolve_runs)
    if "front" in paths:
        front_figure(paths["front"], evolve_runs)
    if "histogram" in paths:
        histogram_figure(paths["histogram"], random_runs, evolve_runs)
    return paths


def _seed_stack(runs: list, attr: str, col: int) -> np.ndarray:
    g = min(r.generations_complete for r in runs)
    return np.stack([getattr(r, attr)[:g, col] for r in runs])


def curves_figure(path, runs: list) -> None:
    """Best and population mean against generation, mean over seeds with a +-1 std band; for
    the gradient design, best and current pattern against evaluations, one line a seed."""
    if runs[0].algorithm == "gradient":
        return _gradient_curves_figure(path, runs)
    plt = pyplot()
    col = primary_objective(runs[0])
    name = runs[0].objective_names[col]
    from matplotlib.ticker import MaxNLocator

    fig, ax = plt.subplots(figsize=(6, 4))
    several = len(runs) > 1
    for attr, label, color in (("best", "best", "#08519c"), ("mean", "population mean", "#d62728")):
        v = _seed_stack(runs, attr, col)
        gens = np.arange(v.shape[1])
        m, s = v.mean(axis=0), v.std(axis=0)
        ax.plot(gens, m, color=color, label=label)
        if several:
            ax.fill_between(gens, m - s, m + s, color=color, alpha=0.25, lw=0)
    ax.xaxis.set_major_locator(MaxNLocator(integer=True))   # generations are whole numbers
    ax.set_xlabel("generation")
    ax.set_ylabel(name)
    if several:
        seeds = ", ".join(str(r.seed) for r in runs)
        ax.set_title(f"AFPO, mean of {len(runs)} runs (seeds {seeds}); band: +-1 std over seeds", fontsize=9)
    else:
        ax.set_title(f"AFPO, one run (seed {runs[0].seed})", fontsize=9)
    ax.legend(fontsize=8, loc="lower right")
    fig.tight_layout()
    fig.savefig(path, dpi=130)
    plt.close(fig)


def _gradient_curves_figure(path, runs: list) -> None:
    # a gradient run's steps cost different numbers of solves, so the seeds share no generation
    # axis: each is drawn against its own evaluation counts (solves and adjoints)
    plt = pyplot()
    col = primary_objective(runs[0])
    fig, ax = plt.subplots(figsize=(6, 4))
    cmap = plt.get_cmap("tab10")
    for c, r in enumerate(runs):
        e = r.evaluations if r.evaluations is not None else np.arange(1, r.best.shape[0] + 1)
        ax.step(e, r.best[:, col], where="post", color=cmap(c % 10), label=f"seed {r.seed}: best")
        ax.step(e, r.mean[:, col], where="post", color=cmap(c % 10), ls=":", lw=1,
                label=f"seed {r.seed}: current pattern")
    ax.set_xlabel("evaluations (solves and adjoints)")
    ax.set_ylabel(runs[0].objective_names[col])
    seeds = ", ".join(str(r.seed) for r in runs)
    runs_text = "one run (seed" if len(runs) == 1 else f"{len(runs)} runs (seeds"
    ax.set_title(f"gradient design, {runs_text} {seeds})", fontsize=9)
    ax.legend(fontsize=7, loc="lower right")
    save_figure(fig, path)


def histogram_figure(path, random_runs: list, evolve_runs: list) -> None:
    """The random-search distribution with the EA's final best and final mean marked."""
    plt = pyplot()
    rs = random_runs[0]
    name = rs.objective_names[primary_objective(rs)]
    values = np.concatenate([r.last_objectives[:, r.objective_names.index(name)] for r in random_runs])
    values = values[~np.isnan(values)]
    fig, ax = plt.subplots(figsize=(6, 4))
    ax.hist(values, bins=50, color="0.6", label=f"random search ({values.size} genomes)")
    if evolve_runs:
        col = evolve_runs[0].objective_names.index(name)
        finals = np.array([r.best[-1, col] for r in evolve_runs])
        # the best a seed reached (a mean over seeds would mark a value no run found)
        best = finals.max() if evolve_runs[0].maximize[col] else finals.min()
        mean = np.mean([r.mean[-1, col] for r in evolve_runs])
        seeds = f"best of {len(evolve_runs)} seeds" if len(evolve_runs) > 1 else f"seed {evolve_runs[0].seed}"
        ax.axvline(best, color="#08519c", lw=2, label=f"EA best {best:.4f} ({seeds})")
        ax.axvline(mean, color="#d62728", lw=2, ls="--",
                   label=f"EA final population mean {mean:.4f}" + (" (mean over seeds)" if len(evolve_runs) > 1 else ""))
    ax.set_xlabel(name)
    ax.set_ylabel("count")
    ax.legend(fontsize=8)
    fig.tight_layout()
    fig.savefig(path, dpi=130)
    plt.close(fig)


def best_figure(path, runs: list) -> None:
    """The best packing over the runs with its contact network and F_o,p / F_i bars."""
    from granforce.config import parse_config, scene_from_config
    from granforce.dem.geometry.contacts import ContactNetwork

    col = primary_objective(runs[0])
    sign = 1.0 if runs[0].maximize[col] else -1.0
    with_best = [r for r in runs if r.best_group is not None]
    run = max(with_best, key=lambda r: sign * r.best_group["objectives"][col])
    b = run.best_group
    cfg = parse_config(run.config_text, str(run.path))
    scene = scene_from_config(cfg)
    net = ContactNetwork(**b["network"])
    outputs = sorted({p - 1 for o in cfg.objectives if o.kind == "force" for p in o.particles})
    # a contact objective's target is no bottom particle: it is ringed, as simulate --plot rings it
    targets = sorted({p - 1 for o in cfg.objectives if o.kind == "contact" for p in (o.particles or [])})
    genome = np.frombuffer(b["genome"].encode(), np.uint8) - 48
    title = f"{b['genome']}  {run.objective_names[col]} = {b['objectives'][col]:.6f}"
    packing_figure(path, scene, b["q"], genome, net, b["forces"], outputs, title=title, ringed=targets)


def front_figure(path, runs: list) -> None:
    """Force objective against flips: the archive front and the final population's front."""
    plt = pyplot()
    fig, ax = plt.subplots(figsize=(6, 4))
    cmap = plt.get_cmap("tab10")
    bi = [x for x in runs if "front_archive" in x.fronts]
    cloud = bi[0].fronts["front_archive"]
    if "all_flips" in cloud:
        jitter = np.random.default_rng(0).uniform(-0.25, 0.25, cloud["all_flips"].size)
        ax.scatter(cloud["all_flips"] + jitter, cloud["all_value"], s=1, color="0.8", rasterized=True,
                   label=f"seed {bi[0].seed}: every genome evaluated", zorder=0)
    for c, r in enumerate(bi):
        a, f = r.fronts["front_archive"], r.fronts["front_final"]
        ax.plot(a["flips"], a["value"], "o-", color=cmap(c % 10), ms=5, lw=1, label=f"seed {r.seed}: archive")
        ax.plot(f["flips"], f["value"], "x", color=cmap(c % 10), ms=7, label=f"seed {r.seed}: final population")
    from matplotlib.ticker import MaxNLocator

    ax.xaxis.set_major_locator(MaxNLocator(integer=True))
    first = next(x for x in runs if "front_archive" in x.fronts).fronts["front_archive"]
    ax.set_xlabel(f"{first.get('flips_objective', 'flips')}: flips from {first.get('start', 'the start')}")
    ax.set_ylabel(first.get("force_objective", "force objective"))
    ax.legend(fontsize=7)
    fig.tight_layout()
    fig.savefig(path, dpi=130)
    plt.close(fig)


def best_against_evaluations(path) -> tuple[np.ndarray, np.ndarray, bool]:
    """(evaluations, best so far, maximize) of the primary objective from a run file of either
    algorithm: every archive row is a pattern solved, in order; a gradient run's ``id`` is its
    evaluation count at that solve (adjoints included), AFPO's row r was evaluation r + 1."""
    import h5py

    with h5py.File(path, "r") as h5:
        maximize = json.loads(h5.attrs["maximize"])
        col = 0   # the primary objective: the first one (granforce.design.problems.patterns.PatternProblem.primary)
        obj = h5["archive/objectives"][:, col]
        ok = h5["archive/converged"][:] & np.isfinite(obj)
        gradient = str(h5.attrs.get("algorithm", "afpo")) == "gradient"
        evals = h5["archive/id"][:] if gradient else np.arange(1, obj.size + 1)
        total = int(h5["curves/evaluations"][-1]) if h5["curves/evaluations"].shape[0] else int(evals[-1])
    big = maximize[col]
    v = np.where(ok, obj, -np.inf if big else np.inf)
    best = np.maximum.accumulate(v) if big else np.minimum.accumulate(v)
    # the curve runs to the run's last evaluation, which may be an adjoint after the last solve
    return np.append(evals, total), np.append(best, best[-1]), bool(big)


def evaluations_figure(path, panels: list) -> None:
    """Best so far against evaluations, AFPO beside the gradient design: one panel an objective,
    each ``panel`` a dict of ``title``, ``optimum`` (certified, or None) and ``runs``:
    {algorithm: [(evaluations, best), ...] one a seed}. Thin lines: the seeds; thick: their median."""
    plt = pyplot()
    colors = {"afpo": "#d62728", "gradient": "#08519c"}
    cols = min(len(panels), 2)
    rows = -(-len(panels) // cols)
    fig, axes = plt.subplots(rows, cols, figsize=(5.2 * cols, 3.6 * rows), squeeze=False)
    for ax, panel in zip(axes.ravel(), panels):
        top = max(int(e[-1]) for runs in panel["runs"].values() for e, _ in runs)
        grid = np.unique(np.geomspace(1, top, 400).astype(int))
        for algorithm, runs in panel["runs"].items():
            on_grid = []
            for e, b in runs:
                ax.step(e, b, where="post", color=colors.get(algorithm, "gray"), lw=0.6, alpha=0.45)
                at = np.searchsorted(e, grid, side="right") - 1
                on_grid.append(np.where(at >= 0, b[np.clip(at, 0, None)], np.nan))
            ax.step(grid, np.nanmedian(np.array(on_grid, float), axis=0), where="post", lw=2,
                    color=colors.get(algorithm, "gray"), label=f"{algorithm} (median of {len(runs)} seeds)")
        if panel.get("optimum") is not None:
            ax.axhline(panel["optimum"], color="k", ls=":", lw=1, label="certified optimum")
        ax.set_xscale("log")
        ax.set_xlabel("evaluations (solves; gradient: and adjoints)")
        ax.set_ylabel(panel.get("ylabel", "best so far"))
        ax.set_title(panel["title"], fontsize=9)
        ax.legend(fontsize=7, loc="best")
    for ax in axes.ravel()[len(panels):]:
        ax.set_visible(False)
    fig.tight_layout()
    fig.savefig(path, dpi=130)
    plt.close(fig)
