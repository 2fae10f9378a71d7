"""granforce topsis: choose one solution from the front of a bi-objective run (docs/switching.md)."""
from __future__ import annotations

import json
from pathlib import Path
from typing import Optional

import numpy as np
import typer
from rich.table import Table

from granforce.cli.app import app
from granforce.cli.common import check_new_output, emit_json, out_console, parse_weights
from granforce.errors import UserError
from granforce.genome import genome_to_str
from granforce.io.hdf5 import open_result
from granforce.io.run_h5 import FRONT_GROUPS
from granforce.io.switch_h5 import PARETO_GROUPS, RunFront, attr_text, load_front
from granforce.search.topsis import NORMALIZATIONS, rank_front, topsis

# the W = [w, 1 - w] whose picks the front figure marks (the paper's Figs. 6A and 7A)
FIGURE_WEIGHTS = ((1.0, 0.0), (0.75, 0.25), (0.5, 0.5), (0.25, 0.75), (0.0, 1.0))


def check_normalize(text: str) -> str:
    if text not in NORMALIZATIONS:
        raise UserError(f"--normalize {text!r}: choose one of {', '.join(NORMALIZATIONS)}")
    return text


def ranking_rows(ranking, limit: int | None = None) -> list[dict]:
    res = ranking.result
    rows = []
    for r, i in enumerate(res.order[:limit], start=1):
        rows.append({"rank": r, "genome": ranking.genomes[i], "flips": int(ranking.flips[i]),
                     "value": float(ranking.values[i]), "score": float(res.scores[i])})
    return rows


def choice_dict(ranking, front: RunFront) -> dict:
    i = ranking.best
    return {
        "genome": ranking.genomes[i],
        "flips": int(ranking.flips[i]),
        "objectives": {front.flips_objective: int(ranking.flips[i]), front.force_objective: float(ranking.values[i])},
        "score": float(ranking.result.scores[i]),
    }


def figure_picks(front: RunFront, normalization: str, extra=()) -> list[tuple[tuple[float, float], int]]:
    """(W, index into the front as stored) of the TOPSIS pick for each figure weight vector."""
    out = []
    for w in tuple(FIGURE_WEIGHTS) + tuple(extra):
        r = rank_front(front.genomes, front.flips, front.values, w, normalization)
        out.append((tuple(w), front.genomes.index(r.genomes[r.best])))
    return out


def _pareto_front(path: Path, which: str):
    """(genomes, objectives (k, 2), names, maximize) of a two-objective run's front without a
    flips objective, or None when the file has none."""
    with open_result(path) as h5:
        name = PARETO_GROUPS.get(which)
        if name not in h5:
            return None
        grp = h5[name]
        genomes = np.asarray(grp["genomes"][()])
        values = np.asarray(grp["objectives"][()], float)
        names = json.loads(attr_text(grp.attrs["objective_names"]))
        maximize = json.loads(attr_text(grp.attrs["maximize"]))
        kind = _genome_kind(h5)
    if genomes.shape[0] == 0:
        raise UserError(f"{path}: front '{name}' is empty")
    return _designs(genomes, kind), values, names, maximize


def _genome_kind(h5) -> str:
    """What the file's genome rows are (root attribute ``genome_kind``); a file written before
    2026-12-17 has none, and its stored config tells."""
    kind = h5.attrs.get("genome_kind")
    if kind is not None:
        return attr_text(kind)
    config_yaml = attr_text(h5.attrs.get("config_yaml", ""))
    if config_yaml and "lattice" in config_yaml:   # a vibration scene has scene.lattice
        from granforce.config import parse_config

        if parse_config(config_yaml).scene.is_vibration:
            return "vibration design"
    return "pattern"


def _designs(genomes: np.ndarray, kind: str) -> list[dict]:
    """Front entries as JSON: a pattern's 0/1 string, or a vibration design's stiffnesses and
    inputs beside its text (its row holds tenths and 0-based inputs, which a 0/1 string would
    garble)."""
    if kind == "vibration design":
        from granforce.vibration.design import describe_row, design_label

        return [{"genome": design_label(d), **d} for d in map(describe_row, genomes)]
    return [{"genome": genome_to_str(g)} for g in genomes]


