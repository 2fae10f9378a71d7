"""granforce evolve / random-search / plot through the CLI: outputs checked against independent
solves and published samples, bad input, and a real SIGKILL (and Ctrl-C) followed by --resume."""
from __future__ import annotations

import csv
import hashlib
import json
import os
import re
import signal
import subprocess
import sys
import time
from pathlib import Path

import h5py
import numpy as np
import pytest

from conftest import REFERENCE, ROOT, run_cli
from granforce.genome import parse_genome
from granforce.genome import NAMED_GENOMES

FEAS = str(ROOT / "configs/feasibility.yaml")
CASE3 = str(ROOT / "configs/case3.yaml")
CLI = [sys.executable, "-c", "from granforce.cli.app import main; main()"]


def cli_json(capsys, args):
    code = run_cli(args + ["--json"])
    out, err = capsys.readouterr()
    assert code == 0, err
    return json.loads(out)


def datasets(path, prefixes=("population/", "curves/", "archive/", "state/")) -> dict:
    out = {}
    with h5py.File(path, "r") as h5:
        h5.visititems(lambda name, obj: out.__setitem__(name, obj[()])
                      if isinstance(obj, h5py.Dataset) and name.startswith(prefixes) else None)
    return out


def assert_same_datasets(a, b):
    da, db = datasets(a), datasets(b)
    assert sorted(da) == sorted(db)
    for name in da:
        x, y = da[name], db[name]
        assert x.shape == y.shape, name
        if x.dtype.kind == "f":
            np.testing.assert_array_equal(x, y, err_msg=name)       # bitwise, NaN included
        else:
            assert (x == y).all(), name


def independent_objective(genome: str, particles) -> float:
    """The force objective straight from granforce.solve: geometric mean of F_o,p / F_i."""
    import granforce

    r = granforce.solve(granforce.paper_scene(), genome)
    assert r.converged[0]
    f = r.forces[0, [p - 1 for p in particles]]
    return float(np.prod(f) ** (1.0 / len(f)))


# ---- results -----------------------------------------------------------------------------------

def test_json_best_matches_an_independent_solve(tmp_path, capsys):
    out = tmp_path / "f.h5"
    s = cli_json(capsys, ["evolve", FEAS, "--seed", "3", "--population", "12", "--generations", "6", "--out", str(out)])
    for key in ("best", "generations", "evaluations", "cache_hits", "first_generation_of_best"):
        assert key in s
    assert s["generations"] == 6 and "resumed_from_generation" not in s
    assert s["best"]["objectives"]["O0"] == pytest.approx(independent_objective(s["best"]["genome"], [3]), abs=1e-12)
    with h5py.File(out, "r") as h5:
        assert h5["population/genomes"].shape == (6, 12, 23)
        assert h5["population/objectives"].shape == (6, 12, 1)
        assert h5.attrs["status"] == "complete" and h5.attrs["seed"] == 3
        assert h5.attrs["genome_kind"] == "pattern"
        assert "O0" in h5.attrs["config_yaml"]
        best = h5["curves/best"][:, 0]
        assert best[s["first_generation_of_best"]] == s["best"]["objectives"]["O0"]
        assert (best[:s["first_generation_of_best"]] < best[-1]).all()
        # all evaluations are the archive's rows; every solve is one distinct genome
        assert s["evaluations"] == len(h5["archive/genomes"]) == len(np.unique(h5["archive/genomes"][:], axis=0))
        # the stored network's bottom-wall forces are the best genome's F_o,p / F_i
        net = h5["best/network"]
        bottom = net["j"][:] == -3
        fo = np.bincount(net["i"][:][bottom], weights=net["force"][:][bottom], minlength=23)[:5]
        load = 0.01
        np.testing.assert_allclose(fo / load, h5["best/forces"][:], atol=1e-9)


