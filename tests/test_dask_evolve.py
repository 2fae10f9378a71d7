"""granforce evolve --seeds on a real Dask LocalCluster (127.0.0.1, two worker processes): each
seed is one task, and its run file holds, bit for bit, what the local run writes; a worker killed
mid-run loses and duplicates nothing; a cancelled task stops and leaves a resumable file."""
from __future__ import annotations

import contextlib
import io
import json
import os
import signal
import threading
import time

import h5py
import numpy as np
import pytest

distributed = pytest.importorskip("distributed", reason="the dask extra is not installed: pip install -e '.[dask]'")

from tests.conftest import ROOT, run_cli  # noqa: E402

FEAS = ROOT / "configs" / "feasibility.yaml"
SMALL = ["--population", "20", "--generations", "15"]
# the groups a run file's results live in; the root attributes are provenance and may differ
RESULT_GROUPS = ("population/", "curves/", "archive/", "state/", "final/", "best/")


@pytest.fixture(scope="module")
def cluster(dask_cluster):
    return dask_cluster


@pytest.fixture(scope="module")
def local_small(tmp_path_factory):
    """Seeds 1-2 through the local --seeds path: the reference the cluster must reproduce."""
    d = tmp_path_factory.mktemp("local")
    buf = io.StringIO()
    with contextlib.redirect_stdout(buf):
        assert run_cli(["evolve", str(FEAS), "--seeds", "1-2", *SMALL, "--out", str(d / "s{seed}.h5"), "--json"]) == 0
    return d, json.loads(buf.getvalue())["runs"]


def results(path) -> dict:
    out = {}
    with h5py.File(path, "r") as h5:
        def visit(name, obj):
            if name.startswith(RESULT_GROUPS):
                out[name] = obj[()] if isinstance(obj, h5py.Dataset) else dict(obj.attrs)
        h5.visititems(visit)
        out["@status"] = h5.attrs["status"]
        out["@generations_complete"] = int(h5.attrs["generations_complete"])
    return out


def assert_same_results(a, b):
    ra, rb = results(a), results(b)
    assert sorted(ra) == sorted(rb)
    assert "population/genomes" in ra and "best/network/force" in ra
    for name, x in ra.items():
        y = rb[name]
        if isinstance(x, np.ndarray):
            assert x.dtype == y.dtype and x.shape == y.shape, name
            assert x.tobytes() == y.tobytes(), name     # bitwise, NaN payloads included
        else:
            assert x == y, name


def _json(capsys, args):
    code = run_cli(args)
    out, err = capsys.readouterr()
    assert code == 0, err
    return json.loads(out), err


def test_seeds_as_tasks_write_the_local_run_files_bit_for_bit(cluster, local_small, tmp_path, capsys):
    out, err = _json(capsys, ["evolve", str(FEAS), "--seeds", "1-2", *SMALL, "--out", str(tmp_path / "s{seed}.h5"),
                              "--scheduler", cluster.scheduler_address, "--json", "--plot", str(tmp_path / "fig")])
    assert err == ""                                     # no progress lines with --json
    # the figures are drawn here, from the files the workers wrote
    assert sorted(out["runs"][0]["figures"]) == [str(tmp_path / f"fig_{n}.png") for n in ("best", "curves")]
    assert all((tmp_path / f"fig_{n}.png").stat().st_size > 0 for n in ("best", "curves"))
    local, local_runs = local_small
    for run, ref in zip(out["runs"], local_runs):
        for key in ("seed", "best", "first_generation_of_best", "evaluations", "cache_hits", "not_converged"):
            assert run[key] == ref[key], key
        assert run["file"] == str(tmp_path / f"s{run['seed']}.h5")
        assert "recovered_after_generation" not in run and "restarted" not in run
    for s in (1, 2):
        assert_same_results(tmp_path / f"s{s}.h5", local / f"s{s}.h5")
        with h5py.File(tmp_path / f"s{s}.h5", "r") as h5:
            assert int(h5.attrs["seed"]) == s and h5.attrs["config_yaml"] == FEAS.read_text()
    workers = {r["worker"] for r in out["runs"]}
    assert len(workers) == 2 and workers <= set(cluster.scheduler_info["workers"])


def test_the_config_executor_section_sends_the_seeds_to_the_cluster(cluster, local_small, tmp_path, capsys):
    cfg = tmp_path / "feas_dask.yaml"
    cfg.write_text(FEAS.read_text() + f"executor: {{kind: dask, address: '{cluster.scheduler_address}'}}\n")
    code = run_cli(["evolve", str(cfg), "--seeds", "1-2", *SMALL, "--out", str(tmp_path / "c{seed}.h5")])
    _, err = capsys.readouterr()
    assert code == 0, err
    lines = [ln for ln in err.splitlines() if ln.strip()]
    assert sorted(ln.split(":")[0] for ln in lines) == ["seed 1", "seed 2"]   # one line per finished seed
    assert all(f"done on {cluster.scheduler_address.rsplit(':', 1)[0]}" in ln for ln in lines)
    for s in (1, 2):
        assert_same_results(tmp_path / f"c{s}.h5", local_small[0] / f"s{s}.h5")


def _fails(capsys, args, *needles):
    assert run_cli(args) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1, err
    for n in needles:
        assert n in err[0], err[0]


