"""TOPSIS: closed forms, a published case, an independent slow implementation, the paper's
weight-vector claims on simulated fronts, and the `granforce topsis` command."""
from __future__ import annotations

import csv
import json
import math

import h5py
import numpy as np
import pytest

from granforce.errors import UserError
from granforce.search.topsis import rank_front, topsis
from tests.conftest import DATA, REFERENCE, run_cli

C1M = "10101100101010111010100"   # C1*m, the Case III start (../shared/reference/README.md)
C1 = "10101100101010011100101"    # C1*
C2 = "01010111110101100101010"    # C2*
O1_C1 = 0.23472752951158674       # ../shared/reference/paper_optima.csv
O2_C2 = 0.34096061738698075


# ---------------------------------------------------------------- closed forms and hand cases

def _two_alternatives_closed_form(w_flips, w_force, da, db):
    """Two alternatives, A better in flips, B better in force: with normalised gaps da, db the
    ideal is (A's flips, B's force), so D+_A = w_force db, D-_A = w_flips da, and C_B = 1 - C_A."""
    ca = w_flips * da / (w_flips * da + w_force * db)
    return ca, 1.0 - ca


@pytest.mark.parametrize("w", [(0.5, 0.5), (0.9, 0.1), (0.2, 0.8), (1.0, 0.0), (0.0, 1.0), (3.0, 1.0)])
def test_two_alternatives_match_closed_form(w):
    x = np.array([[0.0, 0.1], [3.0, 0.3]])
    # vector: flips 0/3 and 3/3 differ by 1; forces (0.1, 0.3)/sqrt(0.1) differ by 0.2/sqrt(0.1)
    ca, cb = _two_alternatives_closed_form(*w, 1.0, 0.2 / math.sqrt(0.1))
    r = topsis(x, w, [False, True], "vector")
    np.testing.assert_allclose(r.scores, [ca, cb], atol=1e-14)
    # min-max: both gaps are 1, so C_A = w_flips / (w_flips + w_force)
    ca, cb = _two_alternatives_closed_form(*w, 1.0, 1.0)
    np.testing.assert_allclose(topsis(x, w, [False, True], "minmax").scores, [ca, cb], atol=1e-14)


def test_published_case_opricovic_tzeng_minmax():
    # Opricovic & Tzeng (2004), Eur. J. Oper. Res. 156, 445, the example of their TOPSIS/VIKOR
    # comparison, as pymcdm's own test quotes it: min-max normalisation gives 0.500, 0.617, 0.500
    x = np.array([[1, 3000], [2, 3750], [5, 4500]], float)
    r = topsis(x, [0.5, 0.5], [False, True], "minmax")
    assert [round(float(s), 3) for s in r.scores] == [0.500, 0.617, 0.500]
    assert r.best == 1


def test_normalisation_changes_the_answer_by_hand():
    # the same three alternatives with vector normalisation, worked out by hand:
    # flips column / sqrt(30), force column / sqrt(3000^2 + 3750^2 + 4500^2), times 0.5
    n1, n2 = math.sqrt(30.0), math.sqrt(3000.0**2 + 3750.0**2 + 4500.0**2)
    v = [(0.5 * a / n1, 0.5 * b / n2) for a, b in ((1, 3000), (2, 3750), (5, 4500))]
    best = (v[0][0], v[2][1])
    worst = (v[2][0], v[0][1])
    hand = []
    for a, b in v:
        dp = math.hypot(a - best[0], b - best[1])
        dm = math.hypot(a - worst[0], b - worst[1])
        hand.append(dm / (dp + dm))
    r = topsis([[1, 3000], [2, 3750], [5, 4500]], [0.5, 0.5], [False, True], "vector")
    np.testing.assert_allclose(r.scores, hand, atol=1e-14)
    assert r.best == 0          # vector picks A1, min-max picks A2 (test above)
    assert [round(h, 3) for h in hand] == [0.762, 0.722, 0.238]   # worked on paper to 3 places