def test_bi_objective_json_front(tmp_path, capsys):
    s = cli_json(capsys, ["evolve", CASE3, "--seed", "1", "--population", "20", "--generations", "15"])
    assert s["from"] == NAMED_GENOMES["C1*m"]
    start = parse_genome(s["from"])
    front = s["front"]
    assert front[0]["flips"] == 0 and front[0]["genome"] == s["from"]
    points = [(p["flips"], p["value"]) for p in front]
    assert len(set(points)) == len(points) and points == sorted(points)
    for p in front[:4] + front[-2:]:
        assert p["flips"] == int((parse_genome(p["genome"]) != start).sum())
        assert p["value"] == pytest.approx(independent_objective(p["genome"], [2, 4]), abs=1e-12)
    assert s["best"]["objectives"]["O2"] == max(p["value"] for p in front)


def test_random_search_matches_the_published_sample(tmp_path, capsys):
    """1000 random genomes: mean and spread of O0 agree with the authors' 5000
    (random_search_feasibility.csv) within sampling error."""
    out = tmp_path / "rs.h5"
    s = cli_json(capsys, ["random-search", FEAS, "--n", "1000", "--seed", "1", "--out", str(out)])
    with open(REFERENCE / "random_search_feasibility.csv") as fh:
        pub = np.array([float(r["O0"]) for r in csv.DictReader(fh)])
    se = pub.std() * np.sqrt(1 / 1000 + 1 / len(pub))
    assert s["mean"]["O0"] == pytest.approx(pub.mean(), abs=4 * se)
    assert s["std"]["O0"] == pytest.approx(pub.std(), rel=0.12)
    assert s["n"] == 1000 and s["evaluations"] + s["cache_hits"] == 1000
    with h5py.File(out, "r") as h5:
        assert h5.attrs["kind"] == "random-search"
        v = h5["population/objectives"][0, :, 0]
        assert np.nanmax(v) == s["best"]["objectives"]["O0"]


def test_random_search_draws_what_generation_zero_draws(tmp_path, capsys):
    rs, ev = tmp_path / "rs.h5", tmp_path / "ev.h5"
    cli_json(capsys, ["random-search", FEAS, "--n", "20", "--seed", "9", "--out", str(rs)])
    cli_json(capsys, ["evolve", FEAS, "--seed", "9", "--population", "20", "--generations", "1", "--out", str(ev)])
    with h5py.File(rs, "r") as a, h5py.File(ev, "r") as b:
        np.testing.assert_array_equal(a["population/genomes"][0], b["population/genomes"][0])


def test_parallel_seeds_equal_sequential_runs(tmp_path, capsys):
    pattern = str(tmp_path / "par_{seed}.h5")
    s = cli_json(capsys, ["evolve", FEAS, "--seeds", "4-5", "--jobs", "2", "--population", "10", "--generations", "5",
                          "--out", pattern])
    assert [r["seed"] for r in s["runs"]] == [4, 5]
    for seed in (4, 5):
        single = tmp_path / f"seq_{seed}.h5"
        cli_json(capsys, ["evolve", FEAS, "--seed", str(seed), "--population", "10", "--generations", "5",
                          "--out", str(single)])
        assert_same_datasets(tmp_path / f"par_{seed}.h5", single)


# ---- durability --------------------------------------------------------------------------------

def _generations_complete(path: Path) -> int:
    try:
        with h5py.File(path, "r", locking=False) as h5:
            return int(h5.attrs.get("generations_complete", 0))
    except (OSError, KeyError):
        return 0


def _start_and_stop(args, path: Path, sig, at_least: int, timeout=120.0):
    proc = subprocess.Popen(CLI + args, stdout=subprocess.PIPE, stderr=subprocess.PIPE,
                            env=dict(os.environ, PYTHONUNBUFFERED="1"))
    t0 = time.time()
    while time.time() - t0 < timeout:
        if proc.poll() is not None:
            pytest.fail(f"the run ended before it could be stopped: {proc.stderr.read().decode()[-500:]}")
        if path.exists() and _generations_complete(path) >= at_least:
            break
        time.sleep(0.01)
    proc.send_signal(sig)
    _, err = proc.communicate(timeout=60)
    return proc.returncode, err.decode()


RUN = ["--seed", "2", "--population", "30", "--generations", "200"]


