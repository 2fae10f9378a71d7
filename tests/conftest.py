"""Shared fixtures. The published reference data sits beside the checkout in ../shared."""
from __future__ import annotations

import csv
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