def _slow_topsis_pymcdm_convention(x, w, benefit, method):
    """Independent loop implementation in pymcdm's convention: cost columns are reflected
    (1 - x/||x|| or (max - x)/(max - min)) and the ideal is always the column maximum."""
    m, n = len(x), len(x[0])
    cols = []
    for c in range(n):
        col = [row[c] for row in x]
        if method == "vector":
            norm = math.sqrt(sum(t * t for t in col))
            r = [t / norm for t in col]
            r = r if benefit[c] else [1.0 - t for t in r]
        else:
            lo, hi = min(col), max(col)
            r = [(t - lo) / (hi - lo) if benefit[c] else (hi - t) / (hi - lo) for t in col]
        cols.append([w[c] * t for t in r])
    out = []
    for i in range(m):
        dp = math.sqrt(sum((cols[c][i] - max(cols[c])) ** 2 for c in range(n)))
        dm = math.sqrt(sum((cols[c][i] - min(cols[c])) ** 2 for c in range(n)))
        out.append(dm / (dp + dm))
    return out


@pytest.mark.parametrize("method", ["vector", "minmax"])
def test_matches_independent_slow_implementation(method):
    rng = np.random.default_rng(20240611)
    for _ in range(25):
        m, n = rng.integers(2, 12), rng.integers(1, 5)
        x = rng.uniform(0.1, 10.0, size=(m, n))
        w = rng.uniform(0.0, 1.0, size=n)
        w[rng.integers(n)] += 0.1
        benefit = rng.integers(0, 2, size=n).astype(bool)
        slow = _slow_topsis_pymcdm_convention(x.tolist(), w.tolist(), benefit.tolist(), method)
        np.testing.assert_allclose(topsis(x, w, benefit, method).scores, slow, atol=1e-12)


def test_weights_used_as_given_and_scale_free():
    x = np.array([[0, 0.15], [2, 0.19], [5, 0.24], [9, 0.28], [19, 0.34]], float)
    a = topsis(x, [0.5, 0.5], [False, True]).scores
    np.testing.assert_allclose(topsis(x, [2.0, 2.0], [False, True]).scores, a, atol=1e-14)
    # W = [1, 0]: only flips count, C = (max - f) / (max - min) exactly (one criterion, ideal 0)
    np.testing.assert_allclose(topsis(x, [1, 0], [False, True]).scores, (19 - x[:, 0]) / 19, atol=1e-14)


@pytest.mark.parametrize("w", [(-0.1, 1.0), (0.0, 0.0), (float("nan"), 1.0), (1.0,), (1.0, 1.0, 1.0)])
def test_bad_weights_raise(w):
    with pytest.raises(UserError, match="weights"):
        topsis([[0, 1.0], [1, 2.0]], w, [False, True])


def test_tie_break_is_documented_and_storage_independent():
    # C1* and C1*m are the same point (mirror images); the front stores C1*m first
    genomes = [C2, C1M, C1, "01010111110101100101011"]
    flips = [0, 19, 19, 1]
    values = [0.05, O1_C1, O1_C1 + 6e-16, 0.06]
    r = rank_front(genomes, flips, values, (0.0, 1.0))
    assert r.genomes[r.best] == C1               # C1* sorts before C1*m
    r2 = rank_front(genomes[::-1], flips[::-1], values[::-1], (0.0, 1.0))
    assert r2.genomes[r2.best] == C1
    # W = [1, 0] ties nothing here: the start (0 flips) wins with score 1
    r = rank_front(genomes, flips, values, (1.0, 0.0))
    assert r.genomes[r.best] == C2 and r.result.scores[r.best] == 1.0


# ---------------------------------------------------------------- simulated fronts

def _authors_front(case: str) -> tuple[list[str], np.ndarray, np.ndarray]:
    with open(DATA / "pareto_fronts_case3s5_case4s1.csv") as fh:
        rows = [r for r in csv.DictReader(fh) if r["case"] == case]
    return [r["genome"] for r in rows], np.array([int(r["flips"]) for r in rows]), \
        np.array([float(r["objective"]) for r in rows])


def write_run(path, genomes, start, force_name, flips_name, values, seed=1, groups=("front_archive", "front_final")):
    """A run file in the layout of `granforce evolve` (docs/afpo.md), written with plain h5py."""
    g = np.array([[int(c) for c in x] for x in genomes], np.uint8)
    s = np.array([int(c) for c in start], np.uint8)
    with h5py.File(path, "w") as h5:
        h5.attrs["seed"] = seed
        h5.attrs["config_yaml"] = ""
        for name in groups:
            grp = h5.create_group(name)
            grp["genomes"] = g
            grp["flips"] = np.count_nonzero(g != s, axis=1).astype(np.int64)
            grp["value"] = np.asarray(values, float)
            grp.attrs["force_objective"] = force_name
            grp.attrs["flips_objective"] = flips_name
            grp.attrs["start"] = start
    return path