def test_bad_input_is_one_line_before_any_work(tmp_path, capsys):
    out = str(tmp_path / "s{seed}.h5")
    base = ["evolve", str(FEAS), "--seeds", "1-2", *SMALL, "--out", out]
    _fails(capsys, base + ["--scheduler", "nonsense"], "--scheduler", "nonsense")
    _fails(capsys, base + ["--scheduler", "http://127.0.0.1:8786"], "http://127.0.0.1:8786")
    _fails(capsys, base + ["--scheduler", "tcp://127.0.0.1:9", "--jobs", "2"], "--jobs")
    cfg = tmp_path / "noaddr.yaml"
    cfg.write_text(FEAS.read_text() + "executor: {kind: dask}\n")
    _fails(capsys, ["evolve", str(cfg), "--seeds", "1-2", *SMALL, "--out", out], str(cfg), "executor.address")
    # an existing file is refused before the (unreachable) scheduler is even tried
    (tmp_path / "s1.h5").write_bytes(b"x")
    _fails(capsys, base + ["--scheduler", "tcp://127.0.0.1:9"], "s1.h5", "--overwrite")
    assert sorted(p.name for p in tmp_path.iterdir()) == ["noaddr.yaml", "s1.h5"]


class _Stop(Exception):
    pass


def test_a_retry_continues_or_replaces_the_file_its_predecessor_left(local_small, tmp_path):
    """The task's own logic, in-process: what a re-run task does with the file in its way."""
    from granforce.config import parse_config
    from granforce.pipeline.remote import evolve_seed
    from granforce.pipeline.evolve import evolve

    local, local_runs = local_small
    text = FEAS.read_text()
    path = tmp_path / "left.h5"

    def stop_after_6(p):
        if p.generation == 5:
            raise _Stop      # the predecessor dies with 6 generations committed
    with pytest.raises(_Stop):
        evolve(parse_config(text), text, 1, path, population=20, generations=15, progress=stop_after_6)
    r = evolve_seed(text, 1, str(path), 20, 15)
    assert r.recovered_after == 5 and not r.restarted
    assert "resumed_from_generation" not in r.to_json()
    assert r.summary.evaluations == local_runs[0]["evaluations"] and r.summary.best == local_runs[0]["best"]
    assert_same_results(path, local / "s1.h5")

    path.write_bytes(b"killed before the first flush")
    r = evolve_seed(text, 1, str(path), 20, 15)
    assert r.restarted and r.recovered_after is None
    assert_same_results(path, local / "s1.h5")


def _generations_complete(path) -> int:
    try:
        with h5py.File(path, "r", locking=False) as h5:
            return int(h5.attrs.get("generations_complete", 0))
    except (OSError, KeyError):
        return 0


def _wait(cond, timeout=60.0):
    t0 = time.time()
    while not cond():
        if time.time() - t0 > timeout:
            pytest.fail("timed out")
        time.sleep(0.01)


LONG = dict(population=20, generations=120)


def test_a_worker_killed_mid_run_loses_and_duplicates_no_seed(cluster, tmp_path):
    from granforce.config import load_config
    from granforce.pipeline.remote import run_seeds
    from granforce.pipeline.evolve import evolve

    cfg, text = load_config(FEAS)
    for s in (3, 4):
        evolve(cfg, text, s, tmp_path / f"local{s}.h5", **LONG)
    paths = [tmp_path / "d3.h5", tmp_path / "d4.h5"]
    done: list = []
    box: dict = {}
    with distributed.Client(cluster.scheduler_address) as client:
        def submit():
            try:
                box["runs"] = run_seeds(client, text, [3, 4], paths, on_done=done.append, **LONG)
            except BaseException as exc:   # noqa: BLE001 - handed to the test thread below
                box["error"] = exc

        t = threading.Thread(target=submit)
        t.start()
        _wait(lambda: _generations_complete(paths[0]) >= 10)
        victim = next(w for w, keys in client.processing().items() if any("seed3" in str(k) for k in keys))
        pid = client.run(os.getpid, workers=[victim])[victim]
        at_kill = _generations_complete(paths[0])
        os.kill(pid, signal.SIGKILL)      # as a crash or an OOM kill would; the nanny starts a new worker
        t.join(timeout=120)
        assert not t.is_alive()
        client.wait_for_workers(2, timeout=60)   # leave the cluster whole for whoever comes next
    assert "error" not in box, box.get("error")
    runs = box["runs"]
    assert [r.summary.seed for r in runs] == [3, 4] and sorted(r.summary.seed for r in done) == [3, 4]
    killed = runs[0]
    assert killed.worker != victim
    assert 10 <= at_kill < LONG["generations"]
    # the retry continued the file from where it was killed (or, killed mid-flush, started over)
    assert killed.restarted or at_kill - 1 <= killed.recovered_after < LONG["generations"]
    assert runs[1].recovered_after is None
    for s, p in zip((3, 4), paths):
        assert_same_results(p, tmp_path / f"local{s}.h5")


def test_a_cancelled_task_stops_and_leaves_a_resumable_file(cluster, tmp_path):
    from granforce.pipeline.remote import evolve_seed

    path = tmp_path / "c.h5"
    text = FEAS.read_text()
    with distributed.Client(cluster.scheduler_address) as client:
        fut = client.submit(evolve_seed, text, 5, str(path), 20, 2000, pure=False)
        _wait(lambda: _generations_complete(path) >= 5)
        fut.cancel()
        # the worker's thread cannot be killed: the run itself must notice and stop
        _wait(lambda: _status(path) == "interrupted", timeout=30)
    done = _generations_complete(path)
    assert 5 <= done < 2000
    with h5py.File(path, "r") as h5:
        assert h5["population/genomes"].shape[0] == done


def _status(path) -> str:
    try:
        with h5py.File(path, "r", locking=False) as h5:
            return str(h5.attrs.get("status", ""))
    except OSError:
        return ""