@pytest.fixture(scope="module")
def uninterrupted(tmp_path_factory):
    from granforce.config import load_config
    from granforce.pipeline.evolve import evolve

    path = tmp_path_factory.mktemp("full") / "full.h5"
    cfg, text = load_config(FEAS)
    summary = evolve(cfg, text, 2, path, population=30, generations=200)
    return path, summary


def test_sigkill_then_resume_is_bitwise_an_uninterrupted_run(tmp_path, capsys, uninterrupted):
    full, full_summary = uninterrupted
    path = tmp_path / "killed.h5"
    code, _ = _start_and_stop(["evolve", FEAS] + RUN + ["--out", str(path), "--json"], path, signal.SIGKILL, 15)
    assert code == -signal.SIGKILL
    done = _generations_complete(path)
    assert 15 <= done < 200
    s = cli_json(capsys, ["evolve", FEAS] + RUN + ["--out", str(path), "--resume"])
    assert s["resumed_from_generation"] == done - 1
    evals = datasets(full)["curves/evaluations"]
    # the resumed run solved exactly what the uninterrupted one solved after that generation
    assert s["evaluations_after_resume"] == evals[-1] - evals[done - 1]
    assert s["evaluations"] == full_summary.evaluations and s["cache_hits"] == full_summary.cache_hits
    assert s["best"] == full_summary.best
    assert_same_datasets(path, full)
    # resuming a finished run solves nothing and changes nothing
    again = cli_json(capsys, ["evolve", FEAS] + RUN + ["--out", str(path), "--resume"])
    assert again["evaluations_after_resume"] == 0 and again["best"] == s["best"]
    assert_same_datasets(path, full)


def test_ctrl_c_leaves_a_valid_resumable_file(tmp_path, capsys, uninterrupted):
    full, _ = uninterrupted
    path = tmp_path / "interrupted.h5"
    code, err = _start_and_stop(["evolve", FEAS] + RUN + ["--out", str(path), "--json"], path, signal.SIGINT, 10)
    assert code == 130
    with h5py.File(path, "r") as h5:
        assert h5.attrs["status"] == "interrupted"
        done = int(h5.attrs["generations_complete"])
        assert h5["population/genomes"].shape[0] == done
    # one line naming what was kept and the command that continues it
    assert len(err.strip().splitlines()) == 1
    assert f"{path}: generations 0-{done - 1} complete" in err
    assert f"granforce evolve {FEAS} --seed 2 --population 30 --generations 200 --out {path} --resume" in err
    s = cli_json(capsys, ["evolve", FEAS] + RUN + ["--out", str(path), "--resume"])
    assert s["resumed_from_generation"] == done - 1
    assert_same_datasets(path, full)


def _stop_seeds(args, paths, timeout=120.0):
    """Ctrl-C as a terminal sends it, to the whole process group, once every running seed has
    a generation on file (and none has finished, which would let a queued seed start)."""
    proc = subprocess.Popen(CLI + args, stdout=subprocess.PIPE, stderr=subprocess.PIPE, start_new_session=True,
                            env=dict(os.environ, PYTHONUNBUFFERED="1"))
    t0 = time.time()
    while time.time() - t0 < timeout:
        if proc.poll() is not None:
            pytest.fail(f"the run ended before it could be stopped: {proc.stderr.read().decode()[-500:]}")
        if all(p.exists() and _generations_complete(p) >= 1 for p in paths):
            break
        time.sleep(0.01)
    os.killpg(proc.pid, signal.SIGINT)
    _, err = proc.communicate(timeout=60)
    return proc.returncode, err.decode()


