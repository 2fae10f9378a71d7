"""Task overhead of the Dask backend: the same genomes solved in one local thread and as
4096-solve tasks on a one-worker, one-thread LocalCluster on 127.0.0.1.
Usage: python benchmarks/dask_overhead.py [N] (default 16384)."""
import json
import os
import sys
import time

# the local run gets exactly what a worker gets: one numba thread, set before numba loads
os.environ["NUMBA_NUM_THREADS"] = "1"

import numba  # noqa: E402
import numpy as np
from distributed import LocalCluster

import granforce
from granforce.design.executor import DASK_CHUNK, DaskExecutor


def main():
    n = int(sys.argv[1]) if len(sys.argv) > 1 else 16384
    scene = granforce.paper_scene()
    g = np.random.default_rng(7).integers(0, 2, (n, scene.n)).astype(np.uint8)
    granforce.solve(scene, g[:4])
    t = time.perf_counter()
    local = granforce.solve(scene, g)
    t_local = time.perf_counter() - t
    env = {"NUMBA_NUM_THREADS": "1", "NUMBA_CACHE_DIR": os.environ.get("NUMBA_CACHE_DIR", "")}
    with LocalCluster(n_workers=1, threads_per_worker=1, host="127.0.0.1", dashboard_address=None, env=env,
                      silence_logs=40) as cluster:
        ex = DaskExecutor(cluster.scheduler_address)
        ex.solve(scene, g[:8], granforce.SolverSettings())  # warm the worker (kernel cache)
        t = time.perf_counter()
        remote = ex.solve(scene, g, granforce.SolverSettings())
        t_dask = time.perf_counter() - t
        # the fixed cost of one task, from 64 one-genome tasks (less the solves themselves)
        tiny = DaskExecutor(cluster.scheduler_address, chunk=1)
        t = time.perf_counter()
        tiny.solve(scene, g[:64], granforce.SolverSettings())
        per_task = (time.perf_counter() - t) / 64 - t_local / n
        tiny.close()
        ex.close()
    print(json.dumps({"n": n, "numba_threads": numba.get_num_threads(), "chunk": DASK_CHUNK, "local_s": t_local, "dask_s": t_dask,
                      "overhead": t_dask / t_local - 1, "per_task_s": per_task,
                      "per_task_fraction_of_a_chunk": per_task / (DASK_CHUNK * t_local / n), "identical": bool(np.array_equal(local.q, remote.q))}))


if __name__ == "__main__":  # worker processes re-import this file
    main()
