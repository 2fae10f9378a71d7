"""granforce topsis: choose one solution from the front of a bi-objective run (docs/switching.md)."""
from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path
from typing import Optional

import numpy as np
import typer

from granforce.cli.app import app
from granforce.cli.common import check_new_output, emit_json, out_console, parse_float_list
from granforce.errors import UserError
from granforce.io.run_h5 import FRONT_GROUPS
# the W = [w, 1 - w] whose picks the front figure marks (the paper's Figs. 6A and 7A)
FIGURE_WEIGHTS = ((1.0, 0.0), (0.75, 0.25), (0.5, 0.5), (0.25, 0.75), (0.0, 1.0))


@dataclass(frozen=True, eq=False)
class RunFront:
    path: Path
    which: str
    genomes: list[str]
    flips: np.ndarray
    values: np.ndarray
    force_objective: str
    flips_objective: str
    start: str
    seed: int | None
    config_yaml: str


def _text(value) -> str:
    return value.decode() if isinstance(value, bytes) else str(value)


def parse_weights(text: str, what: str = "--weights") -> tuple[float, float]:
    from granforce.search.topsis import check_weights

    w = check_weights(parse_float_list(text, what, 2), 2, what)
    return float(w[0]), float(w[1])


def check_normalize(text: str) -> str:
    from granforce.search.topsis import NORMALIZATIONS

    if text not in NORMALIZATIONS:
        raise UserError(f"--normalize {text!r}: choose one of {', '.join(NORMALIZATIONS)}")
    return text


def load_front(path: str | Path, which: str = "archive") -> RunFront:
    """Read a front (``front_archive`` or ``front_final``) of a bi-objective run file, checking it."""
    from granforce.genome import flips as hamming, genome_to_str, parse_genome
    from granforce.io.hdf5 import open_result

    if which not in FRONT_GROUPS:
        raise UserError(f"--front {which!r}: choose one of {', '.join(FRONT_GROUPS)}")
    p = Path(path)
    name = FRONT_GROUPS[which]
    with open_result(p) as h5:
        if name not in h5:
            raise UserError(_no_front(p, h5, which))
        grp = h5[name]
        for key in ("genomes", "flips", "value"):
            if key not in grp:
                raise UserError(f"{p}: front '{name}' lacks the dataset '{key}'")
        for key in ("force_objective", "flips_objective", "start"):
            if key not in grp.attrs:
                raise UserError(f"{p}: front '{name}' lacks the attribute '{key}'")
        genomes = np.asarray(grp["genomes"][()])
        flips = np.asarray(grp["flips"][()])
        values = np.asarray(grp["value"][()], dtype=float)
        force_name = _text(grp.attrs["force_objective"])
        flips_name = _text(grp.attrs["flips_objective"])
        start_text = _text(grp.attrs["start"])
        seed = int(h5.attrs["seed"]) if "seed" in h5.attrs and int(h5.attrs["seed"]) >= 0 else None
        config_yaml = _text(h5.attrs.get("config_yaml", ""))
    if genomes.ndim != 2 or genomes.shape[0] == 0:
        raise UserError(f"{p}: front '{name}' is empty (genomes has shape {genomes.shape})")
    k, n = genomes.shape
    if flips.shape != (k,) or values.shape != (k,):
        raise UserError(f"{p}: front '{name}': genomes {genomes.shape}, flips {flips.shape} and value {values.shape} "
                        "do not match")
    if not np.all((genomes == 0) | (genomes == 1)):
        raise UserError(f"{p}: front '{name}': genomes must hold only 0 and 1")
    bad = np.flatnonzero(~np.isfinite(values))
    if bad.size:
        raise UserError(f"{p}: front '{name}': value[{bad[0]}] is {values[bad[0]]}, not a finite number")
    start = parse_genome(start_text, n, what=f"{p}: front '{name}' attribute start")
    if not np.array_equal(hamming(genomes, start[None, :]), flips):
        raise UserError(f"{p}: front '{name}': flips do not match the genomes' distances from the start {start_text}")
    return RunFront(p, which, [genome_to_str(g) for g in genomes], flips.astype(np.int64), values, force_name,
                    flips_name, genome_to_str(start), seed, config_yaml)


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
    from granforce.search.topsis import rank_front

    out = []
    for w in tuple(FIGURE_WEIGHTS) + tuple(extra):
        r = rank_front(front.genomes, front.flips, front.values, w, normalization)
        out.append((tuple(w), front.genomes.index(r.genomes[r.best])))
    return out


PARETO_GROUPS = {"archive": "pareto_archive", "final": "pareto_final"}


def _no_front(path: Path, h5, which: str) -> str:
    """Why a file gives no ``which`` front: it has the other one, or it has none of either kind
    (a flips front, or the front of any two objectives)."""
    other = [k for k in FRONT_GROUPS if k != which and (FRONT_GROUPS[k] in h5 or PARETO_GROUPS[k] in h5)]
    if other:
        return f"{path}: holds no {which} front; it has the {other[0]} front (--front {other[0]})"
    return (f"{path}: holds no front '{FRONT_GROUPS[which]}' or '{PARETO_GROUPS[which]}' (write one with "
            "`granforce evolve` on a config with two objectives)")


def _pareto_front(path: Path, which: str):
    """(genomes, objectives (k, 2), names, maximize) of a two-objective run's front without a
    flips objective, or None when the file has none."""
    import json

    from granforce.io.hdf5 import open_result

    with open_result(path) as h5:
        name = PARETO_GROUPS.get(which)
        if name not in h5:
            return None
        grp = h5[name]
        genomes = np.asarray(grp["genomes"][()])
        values = np.asarray(grp["objectives"][()], float)
        names = json.loads(_text(grp.attrs["objective_names"]))
        maximize = json.loads(_text(grp.attrs["maximize"]))
        kind = _genome_kind(h5)
    if genomes.shape[0] == 0:
        raise UserError(f"{path}: front '{name}' is empty")
    return _designs(genomes, kind), values, names, maximize


def _genome_kind(h5) -> str:
    """What the file's genome rows are (root attribute ``genome_kind``); a file written before
    2026-12-17 has none, and its stored config tells."""
    kind = h5.attrs.get("genome_kind")
    if kind is not None:
        return _text(kind)
    config_yaml = _text(h5.attrs.get("config_yaml", ""))
    if config_yaml and "lattice" in config_yaml:   # a vibration scene has scene.lattice
        from granforce.config import parse_config

        if parse_config(config_yaml).scene.is_vibration:
            return "vibration design"
    return "pattern"


def _designs(genomes: np.ndarray, kind: str) -> list[dict]:
    """Front entries as JSON: a pattern's 0/1 string, or a vibration design's stiffnesses and
    inputs beside its text (its row holds tenths and 0-based inputs, which a 0/1 string would
    garble)."""
    from granforce.genome import genome_to_str

    if kind == "vibration design":
        from granforce.vibration.design import describe_row, design_label

        return [{"genome": design_label(d), **d} for d in map(describe_row, genomes)]
    return [{"genome": genome_to_str(g)} for g in genomes]


def _topsis_pareto(path, which, w, normalize, json_out: bool, plot: Path | None = None) -> bool:
    """TOPSIS over a front of any two objectives, each a cost or a benefit by its sense, the
    weights in the config's objective order; ``plot``: the front drawn with the picks of the
    figure weights and of ``w``. Returns False when the file holds no such front."""
    from granforce.search.topsis import topsis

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
    from rich.table import Table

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
    from granforce.search.topsis import rank_front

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
    from rich.table import Table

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