@pytest.mark.parametrize("jobs", [1, 2])
def test_ctrl_c_starts_no_queued_seed_and_its_commands_finish_the_runs(tmp_path, capsys, jobs):
    import shlex

    pattern = str(tmp_path / "s_{seed}.h5")
    path = {s: tmp_path / f"s_{s}.h5" for s in (1, 2, 3, 4)}
    size = ["--population", "30", "--generations", "200"]
    par = ["--jobs", "2"] if jobs == 2 else []
    running = [1, 2][:jobs]
    code, err = _stop_seeds(["evolve", FEAS, "--seeds", "1-4"] + size + par + ["--out", pattern, "--json"],
                            [path[s] for s in running])
    assert code == 130, err
    queued = [s for s in (1, 2, 3, 4) if s not in running]
    assert not any(path[s].exists() for s in queued)
    done = {s: _generations_complete(path[s]) for s in running}
    assert all(1 <= d < 200 for d in done.values())
    q = shlex.quote(pattern)
    kept = "; ".join(f"{path[s]}: generations 0-{done[s] - 1} complete" for s in running)
    named = ",".join(map(str, running))
    rest = ",".join(map(str, queued))
    assert err.strip() == (
        f"granforce: error: interrupted; {kept}; seeds {', '.join(map(str, queued))}: not started. "
        f"Continue with: granforce evolve {FEAS} --seeds {named} --population 30 --generations 200 "
        f"{' '.join(par) + ' ' if par else ''}--out {q} --resume; "
        f"and start the rest with: granforce evolve {FEAS} --seeds {rest} --population 30 --generations 200 "
        f"{' '.join(par) + ' ' if par else ''}--out {q}")
    # both printed commands run as printed, and together they finish every seed
    commands = re.findall(r"with: (granforce evolve .*?)(?:; |$)", err.strip())
    assert len(commands) == 2
    for cmd in commands:
        assert run_cli(shlex.split(cmd)[1:] + ["--json"]) == 0, capsys.readouterr().err
        capsys.readouterr()
    for s in (1, 2, 3, 4):
        with h5py.File(path[s], "r") as h5:
            assert (h5.attrs["status"], int(h5.attrs["generations_complete"])) == ("complete", 200)


# ---- figures -----------------------------------------------------------------------------------

def test_plot_writes_the_figures(tmp_path, capsys):
    import matplotlib.image as mpimg

    for seed in (1, 2):
        cli_json(capsys, ["evolve", CASE3, "--seed", str(seed), "--population", "12", "--generations", "8",
                          "--out", str(tmp_path / f"c3_{seed}.h5")])
    cli_json(capsys, ["random-search", CASE3, "--n", "200", "--seed", "1", "--out", str(tmp_path / "rs.h5")])
    figs = cli_json(capsys, ["plot", str(tmp_path / "c3_1.h5"), str(tmp_path / "c3_2.h5"), str(tmp_path / "rs.h5"),
                             "--out", str(tmp_path / "fig")])
    assert sorted(figs) == ["best", "curves", "front", "histogram"]
    for p in figs.values():
        img = mpimg.imread(p)
        assert img.shape[0] > 200 and img.shape[1] > 300
    # a second plot to the same prefix is refused
    code = run_cli(["plot", str(tmp_path / "c3_1.h5"), "--out", str(tmp_path / "fig")])
    assert code == 2 and "exists" in capsys.readouterr().err


# ---- bad input ---------------------------------------------------------------------------------

def _fails(capsys, args, *needles):
    code = run_cli(args)
    err = capsys.readouterr().err
    assert code == 2, err
    lines = [ln for ln in err.splitlines() if ln.strip()]
    assert len(lines) == 1, err
    for needle in needles:
        assert needle in lines[0], lines[0]
    assert "Traceback" not in err


