"""``evolve --algorithm gradient`` (granforce.design.gradient): the certified optima of the paper's
scene reached on small budgets, constraints and bounds held (checked on the genomes and by an
independent solve), evaluations counted by a counter of our own, a killed run resumed bitwise,
and bad input refused before any file."""
from __future__ import annotations

import json
import shutil

import h5py
import numpy as np
import pytest

from conftest import CERTIFIED, DATA, REFERENCE, ROOT, run_cli
from granforce.config import load_config

CERT = json.loads((CERTIFIED / "certified_enumeration.json").read_text())["optima"]
DESIGN = json.loads((CERTIFIED / "certified_design.json").read_text())
FEAS = ROOT / "configs/feasibility.yaml"


def _design(config, seed, evaluations, out=None, **kw):
    from granforce.pipeline.gradient_run import design

    cfg, text = load_config(config)
    return design(cfg, text, seed, out, evaluations, **kw)


def _published(name):
    import csv

    with open(REFERENCE / "paper_optima.csv") as fh:
        return {r["objective"]: float(r["value"]) for r in csv.DictReader(fh)}[name]


# ---- the certified optima ------------------------------------------------------------------------

# seeds and budgets chosen once; what is asserted is the certificate's value, from outside the code
@pytest.mark.parametrize("config,name,seed,budget", [
    ("feasibility", "O0", 1, 60), ("case1", "O1", 2, 60), ("case2", "O2", 1, 80), ("shield", "S12", 1, 200)])
def test_the_certified_optimum_is_reached_on_a_small_budget(config, name, seed, budget):
    s = _design(ROOT / f"configs/{config}.yaml", seed, budget)
    value = s.best["objectives"][name]
    if name == "S12":
        cert = DESIGN["shield"]["S12"]
        assert s.best["genome"] == cert["genome"]
        assert abs(value - cert["value"]) < 1e-10
    else:
        cert = CERT[name]
        assert s.best["genome"] in (cert["genome"], cert["mirror"])
        assert abs(value - cert["value"]) < 1e-10
        assert abs(value - _published(name)) < 2e-8       # the authors' AFPO optimum
    assert s.evaluations <= budget and s.evaluations_to_best <= s.evaluations


# ---- constraints and bounds ----------------------------------------------------------------------

def test_fixed_particles_and_count_bounds_hold_for_every_pattern_solved(tmp_path):
    """shield_damaged: particle 12 stays soft, at most 8 soft; the certified optimum within them."""
    path = tmp_path / "d.h5"
    s = _design(ROOT / "configs/shield_damaged.yaml", 3, 100, path)
    cert = DESIGN["shield_damaged"]["S12"]
    assert s.best["genome"] == cert["genome"] and abs(s.best["objectives"]["S12"] - cert["value"]) < 1e-10
    with h5py.File(path, "r") as h5:
        solved = h5["archive/genomes"][:]
    assert len(solved) > 20
    assert (solved[:, 11] == 0).all()
    assert ((1 - solved).sum(axis=1) <= 8).all()


def test_a_value_bound_is_never_broken_by_the_best(tmp_path):
    """O0 with F_o,1 >= 0.12: C* (F_o,1 = 0.090) is out, and the best's bound holds by a solve of
    our own (the bound is decided after the solve, so broken patterns are solved on the way)."""
    import granforce

    cfg = tmp_path / "bounded.yaml"
    cfg.write_text(FEAS.read_text() + "constraints:\n  bounds:\n    - {kind: force, particles: [1], min: 0.12}\n")
    s = _design(cfg, 1, 120)
    r = granforce.solve(granforce.paper_scene(), [s.best["genome"]])
    assert r.forces[0, 0] >= 0.12
    assert abs(r.forces[0, 2] - s.best["objectives"]["O0"]) < 1e-10
    assert s.best["objectives"]["O0"] < CERT["O0"]["value"] - 1e-3


# ---- counting ------------------------------------------------------------------------------------

