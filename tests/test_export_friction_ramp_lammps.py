"""``granforce export --lammps`` of a friction scene's Instron ramp (granforce.pipeline.friction.
lammps, granforce.pipeline.composed.export.relaxation_deck) run in LAMMPS: on the paper's scene and
on a composed scene with a load sweep, LAMMPS running the deck ends every stage at the md step
granforce's ramp ends it at, with the top wall where granforce's is, and its last floor forces
are granforce's; on the paper's scene they are also the paper's own md ramp (its drag implicit,
granforce.dem.friction.md) to 3e-5 F_i. Without LAMMPS: the deck's stages are the config's
ramp (its loads, ramp_steps and each load's tolerance)."""
from __future__ import annotations

import json
import re
from pathlib import Path

import numpy as np
import pytest

from granforce.dem.composed import friction as cf
from granforce.dem.composed.scene import composed_from_scene
from granforce.dem.friction.ramp import frictional_ramp
from granforce.dem.laws.friction import Friction
from granforce.genome import NAMED_GENOMES
from tests.conftest import run_cli
from tests.lammps_dem import import_lammps, needs_lammps

LOADS = (0.005, 0.01, 0.015, 0.02)
PAPER = ("scene:\n  load: {start: 0.005, stop: 0.02, count: 4}\n  ramp_steps: 1000\n"
         "  friction: {mu: 0.3, mu_wall: 0.3, tangential: mindlin, kt_ratio: 1.0}\nsolver: {method: md, tol: 1.0e-8}\n")
COMPOSED = ("scene:\n  rows: [3, 2, 3]\n  contact: harmonic\n  boundary: {x: walls, top: load}\n"
            "  friction: {mu: 0.3, mu_wall: 0.3, tangential: linear_history}\n"
            "  load: {start: 0.01, stop: 0.03, count: 3}\n  ramp_steps: 50\nsolver: {tol: 1.0e-8}\n")
C_STAR = NAMED_GENOMES["C*"]
STAGE = re.compile(r"^granforce stage (\d+) of (\d+): load (\S+), md step (\d+), top y (\S+)$")
RAMP = re.compile(r"^variable load equal ternary\(step-v_s0<=(\d+),(\S+)\+\((\S+)\)\*\(step-v_s0\)/(\d+),(\S+)\)$")
HALT = re.compile(r"^fix stop all halt 1 v_(?:rest|settled) < (\S+) error continue message no$")


def _export(tmp_path: Path, text: str, genome: str, capsys) -> tuple[Path, dict]:
    path = tmp_path / "c.yaml"
    path.write_text(text)
    capsys.readouterr()
    assert run_cli(["export", str(path), "--genome", genome, "--lammps", str(tmp_path / "s.data"), "--json"]) == 0
    return path, json.loads(capsys.readouterr().out)


def _scene_and_run(path: Path, genome: str):
    """The config's scene as a composed one and granforce's md ramp of it, as the deck runs it."""
    from granforce.config import load_config, scene_from_config
    from granforce.config.composed import composed_scene_from_config, relax_options

    cfg, _ = load_config(path)
    if cfg.scene.is_composed:
        scene, options = composed_scene_from_config(cfg), relax_options(cfg)
    else:
        scene = composed_from_scene(scene_from_config(cfg))
        options = {"ramp_steps": cfg.scene.ramp_steps, "tol": cfg.solver.tol, "max_steps": cfg.solver.max_steps}
    k = scene.stiffness(np.array([int(c) for c in genome])).astype(float)
    return cfg, scene, k, cf.relax(scene, k, cfg.scene.friction.law(), np.asarray(cfg.scene.loads()), **options)


def _run_deck(folder: Path, monkeypatch):
    """LAMMPS running s.data.in in its folder: (the instance, every stage line of its log)."""
    monkeypatch.chdir(folder)
    lmp = import_lammps()(cmdargs=["-log", "log.lammps", "-screen", "none", "-nocite"])
    lmp.file("s.data.in")
    lmp.flush_buffers()   # the log's last lines
    lines = [m.groups() for m in map(STAGE.match, (folder / "log.lammps").read_text().splitlines()) if m]
    return lmp, lines


def _floor(lmp, scene, types: int) -> np.ndarray:
    """Each bottom disk's normal force on the floor, from the deck's floor fixes."""
    from lammps import LMP_STYLE_ATOM, LMP_TYPE_ARRAY

    n_atoms = int(scene.active.sum())
    nlocal = lmp.extract_setting("nlocal")
    ids = np.asarray(lmp.numpy.extract_atom("id"))[:nlocal]
    total = np.zeros(n_atoms)
    for t in range(1, types + 1):
        arr = np.asarray(lmp.numpy.extract_fix(f"floor{t}", LMP_STYLE_ATOM, LMP_TYPE_ARRAY))[:nlocal]
        mine = ids <= n_atoms
        total[ids[mine] - 1] += arr[mine, 2]
    by_disk = np.zeros(scene.n)
    by_disk[np.flatnonzero(scene.active)] = total
    return by_disk[scene.bottom]