def test_bad_input(tmp_path, capsys):
    out = tmp_path / "x.h5"
    bad_yaml = tmp_path / "bad.yaml"
    bad_yaml.write_text("afpo:\n  population: 10\n  tournament: 3\n")
    no_obj = tmp_path / "noobj.yaml"
    no_obj.write_text("afpo:\n  population: 10\n")
    _fails(capsys, ["evolve", str(tmp_path / "missing.yaml"), "--out", str(out)], "missing.yaml")
    _fails(capsys, ["evolve", str(bad_yaml), "--out", str(out)], "tournament")
    _fails(capsys, ["evolve", str(no_obj), "--out", str(out)], "objectives")
    _fails(capsys, ["evolve", FEAS, "--seeds", "5-1", "--out", str(out)], "5-1")
    _fails(capsys, ["evolve", FEAS, "--seeds", "a,b", "--out", str(out)], "a,b")
    _fails(capsys, ["evolve", FEAS, "--seed", "1", "--seeds", "1-2"], "--seeds")
    _fails(capsys, ["evolve", FEAS, "--seeds", "1-2", "--out", str(out)], "{seed}")
    _fails(capsys, ["evolve", FEAS, "--population", "1"], "--population")
    _fails(capsys, ["evolve", FEAS, "--generations", "zero"], "--generations")
    _fails(capsys, ["evolve", FEAS, "--resume"], "--resume")
    _fails(capsys, ["evolve", FEAS, "--resume", "--out", str(out)], str(out))
    _fails(capsys, ["evolve", FEAS, "--out", str(tmp_path / "nodir" / "x.h5")], "nodir")
    _fails(capsys, ["random-search", FEAS, "--n", "0"], "--n")
    _fails(capsys, ["random-search", str(no_obj)], "objectives")
    _fails(capsys, ["plot", str(tmp_path / "none.h5")], "none.h5")
    not_h5 = tmp_path / "text.h5"
    not_h5.write_text("hello")
    _fails(capsys, ["plot", str(not_h5)], "text.h5")
    assert sorted(p.name for p in tmp_path.iterdir()) == ["bad.yaml", "noobj.yaml", "text.h5"]


def test_a_run_too_large_is_refused_before_any_work(tmp_path, capsys, monkeypatch):
    import granforce.pipeline.evolve

    out = tmp_path / "big.h5"
    monkeypatch.setattr(granforce.pipeline.evolve, "available_memory", lambda: 8e9)
    # 14 bytes a pair of the 2 x 10^8 tournament pool, 600 an archived genome (10^8 x 250 generations):
    # 14 * 4e16 + 600 * 2.5e10 = 5.60015e17 bytes
    assert run_cli(["evolve", FEAS, "--population", "100000000", "--out", str(out)]) == 2
    assert capsys.readouterr().err.strip() == (
        "granforce: error: --population 100,000,000 would need about 560,015 TB of memory (Pareto tournaments "
        "of 200,000,000 genomes), more than the 8.0 GB available")
    # two at once need twice: 14 * 4e6 * 2 + 600 * 1000 * 250 * 2 = 0.41 GB
    monkeypatch.setattr(granforce.pipeline.evolve, "available_memory", lambda: 0.3e9)
    assert run_cli(["evolve", FEAS, "--seeds", "1-2", "--jobs", "2", "--population", "1000",
                    "--out", str(tmp_path / "b_{seed}.h5")]) == 2
    assert capsys.readouterr().err.strip() == (
        "granforce: error: --population 1,000 (2 runs at once) would need about 0.4 GB of memory "
        "(Pareto tournaments of 2,000 genomes), more than the 0.3 GB available")
    monkeypatch.undo()
    # tournaments of 6,000 take about a minute a generation on any machine this runs on
    assert run_cli(["evolve", FEAS, "--population", "3000", "--generations", "200", "--max-minutes", "1",
                    "--out", str(out)]) == 2
    assert re.fullmatch(r"granforce: error: --population 3,000 over 200 generations would take up to about "
                        r"[0-9.]+ (min|h|days) \(limit --max-minutes 1\)", capsys.readouterr().err.strip())
    for bad in ("0", "-2"):
        assert run_cli(["evolve", FEAS, "--max-minutes", bad, "--out", str(out)]) == 2
        assert capsys.readouterr().err.strip() == (
            f"granforce: error: --max-minutes {bad}: expected a positive number of minutes")
    assert list(tmp_path.iterdir()) == []


