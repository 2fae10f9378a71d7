"""Shared fixtures. The published reference data sits beside the checkout in ../shared."""
from __future__ import annotations

import csv
import json
import os
from pathlib import Path

import numpy as np
import pytest

ROOT = Path(__file__).resolve().parents[1]
REFERENCE = ROOT.parent / "shared" / "reference"
DATA = Path(__file__).resolve().parent / "data"
# the certified values granforce report reads at run time live in the package (granforce/reproduce/data/README.md)
CERTIFIED = ROOT / "granforce" / "reproduce" / "data"

# the kernel cache is the one the installed command uses (granforce/__init__.py), unless the
# caller set NUMBA_CACHE_DIR: a test run after `make demo` compiles nothing again
import granforce  # noqa: E402,F401  (sets NUMBA_CACHE_DIR, which the Dask workers inherit)

# A shell starts a background job (`make test &`, nohup) with SIGINT ignored, and an ignored
# signal stays ignored across exec: the tests that press Ctrl-C, in this process or in a
# command they start, would then see nothing happen. Python's own handler undoes that here
# and, reset to the default on exec, in every child.
import signal  # noqa: E402

signal.signal(signal.SIGINT, signal.default_int_handler)


def pytest_xdist_auto_num_workers(config):
    """`pytest -n auto` (`make test`): one worker per core this process may use (its CPU affinity:
    taskset, a container's cpuset), not every core of the machine."""
    try:
        return max(1, len(os.sched_getaffinity(0)))
    except AttributeError:  # no sched_getaffinity (macOS): every core
        return os.cpu_count() or 1


# ---- a cold kernel cache is filled once, before the workers start --------------------------------
# Under xdist every worker collects the whole suite, and tests/test_load_cases.py solves at import:
# in a cold cache each worker would compile the solver at the same moment (about 2 minutes of CPU,
# the same work on every core), then each the other kernels its tests need. Instead the controller
# runs, before it starts the workers, the solver's compile in one process and, beside it, the
# kernels that need no solver (vibration, friction ramps, packing) in another, through the CLI;
# the workers load them. Measured on the 2-core machine: the README, "make test". Off with
# GRANFORCE_TEST_WARMUP=0; a serial run (-n 0) compiles as it goes, as before.
_S1 = "9.1 6.1 6.8 2.3 7.2 9.5 8.5 7.3 1.4 6.6 6.5 6.2 7.9 8.1 1.6 7.4 4.3 3.8 3.9 8.1 9.4 5.8 4.9 3.1 9.4 8.2 6.3 7.2 5.9 8.3"
_FRICTION = ("scene:\n  load: {start: 0.005, stop: 0.015, count: 3}\n  ramp_steps: 100\n  ramp_solver: %s\n"
             "  friction: {mu: 0.3, mu_wall: 0.3, tangential: mindlin, kt_ratio: 1.0}\nsolver:\n  method: md\n")
# (what, sentinel kernel (module, name): the group runs when it is not in the cache, commands)
_WARM_UP = [
    ("the solver", ("granforce.dem.relax.batch", "solve_chunk"), [
        ["simulate", "configs/feasibility.yaml", "--genome", "C*", "--json"],
        ["simulate", "configs/feasibility.yaml", "--genome", "C*", "--out", "{tmp}/cstar.h5"]]),
    ("the vibration, friction and packing kernels", ("granforce.dem.periodic.static", "static_kernel"), [
        ["vibrate", "configs/nand.yaml", "--stiffness", _S1, "--inputs", "30,3", "--omegas", "10:10:1", "--json"],
        ["vibrate", "configs/nand.yaml", "--stiffness", _S1, "--inputs", "30,3", "--omegas", "10:10:1", "--method", "md",
         "--json"],
        ["evolve", "configs/nand.yaml", "--seed", "1", "--population", "8", "--generations", "1", "--threads", "1",
         "--json"],
        ["simulate", "{tmp}/friction_qs.yaml", "--genome", "C*", "--json"],
        ["simulate", "{tmp}/friction_md.yaml", "--genome", "C*", "--json"],
        ["pack", "{tmp}/pack.csv", "--n", "150", "--seed", "4", "--json"],
        # the composed scene's kernels and their adjoint (static gates)
        ["evolve", "configs/welch_size.yaml", "--objective", "AND", "--algorithm", "gradient", "--evaluations", "2",
         "--json"]]),
]
# each group's commands, in-process in one interpreter; a failing command is named, not fatal
_WARM_UP_RUNNER = """
import json, sys, time
start = time.perf_counter()
from granforce.cli.app import main
for args in json.loads(sys.argv[1]):
    try:
        main(args)
        code = 0
    except SystemExit as exc:
        code = exc.code or 0
    except Exception as exc:  # noqa: BLE001
        code = repr(exc)
    if code:
        sys.stderr.write(f"granforce {args[0]} ({' '.join(args[1:3])}): {code}\\n")
sys.stderr.write(f"took {time.perf_counter() - start:.0f} s\\n")
"""


def _cold(sentinel) -> bool:
    import importlib

    from granforce.dem.compile_note import needs_compiling

    try:
        return needs_compiling(getattr(importlib.import_module(sentinel[0]), sentinel[1]))
    except Exception:  # noqa: BLE001 - moved or renamed: warm it up anyway (a warm cache loads in seconds)
        return True