def test_the_deck_s_stages_are_the_config_s_ramp(tmp_path, capsys):
    """Each stage's load, its ramp from the load before over ramp_steps md steps, and its
    tolerance tol F_i (F_i the stage's load): read off the deck against the config."""
    _export(tmp_path, PAPER, "C*", capsys)
    lines = (tmp_path / "s.data.in").read_text().splitlines()
    ramps = [m.groups() for m in map(RAMP.match, lines) if m]
    assert [(int(r), float(a), float(a) + float(b), int(r2), float(to)) for r, a, b, r2, to in ramps] == [
        (1000, LOADS[i], pytest.approx(LOADS[i + 1], abs=1e-15), 1000, LOADS[i + 1]) for i in range(3)]
    assert [float(m.group(1)) for m in map(HALT.match, lines) if m] == pytest.approx([1e-8 * f for f in LOADS],
                                                                                      rel=1e-12)
    settled = [line for line in lines if line.startswith("variable settled equal ")]
    assert settled == ["variable settled equal ternary(step-v_s0>1000,v_rest,1.0e300)"] * 3


@needs_lammps()
@pytest.mark.parametrize("text, genome", [(PAPER, C_STAR), (COMPOSED, "01010101")], ids=["paper", "composed"])
def test_lammps_running_the_ramp_deck_is_granforces_ramp(tmp_path, capsys, monkeypatch, text, genome):
    """Every stage ends at granforce's md step with the top wall where granforce's is (1e-10 D;
    measured 4e-13), the last floor forces granforce's (1e-9 F_i); and friction mattered (the
    ramp's end is not the frictionless state)."""
    path, summary = _export(tmp_path, text, genome, capsys)
    cfg, scene, k, run = _scene_and_run(path, genome)
    assert run.converged and summary["md_steps"] == sum(s.md_steps for s in run.stages)
    lmp, stages = _run_deck(tmp_path, monkeypatch)
    assert len(stages) == len(run.stages)
    ends = np.cumsum([s.md_steps for s in run.stages])
    for (s, count, load, step, top), stage, end in zip(stages, run.stages, ends):
        assert (int(count), float(load), int(step)) == (len(run.stages), stage.load, int(end))
        assert abs(float(top) - stage.state.q[2 * scene.n]) < 1e-10
    types = int(next(line.split()[0] for line in (tmp_path / "s.data").read_text().splitlines()
                     if line.endswith(" atom types")))
    floor = _floor(lmp, scene, types) / run.force_unit
    lmp.close()
    np.testing.assert_allclose(floor, run.stages[-1].floor, rtol=0, atol=1e-9)
    # the paper scene's "forces" are its ramp_solver's (with --vtk), the deck's ramp's md_ramp_forces
    said = summary["md_ramp_forces"] if not cfg.scene.is_composed else summary["forces"]
    np.testing.assert_allclose(said, run.stages[-1].floor, rtol=0, atol=0)
    frictionless = cf.relax(scene, k, Friction(0.0, 0.0, cfg.scene.friction.tangential),
                            np.asarray(cfg.scene.loads()), ramp_steps=int(cfg.scene.ramp_steps), tol=1e-8)
    assert np.abs(floor - frictionless.stages[-1].floor).max() > 1e-4


@needs_lammps()
def test_on_the_paper_scene_the_deck_ends_where_the_paper_md_ramp_does(tmp_path, capsys, monkeypatch):
    """The paper's own md ramp (granforce.dem.friction.md, its drag implicit, a different kernel)
    at every bottom disk to 3e-5 F_i (tests/test_composed_friction.py's bound for the drag)."""
    from granforce.config import load_config, scene_from_config

    path, _ = _export(tmp_path, PAPER, "C*", capsys)
    cfg, _ = load_config(path)
    paper = frictional_ramp(scene_from_config(cfg), C_STAR, cfg.scene.friction.law(), LOADS, ramp_steps=1000,
                            tol=1e-8)
    assert paper.converged.all()
    _, scene, _, run = _scene_and_run(path, C_STAR)
    lmp, _ = _run_deck(tmp_path, monkeypatch)
    floor = _floor(lmp, scene, 2) / run.force_unit
    lmp.close()
    assert np.abs(floor - paper.forces[-1]).max() < 3e-5


def test_a_ramp_that_does_not_converge_writes_nothing(tmp_path, capsys):
    path = tmp_path / "c.yaml"
    path.write_text(PAPER.replace("tol: 1.0e-8}", "tol: 1.0e-8, max_steps: 50}"))
    capsys.readouterr()
    assert run_cli(["export", str(path), "--genome", "C*", "--lammps", str(tmp_path / "s.data")]) == 2
    err = capsys.readouterr().err.strip()
    assert len(err.splitlines()) == 1 and "does not converge at load 0.005" in err and "nothing was written" in err
    assert not (tmp_path / "s.data").exists() and not (tmp_path / "s.data.in").exists()
