"""The one-core refactor's bit-for-bit check (docs/solver.md, "One core").

``dump OUT.npz`` writes what the 23-disk force scene and the vibration scene compute: the
default solve's forces, states and statuses for the 15,000 published patterns, single-genome
Newton and FIRE solves and the contact network of every 50th, a frictional ramp of C*, and the
vibration scene's static states, linear gains and driven-md gains of the GECCO designs.
``compare A.npz B.npz`` prints the largest absolute difference of every array (0 where the
bits agree). ``time`` prints the best of three wall times of 3,000 default solves in one call
(the lanes), 300 one at a time, and 100 static states of random vibration designs, with the
kernels compiled beforehand. Run ``dump`` (or ``time``) against two checkouts, e.g.

    git clone -q . /tmp/core_before
    PYTHONPATH=/tmp/core_before .venv/bin/python benchmarks/core_bits.py dump /tmp/before.npz
    .venv/bin/python benchmarks/core_bits.py dump /tmp/after.npz
    .venv/bin/python benchmarks/core_bits.py compare /tmp/before.npz /tmp/after.npz
"""
from __future__ import annotations

import csv
import sys
from pathlib import Path

import numpy as np

REFERENCE = Path(__file__).resolve().parents[2] / "shared" / "reference"
PUBLISHED = ("random_search_feasibility.csv", "random_search_case1.csv", "random_search_case2.csv")


def _genomes() -> list[str]:
    out = []
    for name in PUBLISHED:
        with open(REFERENCE / name) as fh:
            out += [r["genome"] for r in csv.DictReader(fh)]
    return out


def _force_scene(out: dict) -> None:
    import granforce
    from granforce.dem.laws.friction import Friction
    from granforce.dem.geometry.network import contact_list
    from granforce.dem.friction.ramp import frictional_ramp

    scene = granforce.paper_scene()
    genomes = _genomes()
    r = granforce.solve(scene, genomes)
    out.update(default_forces=r.forces, default_q=r.q, default_status=r.status, default_alt=r.alt_forces)
    sample = genomes[::50]
    for method in ("newton", "fire"):
        rows = [granforce.solve(scene, [g], granforce.SolverSettings(method=method)) for g in sample]
        out[f"{method}_forces"] = np.concatenate([x.forces for x in rows])
        out[f"{method}_q"] = np.concatenate([x.q for x in rows])
    g = np.stack([granforce.parse_genome(x, scene.n) for x in sample])
    contacts, loads = contact_list(scene, g, r.q[::50])
    out.update(net_force=contacts.force, net_i=contacts.i, net_j=contacts.j, net_normal=contacts.normal,
               net_walls=loads.walls, net_max=loads.contact_max, net_sum=loads.contact_sum)
    ramp = frictional_ramp(scene, "00100011001010100110001", Friction(), np.arange(1, 5) * 0.005)
    out.update(ramp_forces=ramp.forces, ramp_q=ramp.q, ramp_steps=ramp.steps, ramp_sliding=ramp.sliding)


def _vibration_scene(out: dict) -> None:
    from granforce.vibration import Drives, linear_gains, md_gains, static_state, stiffness_tenths, vib_scene

    scene = vib_scene()
    with open(REFERENCE / "gecco2023" / "configs.csv") as fh:
        rows = list(csv.DictReader(fh))
    omegas = [1.0, 10.0, 20.0, 40.0]
    outputs = list(range(scene.n))
    for r in rows:
        t = stiffness_tenths([float(v) for v in r["stiffness"].split()], scene.n)
        drives = Drives(3, int(r["input1"]), int(r["input2"]))
        state = static_state(scene, t)
        name = r["name"]
        out[f"vib_{name}_q"] = state.q
        out[f"vib_{name}_linear"] = linear_gains(scene, state, t, drives, omegas, outputs)
        out[f"vib_{name}_md"] = md_gains(scene, state, t, drives, [10.0], [27, 5], steps=4000)


def dump(path: str) -> None:
    import granforce

    print("granforce from", Path(granforce.__file__).parent, file=sys.stderr)
    out: dict = {}
    _force_scene(out)
    _vibration_scene(out)
    np.savez(path, **out)


def timing() -> None:
    import time

    import granforce
    from granforce.vibration import static_state, vib_scene

    scene = granforce.paper_scene()
    genomes = _genomes()[:3000]
    vib = vib_scene()
    rng = np.random.default_rng(0)
    designs = [np.rint(rng.uniform(1.0, 10.0, vib.n) * 10.0).astype(np.int64) for _ in range(100)]
    granforce.solve(scene, genomes[:20])
    granforce.solve(scene, genomes[:1])
    static_state(vib, designs[0])
    runs = {"3,000 default solves, one call": lambda: granforce.solve(scene, genomes),
            "300 default solves, one at a time": lambda: [granforce.solve(scene, [g]) for g in genomes[:300]],
            "100 vibration static states": lambda: [static_state(vib, t) for t in designs]}
    print("granforce from", Path(granforce.__file__).parent)
    for name, run in runs.items():
        best = np.inf
        for _ in range(3):
            t = time.perf_counter()
            run()
            best = min(best, time.perf_counter() - t)
        print(f"{name:36s} {best:.3f} s")


def compare(a: str, b: str) -> None:
    x, y = np.load(a), np.load(b)
    if set(x.files) != set(y.files):
        print("arrays differ:", sorted(set(x.files) ^ set(y.files)))
    worst = 0.0
    for name in sorted(set(x.files) & set(y.files)):
        u, v = x[name], y[name]
        if u.shape != v.shape:
            print(f"{name}: shapes {u.shape} and {v.shape}")
            worst = np.inf
            continue
        same = np.array_equal(u, v, equal_nan=u.dtype.kind == "f")
        d = 0.0 if same else float(np.nanmax(np.abs(u.astype(float) - v.astype(float))))
        worst = max(worst, d)
        print(f"{name:24s} {u.size:9d} values  {'bit for bit' if same else f'max |diff| {d:.3g}'}")
    print(f"largest difference: {worst:.3g}")


if __name__ == "__main__":
    {"dump": lambda: dump(sys.argv[2]), "compare": lambda: compare(sys.argv[2], sys.argv[3]),
     "time": timing}[sys.argv[1]]()