def pytest_sessionstart(session):
    """Under xdist (the controller, before its workers start: xdist starts them last), the kernel
    cache's cold groups are compiled side by side."""
    import subprocess
    import sys
    import tempfile
    import time

    config = session.config
    if (hasattr(config, "workerinput") or config.option.collectonly
            or (getattr(config.option, "numprocesses", 0) or 0) < 2 or os.environ.get("GRANFORCE_TEST_WARMUP") == "0"):
        return
    groups = [(what, cmds) for what, sentinel, cmds in _WARM_UP if _cold(sentinel)]
    if not groups:
        return
    say = config.pluginmanager.get_plugin("terminalreporter")
    say = say.write_line if say else (lambda line: sys.stderr.write(line + "\n"))
    with tempfile.TemporaryDirectory(prefix="granforce-warm-up-") as tmp:
        for name, solver in (("qs", "quasistatic"), ("md", "md")):
            Path(tmp, f"friction_{name}.yaml").write_text(_FRICTION % solver)
        start = time.perf_counter()
        procs = [(what, subprocess.Popen(
            [sys.executable, "-c", _WARM_UP_RUNNER, json.dumps([[a.format(tmp=tmp) for a in c] for c in cmds])],
            cwd=ROOT, stdout=subprocess.DEVNULL, stderr=subprocess.PIPE, text=True)) for what, cmds in groups]
        took = []
        for what, proc in procs:
            _, err = proc.communicate()
            lines = err.splitlines()
            took.append(f"{what} {lines[-1][5:] if lines and lines[-1].startswith('took ') else 'failed'}")
            for line in lines:
                if line.startswith(("granforce ", "granforce: error")) or proc.returncode:
                    say(f"kernel cache warm-up: {line} (the workers compile what it missed)")
    say(f"kernel cache warm-up (cold {os.environ['NUMBA_CACHE_DIR']}), before the workers: {', '.join(took)}; "
        f"{time.perf_counter() - start:.0f} s in all")


PUBLISHED = {
    "O0": "random_search_feasibility.csv",
    "O1": "random_search_case1.csv",
    "O2": "random_search_case2.csv",
}
# The five published patterns with more than one equilibrium (../shared/reference/README.md):
# (objective, row in the file, genome)
MULTI_EQUILIBRIUM = [
    ("O0", 1521, "01110110010001011111101"),
    ("O1", 1278, "00101101011010010110110"),
    ("O1", 1451, "11100111000001110010101"),
    ("O1", 3075, "10110101101101101000111"),
    ("O2", 1105, "01110100010101010100000"),
]


def read_published(objective: str) -> tuple[list[str], np.ndarray]:
    path = REFERENCE / PUBLISHED[objective]
    if not path.is_file():
        pytest.fail(f"reference data missing: {path} (CI keeps ../shared beside the checkout)")
    with open(path) as fh:
        rows = list(csv.DictReader(fh))
    return [r["genome"] for r in rows], np.array([float(r[objective]) for r in rows])


@pytest.fixture(scope="session")
def scene():
    import granforce

    return granforce.paper_scene()


def run_cli(args: list[str]) -> int:
    """Run the granforce CLI in-process and return its exit code."""
    from granforce.cli.app import main

    try:
        main(args)
    except SystemExit as exc:
        return int(exc.code or 0)
    return 0


@pytest.fixture(scope="module")
def dask_cluster():
    """A real Dask LocalCluster on 127.0.0.1: two worker processes, one numba thread each."""
    distributed = pytest.importorskip("distributed", reason="the dask extra is not installed: pip install -e '.[dask]'")
    env = {"NUMBA_CACHE_DIR": os.environ["NUMBA_CACHE_DIR"], "NUMBA_NUM_THREADS": "1"}
    with distributed.LocalCluster(n_workers=2, threads_per_worker=1, processes=True, host="127.0.0.1",
                                  dashboard_address=None, env=env, silence_logs=40) as c:
        yield c


@pytest.fixture
def open_figures(monkeypatch):
    """Figures that a figure function would close after saving, kept open for inspection."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    plt.close("all")
    monkeypatch.setattr(plt, "close", lambda *a, **k: None)
    yield lambda: [plt.figure(n) for n in plt.get_fignums()]
    monkeypatch.undo()
    plt.close("all")


def fig4_packings() -> dict:
    """The three Fig. 4 packings {name: genome} (C*, Random 1, Random 2) from the reference's
    fig4_configs.csv, or the same three genomes where a checkout has no ../shared."""
    import csv

    path = REFERENCE / "experiments" / "fig4_configs.csv"
    if not path.exists():
        return {"C*": "00100011001010100110001", "Random 1": "10101110100011111101111",
                "Random 2": "11001010011110111110111"}
    with open(path) as f:
        return {row["name"].replace("best solution ", ""): row["genome"].strip() for row in csv.DictReader(f)}


def packed_scene(folder, n: int, seed: int):
    """The scene of a ``granforce pack --n N --seed S`` file written in ``folder``, at its own load."""
    from granforce.config import parse_config, scene_from_config
    from granforce.dem.pack import pack, write_packing

    path = folder / f"p{n}_{seed}.csv"
    p = pack(n, seed)
    write_packing(path, p, seed, None)
    return scene_from_config(parse_config(f"scene:\n  disks: {path}\n  load: {p.load!r}\n", str(path)))
