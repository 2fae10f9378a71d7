"""Exhaustive enumeration on a scene small enough to check against direct solves."""
from __future__ import annotations

import json

import numpy as np
import pytest

import granforce
from granforce.dem.scene import lattice_scene
from granforce.design.exhaustive import (
    canonical_indices, certify_optimum, enumerate_patterns, exact_front, genomes_of, index_of, mirror_indices,
)
from granforce.design.objectives import ObjectiveSpec, evaluate
from granforce.genome import genome_to_str, mirror_genome
from tests.conftest import run_cli

ROWS = (4, 3, 4)


@pytest.fixture(scope="module")
def small():
    scene = lattice_scene(rows=ROWS)
    enum = enumerate_patterns(scene)
    direct = granforce.solve(scene, genomes_of(np.arange(1 << scene.n), scene.n))
    return scene, enum, direct


def test_bit_order_and_mirror_indices():
    g = "10110000000"
    assert index_of(np.array([int(c) for c in g])) == 0b1101
    assert genome_to_str(genomes_of([0b1101], 11)[0]) == g
    idx = np.arange(1 << 11)
    mirrored = mirror_indices(idx, ROWS)
    for i in (1, 37, 1000):
        assert genome_to_str(genomes_of([mirrored[i]], 11)[0]) == mirror_genome(genome_to_str(genomes_of([i], 11)[0]), ROWS)
    canon = canonical_indices(11, ROWS)
    palindromes = np.count_nonzero(mirrored == idx)
    assert canon.size == (idx.size + palindromes) // 2


def test_mirror_pairs_solved_once_match_direct_solves(small):
    scene, enum, direct = small
    assert enum.solved < 1 << scene.n
    assert enum.converged.all() and direct.converged.all()
    # mirrored forces are the reversed forces of the mirror image (left-right symmetry)
    clean = ~(direct.doubt | enum.flagged)
    np.testing.assert_allclose(enum.forces[clean], direct.forces[clean], rtol=0, atol=1e-10)


def test_certified_optimum_is_the_brute_force_maximum(small):
    scene, enum, direct = small
    spec = ObjectiveSpec("mid", "force", (1, 2))
    cert = certify_optimum(scene, enum, spec)
    values = evaluate([spec], direct.genomes, direct.forces)[:, 0]
    assert abs(cert.value - values.max()) < 1e-9
    best = np.flatnonzero(values >= values.max() - 1e-9)
    assert cert.ties == best.size
    assert cert.genome in {genome_to_str(direct.genomes[i]) for i in best}
    assert cert.mirror == mirror_genome(cert.genome, ROWS)


def test_exact_front_matches_brute_force(small):
    scene, enum, direct = small
    spec = ObjectiveSpec("odd", "force", (0, 2))
    start = np.array([1, 0, 1, 0, 1, 0, 1, 0, 1, 0, 1], np.uint8)
    front = exact_front(scene, enum, spec, start)
    values = evaluate([spec], direct.genomes, direct.forces)[:, 0]
    flips = np.count_nonzero(direct.genomes != start, axis=1)
    expected, best = [], -np.inf
    for d in range(scene.n + 1):
        if (flips == d).any() and values[flips == d].max() > best + 1e-9:
            best = values[flips == d].max()
            expected.append((d, best))
    assert [(p["flips"], round(p["value"], 9)) for p in front] == [(d, round(v, 9)) for d, v in expected]
    assert front[0]["flips"] == 0 and front[0]["genome"] == "10101010101"


def test_cli_json_and_refusal(tmp_path, capsys):
    cfg = tmp_path / "small.yaml"
    cfg.write_text("scene: {rows: [4, 3, 4]}\nobjectives:\n  - {name: O, kind: force, particles: [1, 4]}\n"
                   "  - {name: F, kind: flips, start: '00000000000'}\n")
    assert run_cli(["enumerate", str(cfg), "--json", "--out", str(tmp_path / "e.h5")]) == 0
    out = json.loads(capsys.readouterr().out)
    assert out["patterns"] == 2048 and set(out["optimum"]) == {"value", "genome", "mirror"}
    value = out["front"][0]["value"]
    assert out["front"][0] == {"genome": "0" * 11, "flips": 0, "value": pytest.approx(value),
                               "objectives": {"F": 0, "O": pytest.approx(value)}}
    assert out["optima"]["O"]["sense"] == "max" and out["optima"]["O"]["mirror"] is not None
    big = tmp_path / "big.yaml"
    big.write_text("scene: {rows: [12, 11, 12]}\nobjectives:\n  - {name: O, kind: force, particles: [1]}\n")
    assert run_cli(["enumerate", str(big)]) == 2
    err = capsys.readouterr().err
    assert "2^35" in err and len(err.strip().splitlines()) == 1
    sweep = tmp_path / "sweep.yaml"
    sweep.write_text("scene: {rows: [4, 3, 4], load: {start: 0.01, stop: 0.02, count: 3}}\n"
                     "objectives:\n  - {name: O, kind: force, particles: [1]}\n")
    assert run_cli(["enumerate", str(sweep), "--out", str(tmp_path / "s.h5")]) == 2   # it used to enumerate one load
    err = capsys.readouterr().err.strip()
    assert err == f"granforce: error: {sweep}: enumerate solves at one load, but scene.load is a sweep (start/stop/count)"
    assert not (tmp_path / "s.h5").exists()
    mid = tmp_path / "mid.yaml"
    mid.write_text("scene: {rows: [6, 5, 6, 5]}\nobjectives:\n  - {name: O, kind: force, particles: [1]}\n")
    assert run_cli(["enumerate", str(mid), "--max-minutes", "0.01"]) == 2
    assert "would take about" in capsys.readouterr().err
