"""The best and the most even design of gate searches' fronts, re-evaluated unrounded by
linear and by md (docs/vibration.md, the poly tables).

For each RUN.h5 of `granforce evolve` on a two-gate config: its archive front's size and
hypervolume, its best (the run's `best` group, the one `granforce vibrate --run` takes) and its
most even point (the smallest larger of the two rounded gate errors; a tie goes to the smaller
other error, then to the first stored), each with the `granforce vibrate` command that
re-evaluates it, run here for --method linear and md, and its gate errors at the objectives'
frequencies (unrounded worst |target - g| over the four cases).
Usage: python benchmarks/vibration_fronts.py CONFIG RUN.h5 [RUN.h5 ...]; JSON on stdout."""
import contextlib
import io
import json
import shlex
import sys

import h5py
import numpy as np

from granforce.cli.app import main
from granforce.config import load_config
from granforce.vibration.design import describe_row

config, runs = sys.argv[1], sys.argv[2:]
cfg, _ = load_config(config)
gates = [o for o in cfg.objectives if o.kind == "gate"]
omegas = sorted({g.omega for g in gates})
grid = f"{omegas[0]:g}:{omegas[-1]:g}:{omegas[-1] - omegas[0]:g}" if len(omegas) > 1 else f"{omegas[0]:g}"


def command(design: dict, method: str) -> list[str]:
    return ["granforce", "vibrate", config, "--inputs", ",".join(map(str, design["inputs"])), "--omegas", grid,
            "--method", method, "--stiffness", " ".join(f"{k:g}" for k in design["stiffness"])]


def errors(design: dict, method: str) -> list[float]:
    """Each gate objective's unrounded error, from the gains the command prints."""
    cmd = command(design, method)
    # in this process: a child interpreter per command spent seconds importing what this one has
    printed = io.StringIO()
    with contextlib.redirect_stdout(printed):
        try:
            main([*cmd[1:], "--json"])
        except SystemExit as exc:
            if exc.code:
                raise SystemExit(f"{shlex.join(cmd)}: exit {exc.code}") from None
    out = json.loads(printed.getvalue())
    result = []
    for g in gates:
        gains = np.array(out["gains"][out["omegas"].index(g.omega)][out["outputs"].index(g.output)])
        err = np.abs(np.array(g.targets()) - gains)
        result.append(round(float(err.max() if g.measure == "worst" else err.mean()), 4))
    return result


report = []
for run in runs:
    with h5py.File(run, "r") as h5:
        front = h5["pareto_archive"]
        rows, values = front["genomes"][()], front["objectives"][()]
        hypervolume = float(front.attrs["hypervolume"])
        best = {"stiffness": json.loads(h5["best"].attrs["stiffness"]), "inputs": json.loads(h5["best"].attrs["inputs"])}
        best_values = [float(v) for v in values[[describe_row(r) == best for r in rows].index(True)]]
    even = min(range(len(rows)), key=lambda i: (values[i].max(), values[i].min(), i))
    entry = {"run": run, "front_points": len(rows), "hypervolume": round(hypervolume, 4)}
    for name, design, searched in (("best", best, best_values), ("most_even", describe_row(rows[even]), values[even])):
        entry[name] = {"stiffness": " ".join(f"{k:g}" for k in design["stiffness"]), "inputs": design["inputs"],
                       "search_rounded": [round(float(v), 2) for v in searched],
                       "linear": errors(design, "linear"), "md": errors(design, "md"),
                       "command": shlex.join(command(design, "md"))}
    report.append(entry)
print(json.dumps({"config": config, "gates": [g.name for g in gates], "runs": report}, indent=1))
