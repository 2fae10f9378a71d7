"""Config validation: every bad input names its file and key."""
from __future__ import annotations

from pathlib import Path

import pytest

from granforce.config import load_config, objective_specs, scene_from_config
from granforce.errors import UserError

CONFIGS = Path(__file__).resolve().parents[1] / "configs"


@pytest.mark.parametrize("name", ["feasibility", "case1", "case2", "case3", "case4", "sweep"])
def test_shipped_configs_validate(name):
    cfg, text = load_config(CONFIGS / f"{name}.yaml")
    assert text.strip()
    scene = scene_from_config(cfg)
    assert scene.n == 23 and scene.k_ratio == 3.0


def test_paper_table1_budgets():
    assert load_config(CONFIGS / "feasibility.yaml")[0].afpo.population == 50
    assert load_config(CONFIGS / "feasibility.yaml")[0].afpo.generations == 250
    for case in ("case1", "case2", "case3", "case4"):
        cfg = load_config(CONFIGS / f"{case}.yaml")[0]
        assert (cfg.afpo.population, cfg.afpo.generations) == (100, 500)


def test_case3_starts_from_the_mirror_of_c1():
    cfg, _ = load_config(CONFIGS / "case3.yaml")
    flips = [s for s in objective_specs(cfg) if s.kind == "flips"][0]
    assert "".join(map(str, flips.start)) == "10101100101010111010100"  # C1*m, reference README


@pytest.mark.parametrize(
    "text,needle",
    [
        ("scene: {rows: [5, 4, 5}\n", "YAML syntax error at line 1"),
        ("scene: {k_ratoi: 3}\n", "unknown key 'scene.k_ratoi'"),
        ("solvr: {}\n", "unknown key 'solvr'"),
        ("scene: {k_ratio: -1}\n", "scene.k_ratio"),
        ("scene: {load: 0}\n", "scene.load"),
        ("solver: {method: magic}\n", "solver.method"),
        ("objectives: [{name: X, kind: force, particles: [7]}]\n", "particle 7"),
        ("objectives: [{name: X, kind: flips, start: '0101'}]\n", "4 characters"),
        ("scene: {rows: [5, 2, 5]}\n", "scene.rows"),
        ("- just\n- a list\n", "top level must be a mapping"),
    ],
)
def test_bad_configs_name_the_file_and_key(tmp_path, text, needle):
    path = tmp_path / "bad.yaml"
    path.write_text(text)
    with pytest.raises(UserError) as err:
        load_config(path)
    message = str(err.value)
    assert str(path) in message and needle in message
    assert "\n" not in message


def test_missing_config_file(tmp_path):
    with pytest.raises(UserError, match="no such config file"):
        load_config(tmp_path / "nope.yaml")


@pytest.mark.parametrize("written", ["1e-2", "1E-2", "+1e-2", "1.0e-2", "10e-3", "0.01"])
def test_a_load_in_exponent_notation_is_a_number(written):
    # YAML 1.1 reads 1e-2 as a text (no dot, no signed exponent), which was refused as "expected a number"
    from granforce.config import parse_config

    cfg = parse_config(f"scene: {{load: {written}}}\n")
    plain = parse_config("scene: {load: 0.01}\n")
    assert cfg == plain and cfg.scene.load == 0.01
    assert scene_from_config(cfg).same_as(scene_from_config(plain))


@pytest.mark.parametrize("key,written,value", [
    ("scene: {top_wall_mass: %s}", "1E5", 1e5), ("photo: {background: %s}", "-2.5e-3", -2.5e-3),
    ("scene: {k_ratio: %s}", ".5", 0.5), ("scene: {k_ratio: %s}", "5.", 5.0), ("photo: {background: %s}", "-.5", -0.5),
    ("solver: {tol: %s}", "1.0e-10", 1e-10), ("solver: {tol: %s}", "1e-10", 1e-10),
])
def test_every_float_form_is_read_as_a_number(key, written, value):
    from granforce.config import parse_config

    cfg = parse_config(key % written + "\n")
    section, name = key.split(":")[0], key.split("{")[1].split(":")[0]
    assert getattr(getattr(cfg, section), name) == value


def test_a_config_file_reads_exponents_too(tmp_path):
    path = tmp_path / "exp.yaml"
    path.write_text("scene: {load: 1e-2}\nsolver: {tol: 1e-10}\n")
    cfg, text = load_config(path)
    assert cfg.scene.load == 0.01 and cfg.solver.tol == 1e-10 and "1e-2" in text