def test_ctrl_c_cuts_a_long_generation_short(tmp_path):
    path = tmp_path / "long.h5"
    # generation 0 of 3,000 takes seconds, each later one a minute of tournaments: Ctrl-C a
    # second into generation 1 cannot wait for its end
    proc = subprocess.Popen(CLI + ["evolve", FEAS, "--population", "3000", "--generations", "20", "--out", str(path),
                                   "--json"], stdout=subprocess.PIPE, stderr=subprocess.PIPE)
    t0 = time.time()
    while _generations_complete(path) < 1 and time.time() - t0 < 120 and proc.poll() is None:
        time.sleep(0.05)
    time.sleep(1.0)
    proc.send_signal(signal.SIGINT)
    _, err = proc.communicate(timeout=120)
    assert proc.returncode == 130, err.decode()
    with h5py.File(path, "r") as h5:
        assert (h5.attrs["status"], int(h5.attrs["generations_complete"])) == ("interrupted", 1)
        assert h5["population/genomes"].shape[0] == 1


def test_existing_outputs_are_refused(tmp_path, capsys):
    out = tmp_path / "run.h5"
    args = ["evolve", FEAS, "--seed", "1", "--population", "8", "--generations", "3", "--out", str(out)]
    cli_json(capsys, args)
    digest = hashlib.sha256(out.read_bytes()).hexdigest()
    _fails(capsys, args, str(out), "--overwrite")
    _fails(capsys, ["random-search", FEAS, "--n", "5", "--out", str(out)], str(out))
    # --resume with another config or seed leaves the file alone
    _fails(capsys, ["evolve", CASE3, "--seed", "1", "--out", str(out), "--resume"], str(out), "config")
    _fails(capsys, ["evolve", FEAS, "--seed", "2", "--out", str(out), "--resume"], str(out), "seed")
    _fails(capsys, ["evolve", FEAS, "--seed", "1", "--generations", "2", "--out", str(out), "--resume"], "--generations")
    assert hashlib.sha256(out.read_bytes()).hexdigest() == digest
    # a simulate-style HDF5 file is not a run file
    other = tmp_path / "other.h5"
    with h5py.File(other, "w") as h5:
        h5.attrs["kind"] = "simulate"
    _fails(capsys, ["plot", str(other)], "other.h5")
    _fails(capsys, ["evolve", FEAS, "--out", str(other), "--resume"], "other.h5")


def test_resume_extends_a_finished_run(tmp_path, capsys):
    """A finished run resumed with more generations equals a run that had them from the start."""
    short, direct = tmp_path / "short.h5", tmp_path / "direct.h5"
    base = ["evolve", FEAS, "--seed", "6", "--population", "10"]
    cli_json(capsys, base + ["--generations", "5", "--out", str(short)])
    s = cli_json(capsys, base + ["--generations", "8", "--out", str(short), "--resume"])
    d = cli_json(capsys, base + ["--generations", "8", "--out", str(direct)])
    assert s["resumed_from_generation"] == 4 and s["generations"] == 8
    assert s["best"] == d["best"] and s["evaluations"] == d["evaluations"]
    assert_same_datasets(short, direct)


def test_resume_starts_the_seeds_that_had_not_begun(tmp_path, capsys):
    """The new-user issue, item 10: `--seeds 1-2 --resume` after a stop before seed 2 began
    continues seed 1 and starts seed 2, which then equals seed 2 run on its own."""
    pattern = str(tmp_path / "ms_{seed}.h5")
    small = ["--population", "6", "--threads", "1"]
    assert run_cli(["evolve", FEAS, "--seed", "1", "--generations", "1", "--out", str(tmp_path / "ms_1.h5")] + small) == 0
    assert run_cli(["evolve", FEAS, "--seeds", "1-2", "--generations", "2", "--resume", "--out", pattern] + small) == 0
    capsys.readouterr()
    alone = tmp_path / "alone_2.h5"
    assert run_cli(["evolve", FEAS, "--seed", "2", "--generations", "2", "--out", str(alone)] + small) == 0
    assert_same_datasets(tmp_path / "ms_2.h5", alone)
    with h5py.File(tmp_path / "ms_1.h5") as h5:
        assert int(h5.attrs["generations_complete"]) == 2
    # with no file of any seed there is nothing to resume: refused in one line
    capsys.readouterr()
    assert run_cli(["evolve", FEAS, "--seeds", "3-4", "--resume", "--out", str(tmp_path / "none_{seed}.h5")]
                   + small) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "to --resume" in err[0]