class _Counter:
    """Every pattern the solver is asked for, and every first-order model built."""

    def __init__(self, monkeypatch):
        import granforce.design.gradient as gradient
        import granforce.design.evaluate as simulate

        self.rows, self.models, self.values = 0, 0, []
        real_sim, real_model = simulate.simulate_genomes, gradient.linear_model

        def sim(scenes, genomes, *a, **kw):
            out = real_sim(scenes, genomes, *a, **kw)
            if not kw.get("with_network"):          # the best's network at the end is not a search step
                self.rows += len(genomes)
                self.values += list(np.where(out.converged, out.objectives[:, 0], np.nan))
            return out

        def model(*a, **kw):
            self.models += 1
            return real_model(*a, **kw)

        monkeypatch.setattr(simulate, "simulate_genomes", sim)
        monkeypatch.setattr(gradient, "linear_model", model)


def test_gradient_evaluations_are_the_solves_and_adjoints_made(monkeypatch):
    c = _Counter(monkeypatch)
    s = _design(ROOT / "configs/case2.yaml", 4, 150)
    assert c.rows + c.models == s.evaluations
    assert s.extra["solves"] == c.rows and s.extra["adjoints"] == c.models
    assert 149 <= s.evaluations <= 150        # a last step that needs two may find one left


def test_afpo_evaluations_to_best_is_the_solve_that_first_found_the_best(monkeypatch):
    from granforce.pipeline.evolve import evolve

    c = _Counter(monkeypatch)
    cfg, text = load_config(FEAS)
    s = evolve(cfg, text, 3, population=20, generations=15)
    assert c.rows == s.evaluations
    best = s.best["objectives"]["O0"]
    assert s.evaluations_to_best == 1 + int(np.flatnonzero(np.array(c.values) >= best)[0])


# ---- resume --------------------------------------------------------------------------------------

def test_a_run_killed_mid_step_resumes_to_the_uninterrupted_run(tmp_path, monkeypatch):
    """The kill is simulated by copying the file as it is on disk in the middle of writing step
    12: its extra rows are written, its commit point is not."""
    from granforce.io import run_h5

    cfg = ROOT / "configs/shield.yaml"
    full = tmp_path / "full.h5"
    whole = _design(cfg, 5, 160, full)
    killed = tmp_path / "killed.h5"
    real = run_h5.RunFile.append_generation

    def append(self, rec):
        if rec.generation == 12 and not killed.exists():
            self.h5.flush()
            shutil.copy(self.path, killed)
        return real(self, rec)

    monkeypatch.setattr(run_h5.RunFile, "append_generation", append)
    _design(cfg, 5, 160, tmp_path / "other.h5")
    monkeypatch.undo()
    with h5py.File(killed, "r") as h5:
        assert h5.attrs["generations_complete"] == 12 and h5.attrs["status"] == "running"
        assert h5["gradient/q"].shape[0] == 13          # the step in flight
    again = _design(cfg, 5, None, killed, resume=True)
    assert again.resumed_from_generation == 11
    for key in ("best", "evaluations", "evaluations_to_best", "cache_hits", "extra"):
        assert getattr(again, key) == getattr(whole, key), key
    _same_datasets(full, killed)


def _same_datasets(a, b):
    def read(path):
        out = {}
        with h5py.File(path, "r") as h5:
            h5.visititems(lambda n, o: out.__setitem__(n, o[()]) if isinstance(o, h5py.Dataset) else None)
        return out

    da, db = read(a), read(b)
    assert sorted(da) == sorted(db)
    for name in da:
        assert da[name].shape == db[name].shape, name
        assert np.array_equal(da[name], db[name], equal_nan=da[name].dtype.kind == "f"), name


def test_the_run_file_stores_seed_config_and_algorithm(tmp_path):
    path = tmp_path / "r.h5"
    _design(FEAS, 7, 30, path)
    with h5py.File(path, "r") as h5:
        assert int(h5.attrs["seed"]) == 7 and h5.attrs["config_yaml"] == FEAS.read_text()
        assert h5.attrs["algorithm"] == "gradient" and int(h5.attrs["evaluations_budget"]) == 30
        assert h5.attrs["status"] == "complete"
        assert h5["best"].attrs["genome"] in [
            "".join(map(str, g)) for g in h5["archive/genomes"][:]]


# ---- the command line ----------------------------------------------------------------------------