@pytest.fixture(scope="module")
def simulated_fronts(tmp_path_factory):
    """The authors' Case III (seed 5) and Case IV (seed 1) final-population fronts, re-simulated
    with granforce; Case IV also holds C1*m beside C1*, the exactly tied pair."""
    import granforce

    scene = granforce.paper_scene()
    d = tmp_path_factory.mktemp("fronts")
    out = {}
    for case, start, force, flips, parts in (("case3", C1M, "O2", "O3", [1, 3]), ("case4", C2, "O1", "O4", [0, 2, 4])):
        genomes, f, published = _authors_front(case)
        if case == "case4":
            genomes, published = genomes + [C1M], np.r_[published, O1_C1]
        res = granforce.solve(scene, genomes)
        assert res.converged.all()
        values = np.prod(res.forces[:, parts], axis=1) ** (1 / len(parts))
        # the fixture's values are the published ones, to the published accuracy
        np.testing.assert_allclose(values, published, atol=2e-8)
        out[case] = write_run(d / f"{case}.h5", genomes, start, force, flips, values), genomes, values
    return out


@pytest.mark.parametrize("case, force, optimum, value", [("case3", "O2", C2, O2_C2), ("case4", "O1", C1, O1_C1)])
def test_paper_claims_on_simulated_fronts(simulated_fronts, case, force, optimum, value, capsys):
    path, genomes, values = simulated_fronts[case]
    start = C1M if case == "case3" else C2
    assert run_cli(["topsis", str(path), "--weights", "1,0", "--json"]) == 0
    c = json.loads(capsys.readouterr().out)["choice"]
    assert c["genome"] == start and c["flips"] == 0 and c["score"] == 1.0
    for norm in ("vector", "minmax"):
        assert run_cli(["topsis", str(path), "--weights", "0,1", "--normalize", norm, "--json"]) == 0
        c = json.loads(capsys.readouterr().out)["choice"]
        # Case III: C2*; Case IV: C1* and C1*m tie exactly and C1* sorts first
        assert c["genome"] == optimum and c["flips"] == 19
        assert abs(c["objectives"][force] - value) < 2e-8


def test_cli_json_ranking_is_the_full_front(simulated_fronts, capsys):
    path, genomes, values = simulated_fronts["case3"]
    assert run_cli(["topsis", str(path), "--weights", "0.5,0.5", "--json"]) == 0
    out = json.loads(capsys.readouterr().out)
    assert set(out) >= {"choice", "ranking"}
    assert set(out["choice"]) == {"genome", "flips", "objectives", "score"}
    assert sorted(r["genome"] for r in out["ranking"]) == sorted(genomes)
    scores = [r["score"] for r in out["ranking"]]
    assert scores == sorted(scores, reverse=True) and out["ranking"][0]["genome"] == out["choice"]["genome"]
    # the CLI's scores are the hand-checked formula applied to the file's values
    x = np.array([[r["flips"], r["value"]] for r in out["ranking"]])
    slow = _slow_topsis_pymcdm_convention(x.tolist(), [0.5, 0.5], [False, True], "vector")
    np.testing.assert_allclose(scores, slow, atol=1e-12)


def test_minmax_changes_the_case3_compromise(simulated_fronts, capsys):
    path = simulated_fronts["case3"][0]
    picks = {}
    for norm in ("vector", "minmax"):
        assert run_cli(["topsis", str(path), "--weights", "0.5,0.5", "--normalize", norm, "--json"]) == 0
        picks[norm] = json.loads(capsys.readouterr().out)["choice"]["flips"]
    # vector normalisation shrinks the force column's spread (0.15..0.34 over a norm of about 1.2)
    # against flips' (0..19 over 49.7), so it settles for fewer flips than min-max
    assert picks["vector"] < picks["minmax"]


def test_plot_and_final_front(simulated_fronts, tmp_path, capsys):
    path = simulated_fronts["case4"][0]
    png = tmp_path / "front.png"
    assert run_cli(["topsis", str(path), "--weights", "0.5,0.5", "--front", "final", "--plot", str(png)]) == 0
    assert png.stat().st_size > 10_000
    assert "choice:" in capsys.readouterr().out
    assert run_cli(["topsis", str(path), "--weights", "0.5,0.5", "--plot", str(png)]) == 2
    assert "exists" in capsys.readouterr().err