def _topsis_pareto(path, which, w, normalize, json_out: bool, plot: Path | None = None) -> bool:
    """TOPSIS over a front of any two objectives, each a cost or a benefit by its sense, the
    weights in the config's objective order; ``plot``: the front drawn with the picks of the
    figure weights and of ``w``. Returns False when the file holds no such front."""
    front = _pareto_front(path, which)
    if front is None:
        return False
    genomes, values, names, maximize = front
    res = topsis(values, w, maximize, normalize)
    if plot is not None:
        from granforce.plots.switching import pareto_figure

        picks = [(tuple(fw), topsis(values, fw, maximize, normalize).best) for fw in (*FIGURE_WEIGHTS, tuple(w))]
        pareto_figure(plot, values, names, maximize, picks, chosen=tuple(w),
                      title=f"{which} front of {Path(path).name}, TOPSIS ({normalize})")

    def entry(i):
        return {**genomes[i], "objectives": {nm: float(values[i, c]) for c, nm in enumerate(names)},
                "score": float(res.scores[i])}

    payload = {"run": str(path), "front": which, "weights": list(w), "normalize": normalize,
               "objectives": [{"name": nm, "sense": "max" if mx else "min"} for nm, mx in zip(names, maximize)],
               "choice": entry(res.best),
               "ranking": [dict(entry(i), rank=r) for r, i in enumerate(res.order, start=1)]}
    if json_out:
        emit_json(payload)
        return True
    t = Table(title=f"TOPSIS, {which} front of {Path(path).name}: W = {list(w)} over {names}, {normalize}")
    t.add_column("rank", justify="right")
    for nm, mx in zip(names, maximize):
        t.add_column(f"{nm} ({'benefit' if mx else 'cost'})", justify="right")
    t.add_column("score", justify="right")
    t.add_column("genome")
    for row in payload["ranking"]:
        t.add_row(str(row["rank"]), *[f"{v:.6g}" for v in row["objectives"].values()], f"{row['score']:.6f}",
                  row["genome"])
    out_console.print(t)
    return True


@app.command("topsis")
def topsis_cmd(
    run: Path = typer.Argument(..., help="HDF5 file of a bi-objective run (granforce evolve or switch --out)."),
    weights: str = typer.Option(..., "--weights", help="W_FLIPS,W_FORCE for a flips front; otherwise in the config's objective order. Two non-negative weights, e.g. 0.5,0.5."),
    normalize: str = typer.Option("vector", "--normalize", help="Column normalisation: vector (default) or minmax."),
    front: str = typer.Option("archive", "--front", help="archive (every evaluated genome) or final (final population)."),
    plot: Optional[Path] = typer.Option(None, "--plot", help="PNG of the front with the picks of several W marked."),
    overwrite: bool = typer.Option(False, "--overwrite", help="Replace an existing --plot file."),
    json_out: bool = typer.Option(False, "--json", help="Print one JSON object instead of tables."),
):
    """Rank the front of RUN by TOPSIS (flips a cost, force a benefit) and report the choice."""
    w = parse_weights(weights)
    normalize = check_normalize(normalize)
    if front not in FRONT_GROUPS:
        raise UserError(f"--front {front!r}: choose one of {', '.join(FRONT_GROUPS)}")
    plot = check_new_output(plot, overwrite, figure=True)
    if _topsis_pareto(run, front, w, normalize, json_out, plot):
        return
    data = load_front(run, front)
    ranking = rank_front(data.genomes, data.flips, data.values, w, normalize)
    if plot is not None:
        from granforce.plots.switching import front_figure

        front_figure(plot, data.flips, data.values, figure_picks(data, normalize, extra=[w]),
                     force_name=data.force_objective, chosen=w,
                     title=f"{data.which} front of {data.path.name}, TOPSIS ({normalize})")
    payload = {
        "run": str(data.path),
        "front": data.which,
        "weights": list(w),
        "normalize": normalize,
        "start": data.start,
        "choice": choice_dict(ranking, data),
        "ranking": ranking_rows(ranking),
    }
    if json_out:
        emit_json(payload)
        return
    _print(payload, data)


def _print(payload: dict, data: RunFront) -> None:
    c = payload["choice"]
    w = payload["weights"]
    t = Table(title=f"TOPSIS, {data.which} front of {data.path.name}: W = [{w[0]:g}, {w[1]:g}], {payload['normalize']} "
                    "normalisation")
    t.add_column("rank", justify="right")
    t.add_column(f"flips ({data.flips_objective})", justify="right")
    t.add_column(data.force_objective, justify="right")
    t.add_column("score", justify="right")
    t.add_column("genome")
    for row in payload["ranking"]:
        t.add_row(str(row["rank"]), str(row["flips"]), f"{row['value']:.6f}", f"{row['score']:.6f}", row["genome"])
    out_console.print(t)
    out_console.print(f"start:  {data.start}")
    out_console.print(f"choice: {c['genome']}  flips {c['flips']}  {data.force_objective} "
                      f"{c['objectives'][data.force_objective]:.6f}  score {c['score']:.6f}")