def _json(capsys, args):
    code = run_cli(args + ["--json"])
    out, err = capsys.readouterr()
    assert code == 0, err
    return json.loads(out)


def test_json_reports_evaluations_to_best_for_both_algorithms(capsys):
    g = _json(capsys, ["evolve", str(FEAS), "--algorithm", "gradient", "--evaluations", "40", "--seed", "1"])
    a = _json(capsys, ["evolve", str(FEAS), "--population", "10", "--generations", "3", "--seed", "1"])
    assert g["algorithm"] == "gradient" and g["evaluations"] <= 40
    assert 1 <= g["evaluations_to_best"] <= g["evaluations"]
    assert 1 <= a["evaluations_to_best"] <= a["evaluations"]
    # the same seed, the same design
    assert _json(capsys, ["evolve", str(FEAS), "--algorithm", "gradient", "--evaluations", "40", "--seed", "1"]) \
        | {"seconds": 0} == g | {"seconds": 0}


def _refused(capsys, args, needle):
    code = run_cli(args)
    out, err = capsys.readouterr()
    assert code == 2, err
    lines = err.strip().splitlines()
    assert len(lines) == 1 and needle in lines[0], err
    assert "Traceback" not in err


def test_bad_input_is_refused_before_any_file(tmp_path, capsys):
    out = str(tmp_path / "x.h5")
    two = tmp_path / "two.yaml"
    two.write_text((ROOT / "configs/case3.yaml").read_text())
    start = tmp_path / "start.yaml"
    start.write_text(FEAS.read_text() + "gradient:\n  start: '0101'\n")
    g = ["--algorithm", "gradient"]
    _refused(capsys, ["evolve", str(FEAS), "--algorithm", "simplex", "--out", out], "simplex")
    _refused(capsys, ["evolve", str(FEAS), *g, "--population", "10", "--out", out], "--population")
    _refused(capsys, ["evolve", str(FEAS), *g, "--plot", str(tmp_path / "p.png"), "--out", out], "--plot")
    _refused(capsys, ["evolve", str(FEAS), *g, "--jobs", "2", "--out", out], "--jobs")
    _refused(capsys, ["evolve", str(FEAS), "--evaluations", "10", "--out", out], "--evaluations")
    _refused(capsys, ["evolve", str(FEAS), *g, "--evaluations", "1", "--out", out], "--evaluations")
    _refused(capsys, ["evolve", str(two), *g, "--out", out], "flips")
    _refused(capsys, ["evolve", str(start), *g, "--out", out], "gradient.start")
    _refused(capsys, ["evolve", str(FEAS), *g, "--resume", "--out", out], "x.h5")
    assert sorted(p.name for p in tmp_path.iterdir()) == ["start.yaml", "two.yaml"]


def test_the_other_algorithms_file_is_not_resumed(tmp_path, capsys):
    path = tmp_path / "a.h5"
    _json(capsys, ["evolve", str(FEAS), "--population", "6", "--generations", "2", "--seed", "1", "--out", str(path)])
    before = path.read_bytes()
    _refused(capsys, ["evolve", str(FEAS), "--algorithm", "gradient", "--seed", "1", "--out", str(path), "--resume"],
             "--algorithm afpo")
    gpath = tmp_path / "g.h5"
    _json(capsys, ["evolve", str(FEAS), "--algorithm", "gradient", "--evaluations", "10", "--seed", "1",
                   "--out", str(gpath)])
    _refused(capsys, ["evolve", str(FEAS), "--seed", "1", "--out", str(gpath), "--resume"], "--algorithm gradient")
    assert path.read_bytes() == before


def test_a_singular_hessian_leaves_the_moves_unranked_and_the_design_going(monkeypatch):
    """A state whose Hessian SuperLU calls exactly singular has no first-order model; the design
    then tries that pattern's moves in a seeded random order instead of stopping."""
    import granforce.design.gradient as gradient

    def singular(*a, **kw):
        raise RuntimeError("Factor is exactly singular")

    monkeypatch.setattr(gradient, "_linear_model", singular)
    s = _design(FEAS, 1, 40)
    assert s.evaluations >= 39 and s.extra["adjoints"] >= 1
    assert s.best["objectives"]["O0"] <= CERT["O0"]["value"] + 1e-12