def write_pareto_run(path, genomes, names, maximize, values, groups=("pareto_archive", "pareto_final")):
    """A run file of two objectives without flips, in the layout of `granforce evolve`."""
    with h5py.File(path, "w") as h5:
        h5.attrs["seed"] = 1
        h5.attrs["config_yaml"] = ""
        h5.attrs["genome_kind"] = "pattern"
        for name in groups:
            grp = h5.create_group(name)
            grp["genomes"] = np.array([[int(c) for c in x] for x in genomes], np.uint8)
            grp["objectives"] = np.asarray(values, float)
            grp.attrs["objective_names"] = json.dumps(names)
            grp.attrs["maximize"] = json.dumps(maximize)
    return path


def _hand_topsis_pick(x, w, benefit) -> int:
    """Vector normalisation, weighted, distances to the ideal and anti-ideal points."""
    x = np.asarray(x, float)
    v = x / np.sqrt((x ** 2).sum(axis=0)) * np.asarray(w)
    best = np.where(benefit, v.max(axis=0), v.min(axis=0))
    worst = np.where(benefit, v.min(axis=0), v.max(axis=0))
    d_best = np.sqrt(((v - best) ** 2).sum(axis=1))
    d_worst = np.sqrt(((v - worst) ** 2).sum(axis=1))
    return int(np.argmax(d_worst / (d_best + d_worst)))


PARETO_GENOMES = ["00000000", "00010000", "00110000", "01110001"]
PARETO_VALUES = [[0.1, 8], [0.2, 6], [0.35, 4], [0.6, 1]]


def test_plot_of_a_front_without_flips(tmp_path, capsys, monkeypatch):
    # issue 22 item 16: --plot read only a flips front, and a front of any two objectives was
    # refused as holding no 'front_archive' although it ranks without --plot
    from granforce.plots import switching as switch_figures

    run = write_pareto_run(tmp_path / "two.h5", PARETO_GENOMES, ["shield", "power"], [False, False], PARETO_VALUES)
    drawn = []
    original = switch_figures.pareto_figure
    monkeypatch.setattr(switch_figures, "pareto_figure", lambda *a, **k: (drawn.append((a, k)), original(*a, **k)))
    assert run_cli(["topsis", str(run), "--weights", "0.3,0.7", "--json"]) == 0
    plain = json.loads(capsys.readouterr().out)
    png = tmp_path / "front.png"
    assert run_cli(["topsis", str(run), "--weights", "0.3,0.7", "--json", "--plot", str(png)]) == 0
    assert json.loads(capsys.readouterr().out) == plain
    pick = _hand_topsis_pick(PARETO_VALUES, [0.3, 0.7], [False, False])
    assert plain["choice"]["genome"] == PARETO_GENOMES[pick]
    assert png.stat().st_size > 10_000
    (path, values, names, maximize, picks), kw = drawn[0]
    np.testing.assert_array_equal(values, PARETO_VALUES)
    assert (names, maximize, kw["chosen"]) == (["shield", "power"], [False, False], (0.3, 0.7))
    assert picks == [(w, _hand_topsis_pick(PARETO_VALUES, w, [False, False]))
                     for w in [(1.0, 0.0), (0.75, 0.25), (0.5, 0.5), (0.25, 0.75), (0.0, 1.0), (0.3, 0.7)]]
    # the final front, drawn the same way
    assert run_cli(["topsis", str(run), "--weights", "0.3,0.7", "--front", "final", "--plot", str(png),
                    "--overwrite"]) == 0
    assert "TOPSIS, final front of two.h5" in capsys.readouterr().out


def test_plot_refusals_say_the_true_reason_before_any_output(tmp_path, capsys):
    run = write_pareto_run(tmp_path / "two.h5", PARETO_GENOMES, ["shield", "power"], [False, False], PARETO_VALUES,
                           groups=("pareto_archive",))
    bad = tmp_path / "front.xyz"
    assert run_cli(["topsis", str(run), "--weights", "0.5,0.5", "--plot", str(bad)]) == 2
    captured = capsys.readouterr()
    assert captured.out == "" and not bad.exists()
    assert captured.err.startswith(f"granforce: error: {bad}: matplotlib cannot write a figure as '.xyz'")
    assert captured.err.count("\n") == 1
    png = tmp_path / "front.png"
    assert run_cli(["topsis", str(run), "--weights", "0.5,0.5", "--front", "final", "--plot", str(png)]) == 2
    captured = capsys.readouterr()
    assert captured.out == "" and not png.exists()
    assert captured.err == f"granforce: error: {run}: holds no final front; it has the archive front (--front archive)\n"
    empty = tmp_path / "empty.h5"
    with h5py.File(empty, "w") as h5:
        h5["forces"] = np.zeros((1, 5))
    assert run_cli(["topsis", str(empty), "--weights", "0.5,0.5", "--plot", str(png)]) == 2
    captured = capsys.readouterr()
    assert captured.out == "" and not png.exists()
    assert captured.err == (f"granforce: error: {empty}: holds no front 'front_archive' or 'pareto_archive' (write one "
                            "with `granforce evolve` on a config with two objectives)\n")


