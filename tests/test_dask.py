"""The Dask backend against a real LocalCluster on 127.0.0.1 (two worker processes): the same
results as the local run, bit for bit, even when a worker dies mid-run."""
from __future__ import annotations

import os
import signal

import numpy as np
import pytest

distributed = pytest.importorskip("distributed", reason="the dask extra is not installed: pip install -e '.[dask]'")

import granforce  # noqa: E402
from granforce.design.executor import DaskExecutor  # noqa: E402
from tests.conftest import ROOT, run_cli  # noqa: E402


@pytest.fixture(scope="module")
def cluster(dask_cluster):
    return dask_cluster


def _genomes(n, seed=3):
    return np.random.default_rng(seed).integers(0, 2, (n, 23)).astype(np.uint8)


def test_dask_results_are_bitwise_the_local_results(cluster):
    scene = granforce.paper_scene()
    g = _genomes(600)
    local = granforce.solve(scene, g)
    ex = DaskExecutor(cluster.scheduler_address, chunk=50)
    try:
        remote = ex.solve(scene, g, granforce.SolverSettings())
        used = ex.workers_used()
    finally:
        ex.close()
    assert np.array_equal(remote.q, local.q)
    assert np.array_equal(remote.forces, local.forces)
    assert np.array_equal(remote.status, local.status)
    assert len(used) >= 2  # the tasks really ran on both workers


def test_a_worker_dying_mid_run_loses_and_duplicates_nothing(cluster):
    scene = granforce.paper_scene()
    g = _genomes(1500, seed=4)
    local = granforce.solve(scene, g)
    ex = DaskExecutor(cluster.scheduler_address, chunk=25)
    victim = sorted(cluster.scheduler_info["workers"])[0]
    pid = ex.client.run(os.getpid, workers=[victim])[victim]
    state = {"killed": False}

    def progress(done, total):
        if not state["killed"] and done >= total // 5:
            state["killed"] = True
            # SIGKILL, as a crash or an OOM kill would be; the nanny starts a new worker
            os.kill(pid, signal.SIGKILL)

    try:
        remote = ex.solve(scene, g, granforce.SolverSettings(), progress=progress)
    finally:
        ex.close()
    assert state["killed"]
    assert remote.forces.shape == local.forces.shape
    assert np.array_equal(remote.forces, local.forces)
    assert np.array_equal(remote.genomes, g)


def test_simulate_cli_on_the_cluster(cluster, tmp_path):
    import h5py

    src = tmp_path / "g.txt"
    src.write_text("\n".join("".join(map(str, row)) for row in _genomes(120, seed=5)) + "\n")
    cfg = str(ROOT / "configs" / "feasibility.yaml")
    assert run_cli(["simulate", cfg, "--genomes", str(src), "--out", str(tmp_path / "local.h5")]) == 0
    assert run_cli(["simulate", cfg, "--genomes", str(src), "--out", str(tmp_path / "dask.h5"),
                    "--scheduler", cluster.scheduler_address]) == 0
    with h5py.File(tmp_path / "local.h5") as a, h5py.File(tmp_path / "dask.h5") as b:
        for name in ("forces", "objectives", "converged", "residual", "iterations"):
            assert np.array_equal(a[name][()], b[name][()], equal_nan=True), name


def test_unreachable_scheduler_is_one_line_exit_2(capsys, tmp_path):
    cfg = str(ROOT / "configs" / "feasibility.yaml")
    assert run_cli(["simulate", cfg, "--genome", "C*", "--scheduler", "tcp://127.0.0.1:9"]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "127.0.0.1:9" in err[0]
