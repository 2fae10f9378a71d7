"""What the search commands show (evolve, its gradient design, random-search, switch's search):
the progress bar of a run, and the table of finished evolve runs."""
from __future__ import annotations

from rich.table import Table

from granforce.cli.common import err_console, out_console
from granforce.pipeline.evolve import design_text


def progress_bar(unit: str = "gen", second: str = "mean"):
    """``second`` names the other value shown beside the best: AFPO's population mean, the
    gradient design's current pattern."""
    from rich.progress import BarColumn, Progress, TextColumn, TimeElapsedColumn

    return Progress(
        TextColumn("{task.description}"), BarColumn(),
        TextColumn(unit + " {task.completed:.0f}/{task.total:.0f}"),
        TextColumn("best {task.fields[best]}"), TextColumn(second + " {task.fields[mean]}"),
        TextColumn("{task.fields[rate]} evals/s"), TimeElapsedColumn(),
        console=err_console, transient=False,
    )


def show_generation(bar, task, p) -> None:
    """A finished generation (granforce.pipeline.evolve.Progress) on its seed's bar."""
    rate = p.solves_now / p.seconds if p.seconds > 0 else 0.0
    bar.update(task, completed=p.generation + 1, total=p.generations, best=f"{p.best:.6f}", mean=f"{p.mean:.6f}",
               rate=f"{rate:,.0f}")


def print_runs(results, figures, complete=frozenset()) -> None:
    """The table of finished runs (EvolveSummary), one column a seed, then their fronts; the
    seeds in ``complete`` were already finished (stderr said so)."""
    t = Table(title="granforce evolve")
    t.add_column("")
    for r in results:
        t.add_column(f"seed {r.seed}", justify="right")
    rows = [("best genome", [design_text(r.best) for r in results])]
    for name in results[0].best["objectives"]:
        rows.append((f"best: {name}", [f"{r.best['objectives'][name]:.10g}" for r in results]))
    rows += [
        ("first generation of best", [str(r.first_generation_of_best) for r in results]),
        ("generations (P)", [f"{r.generations} ({r.population})" for r in results]),
        ("evaluations", [f"{r.evaluations:,}" for r in results]),
        ("evaluations to best", [f"{r.evaluations_to_best:,}" for r in results]),
        ("cache hits", [f"{r.cache_hits:,}" for r in results]),
        ("not converged", [str(r.not_converged) for r in results]),
    ]
    if any(r.rearranged is not None for r in results):
        rows.append(("excluded: rearranged in a slope's range", [str(r.rearranged or 0) for r in results]))
    rows.append(("file", [str(r.path or "-") for r in results]))
    for label, values in rows:
        t.add_row(label, *values)
    out_console.print(t)
    for r in results:
        if r.resumed_from_generation is not None and r.seed not in complete:
            out_console.print(f"seed {r.seed}: resumed after generation {r.resumed_from_generation}, "
                              f"{r.evaluations_after_resume:,} evaluations after resuming")
    for r in results:
        if r.pareto is not None:
            _print_pareto(r)
    for r in results:
        if r.front_archive is not None:
            _print_flips_front(r)
    for f in figures:
        out_console.print(f"wrote {f}")


def _print_pareto(r) -> None:
    names = list(r.pareto["pareto_archive"][0]["objectives"]) if r.pareto["pareto_archive"] else []
    ft = Table(title=f"seed {r.seed}: Pareto front of every genome evaluated (hypervolume "
                     f"{r.hypervolume_archive:.6f} to {r.reference}, final population {r.hypervolume_final:.6f})")
    for nm in names:
        ft.add_column(nm, justify="right")
    ft.add_column("genome")
    for p in r.pareto["pareto_archive"]:
        ft.add_row(*[str(v) if isinstance(v, int) else f"{v:.8f}" for v in p["objectives"].values()], design_text(p))
    out_console.print(ft)


def _print_flips_front(r) -> None:
    ft = Table(title=f"seed {r.seed}: front from {r.start} (archive of every genome evaluated; "
                     f"hypervolume {r.hypervolume_archive:.6f}, final population {r.hypervolume_final:.6f})")
    ft.add_column("flips", justify="right")
    ft.add_column(r.force_objective, justify="right")
    ft.add_column("genome")
    ft.add_column("in final population")
    final = {(p.flips, p.value) for p in r.front_final}
    for p in r.front_archive:
        ft.add_row(str(p.flips), f"{p.value:.8f}", p.genome, "yes" if (p.flips, p.value) in final else "no")
    out_console.print(ft)