# ---------------------------------------------------------------- bad input

@pytest.mark.parametrize("weights", ["1", "a,b", "-1,2", "0,0", "nan,1", "1,2,3", "inf,1"])
def test_cli_bad_weights(simulated_fronts, weights, capsys):
    path = simulated_fronts["case3"][0]
    assert run_cli(["topsis", str(path), f"--weights={weights}"]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and "--weights" in err and "Traceback" not in err


def test_cli_bad_files(tmp_path, simulated_fronts, capsys):
    missing = tmp_path / "missing.h5"
    assert run_cli(["topsis", str(missing), "--weights", "1,1"]) == 2
    assert "missing.h5" in capsys.readouterr().err
    text = tmp_path / "text.h5"
    text.write_text("not hdf5")
    assert run_cli(["topsis", str(text), "--weights", "1,1"]) == 2
    assert "not an HDF5 file" in capsys.readouterr().err
    nofront = tmp_path / "nofront.h5"
    with h5py.File(nofront, "w") as h5:
        h5["forces"] = np.zeros((1, 5))
    assert run_cli(["topsis", str(nofront), "--weights", "1,1"]) == 2
    err = capsys.readouterr().err
    assert "holds no front 'front_archive'" in err and err.count("\n") == 1
    only_archive = write_run(tmp_path / "a.h5", [C1M, C2], C1M, "O2", "O3", [0.15, O2_C2], groups=("front_archive",))
    assert run_cli(["topsis", str(only_archive), "--weights", "1,1", "--front", "final"]) == 2
    assert "--front archive" in capsys.readouterr().err
    path = simulated_fronts["case3"][0]
    for args, word in ((["--normalize", "l2"], "--normalize"), (["--front", "best"], "--front")):
        assert run_cli(["topsis", str(path), "--weights", "1,1", *args]) == 2
        assert word in capsys.readouterr().err


def test_cli_corrupt_fronts(tmp_path, capsys):
    bad_value = write_run(tmp_path / "nan.h5", [C1M, C2], C1M, "O2", "O3", [0.15, float("nan")])
    assert run_cli(["topsis", str(bad_value), "--weights", "1,1"]) == 2
    assert "value[1]" in capsys.readouterr().err
    empty = tmp_path / "empty.h5"
    write_run(empty, [C1M], C1M, "O2", "O3", [0.15])
    with h5py.File(empty, "a") as h5:
        for name in ("front_archive",):
            del h5[name]["genomes"], h5[name]["flips"], h5[name]["value"]
            h5[name]["genomes"] = np.zeros((0, 23), np.uint8)
            h5[name]["flips"] = np.zeros(0, np.int64)
            h5[name]["value"] = np.zeros(0)
    assert run_cli(["topsis", str(empty), "--weights", "1,1"]) == 2
    assert "is empty" in capsys.readouterr().err
    wrong = write_run(tmp_path / "wrong.h5", [C1M, C2], C1M, "O2", "O3", [0.15, O2_C2])
    with h5py.File(wrong, "a") as h5:
        h5["front_archive"].attrs["start"] = C2
    assert run_cli(["topsis", str(wrong), "--weights", "1,1"]) == 2
    assert "flips do not match" in capsys.readouterr().err


def test_reference_csv_is_the_published_one():
    # tests/data holds a verbatim subset of ../shared/reference/pareto_final_populations.csv
    ref = REFERENCE / "pareto_final_populations.csv"
    if not ref.is_file():
        pytest.skip("reference data not beside the checkout")
    with open(ref) as fh:
        published = {(r["case"], r["seed"], r["id"]): r for r in csv.DictReader(fh)}
    with open(DATA / "pareto_fronts_case3s5_case4s1.csv") as fh:
        for r in csv.DictReader(fh):
            assert published[(r["case"], r["seed"], r["id"])] == r
