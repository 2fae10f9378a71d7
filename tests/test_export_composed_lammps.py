"""``granforce export --lammps`` of composed scenes (granforce.io.lammps_composed) run in LAMMPS:
frictionless, the deck's `run 0` balances granforce's solved state and LAMMPS relaxing it from a
disturbed start (damped md, the deck's own model) comes back to it, positions and every wall
force; with friction, LAMMPS running the deck is granforce.dem.composed.friction.relax: the same
md steps, positions and floor forces. Also the data file's atoms, diameters, types and box
against the scene, the pair constants against the laws, and the refusals."""
from __future__ import annotations

import json
import math
from pathlib import Path
from types import SimpleNamespace

import numpy as np
import pytest

from granforce.dem.geometry.boundary import BOTTOM, LEFT, RIGHT, TOP
from granforce.errors import UserError
from tests.conftest import ROOT, run_cli
from tests.lammps_dem import import_lammps, needs_lammps, residual_commands

needs = needs_lammps()

BOX = ("scene:\n  rows: [3, 4, 3]\n  contact: {law}\n  pair_stiffness: {rule}\n{extra}"
       "  boundary: {{x: walls, top: fixed, compression: 0.02{side}}}\n{friction}")
FREE = "scene:\n  rows: [3, 4, 3]\n  contact: {law}\n  load: 0.01\n{friction}"
PERIODIC = ("scene:\n  disks: disks.csv\n  contact: {law}\n  boundary: {{x: periodic, top: {top}{box}}}\n"
            "{load}{friction}")
LINEAR_HISTORY = "  friction: {mu: 0.3, mu_wall: 0.3, tangential: linear_history}\n"
MINDLIN = "  friction: {mu: 0.3, mu_wall: 0.3, tangential: mindlin, kt_ratio: 0.8}\n"
WIDTH = 3.99


def _disk_file(folder: Path) -> None:
    """Rows of 4, 3 and 4 disks in the period 3.99 (a row of 4 touches itself across it, the
    row of 3 has a hole at x = 0), radii 0.49 to 0.51 and moduli 1, 1.7 going round: every
    contact's k_n is its own."""
    lines = [f"# width {WIDTH}", "x,y,radius,stiffness"]
    i = 0
    for r, count in enumerate((4, 3, 4)):
        for c in range(count):
            radius = 0.5 + 0.01 * math.sin(1.0 + 2.3 * i)
            y = radius if r == 0 else 0.5 + r * math.sqrt(3) / 2
            x = (c + 0.5 + 0.5 * (r % 2)) * WIDTH / 4
            lines.append(f"{x!r},{y!r},{radius!r},{1.0 if i % 2 == 0 else 1.7}")
            i += 1
    (folder / "disks.csv").write_text("\n".join(lines) + "\n")


def _config(folder: Path, text: str) -> Path:
    _disk_file(folder)
    path = folder / "c.yaml"
    path.write_text(text)
    return path


def _export(path: Path, genome: str, capsys, *extra) -> dict:
    capsys.readouterr()
    data = path.parent / "s.data"
    assert run_cli(["export", str(path), "--genome", genome, "--lammps", str(data), "--json", *extra]) == 0
    return json.loads(capsys.readouterr().out)


def _scene(path: Path):
    from granforce.config import load_config
    from granforce.config.composed import composed_scene_from_config

    cfg, _ = load_config(path)
    return cfg, composed_scene_from_config(cfg)


def _k(scene, genome: str) -> np.ndarray:
    return scene.stiffness(np.array([int(c) for c in genome])).astype(float)


def _lammps(folder: Path, monkeypatch):
    """A LAMMPS instance that has run the export's deck, s.data.in, in its folder."""
    monkeypatch.chdir(folder)
    lmp = import_lammps()(cmdargs=["-log", "none", "-screen", "none", "-nocite"])
    lmp.file("s.data.in")
    return lmp


def _atoms(lmp, n_atoms: int):
    """(ids, x (n, 2), f (n, 2)) in atom id order."""
    ids = np.asarray(lmp.numpy.extract_atom("id"))[:lmp.extract_setting("nlocal")]
    order = np.argsort(ids)
    x = np.asarray(lmp.numpy.extract_atom("x"))[order][:n_atoms, :2]
    f = np.asarray(lmp.numpy.extract_atom("f"))[order][:n_atoms, :2]
    return ids[order][:n_atoms], x, f


def _wall_forces(lmp, n_atoms: int, types: int, periodic: bool) -> dict:
    """{wall: (n_atoms,) each disk's normal force on it}, from the deck's wall fixes' contacts."""
    from lammps import LMP_STYLE_ATOM, LMP_TYPE_ARRAY

    nlocal = lmp.extract_setting("nlocal")
    ids = np.asarray(lmp.numpy.extract_atom("id"))[:nlocal]
    out = {}
    walls = (("floor", BOTTOM, 2, 1.0), ("top", TOP, 2, -1.0))
    if not periodic:
        walls = (("left", LEFT, 1, 1.0), ("right", RIGHT, 1, -1.0)) + walls
    for name, code, column, sign in walls:
        total = np.zeros(n_atoms)
        for t in range(1, types + 1):
            arr = np.asarray(lmp.numpy.extract_fix(f"{name}{t}", LMP_STYLE_ATOM, LMP_TYPE_ARRAY))[:nlocal]
            mine = ids <= n_atoms
            total[ids[mine] - 1] += sign * arr[mine, column]
        out[code] = total
    return out


def _types(folder: Path) -> int:
    for line in (folder / "s.data").read_text().splitlines():
        if line.endswith(" atom types"):
            return int(line.split()[0])
    raise AssertionError("no atom types line")


def _relax(lmp, dt: float, tol_abs: float, seed: int = 7):
    """Disturb the disks by up to 1e-3 D and relax them by damped md on the deck's own model."""
    from granforce.dem.relax.md import DRAG

    for line in [f"displace_atoms all random 1e-3 1e-3 0 {seed} units box", "fix move all nve/sphere disc",
                 f"fix drag all viscous {DRAG!r}", "variable spindrag atom 0.5*mass*radius^2",
                 *residual_commands(DRAG, dt), f"fix stop all halt 10 v_res < {tol_abs!r} error continue message no",
                 "run 2000000 pre yes post no"]:
        lmp.command(line)
    return float(lmp.extract_variable("res"))


def _gap(scene, x_lmp: np.ndarray, q: np.ndarray, skip: np.ndarray) -> float:
    """The largest distance of LAMMPS's disks from granforce's (a periodic x: the minimum image,
    less the common shift along x that a periodic floor leaves free)."""
    active = np.flatnonzero(scene.active)
    dx = x_lmp[:, 0] - q[2 * active]
    dy = x_lmp[:, 1] - q[2 * active + 1]
    keep = ~skip[active]
    if scene.periodic:
        dx = (dx + scene.width / 2) % scene.width - scene.width / 2
        dx = dx - dx[keep].mean()
    return float(max(np.abs(dx[keep]).max(), np.abs(dy[keep]).max()))


FRICTIONLESS = [
    pytest.param(BOX.format(law="harmonic", rule="series", extra="", side="", friction=""), "0110100110",
                 id="harmonic-box"),
    pytest.param(BOX.format(law="linear", rule="equal_same", extra="", side=", side_compression: 0.01", friction=""),
                 "0110100111", id="linear-box-equal_same"),
    pytest.param(PERIODIC.format(law="harmonic", top="fixed", box=", compression: 0.02", load="", friction=""),
                 "01101001101", id="periodic-disks-harmonic"),
    pytest.param(PERIODIC.format(law="hertz", top="load", box="", load="  load: 0.01\n", friction=""),
                 "01101001101", id="periodic-disks-hertz-free-top"),
    pytest.param(FREE.format(law="harmonic", friction=""), "0110100110", id="harmonic-free-top"),
]


@needs
@pytest.mark.parametrize("text, genome", FRICTIONLESS)
def test_lammps_relaxes_the_frictionless_deck_to_granforces_state(tmp_path, capsys, monkeypatch, text, genome):
    """The deck's `run 0` balances the solved state (every force below 1e-12 of the force
    scale); disturbed by up to 1e-3 D and relaxed by LAMMPS on the deck's model (damped md to
    1e-13 of the scale), every disk comes back to granforce's composed static state within 1e-9 D
    (a periodic x: up to the common shift along x that its floor leaves free) and every wall force
    within 1e-9 of the scale; a free top's forces sum to its load."""
    from granforce.dem.composed.friction import md_step
    from granforce.dem.composed.static import static_state

    path = _config(tmp_path, text)
    _export(path, genome, capsys)
    _, scene = _scene(path)
    k = _k(scene, genome)
    state = static_state(scene, k)
    assert state.converged
    scale = state.force_scale
    n_atoms = int(scene.active.sum())
    types = _types(tmp_path)
    lmp = _lammps(tmp_path, monkeypatch)
    ids, x, f = _atoms(lmp, n_atoms)
    skip = state.rattlers
    assert np.abs(f[~skip[scene.active]]).max() < 1e-12 * scale
    assert _gap(scene, x, state.q, np.zeros(scene.n, bool)) < 1e-14
    tol_abs = max(1e-13 * scale, 2e-14)   # the round-off floor of a free top's small forces: 4e-15
    assert _relax(lmp, md_step(scene, k), tol_abs) < tol_abs
    _, x, _ = _atoms(lmp, n_atoms)
    assert _gap(scene, x, state.q, skip) < 1e-9
    walls = _wall_forces(lmp, n_atoms, types, scene.periodic)
    for code, theirs in walls.items():
        ours = state.wall_forces(code)[scene.active]
        assert np.abs(theirs - ours).max() < 1e-9 * scale, code
    if scene.free_top:
        assert abs(walls[TOP].sum() - scene.load) < 1e-9 * scale
    lmp.close()


FRICTIONAL = [
    pytest.param(BOX.format(law="linear", rule="series", extra="", side=", side_compression: 0.01",
                            friction=LINEAR_HISTORY), "0110100110", id="linear-box"),
    pytest.param(BOX.format(law="harmonic", rule="series", extra="", side="", friction=LINEAR_HISTORY),
                 "0100100110", id="harmonic-box"),
    pytest.param(FREE.format(law="harmonic", friction=LINEAR_HISTORY), "0110100110", id="harmonic-free-top"),
    pytest.param(PERIODIC.format(law="hertz", top="fixed", box=", compression: 0.02", load="", friction=MINDLIN),
                 "01101001101", id="periodic-disks-hertz-mindlin"),
    pytest.param(PERIODIC.format(law="linear", top="load", box="", load="  load: 0.01\n", friction=LINEAR_HISTORY),
                 "01101001101", id="periodic-disks-linear-free-top"),
]


@needs
@pytest.mark.parametrize("text, genome", FRICTIONAL)
def test_lammps_running_the_frictional_deck_is_granforces_relaxation(tmp_path, capsys, monkeypatch, text, genome):
    """LAMMPS running the deck (from the data file's start, at rest) stops at the md step that
    granforce.dem.composed.friction.relax stops at, with every disk where granforce's is (1e-11
    D; measured 2e-14 to 3e-13) and every floor force granforce's (1e-10 of the force scale;
    measured 5e-16 to 4e-12); a free top wall's dummy atom where granforce's top is. And friction
    mattered: the state is not the frictionless one."""
    from granforce.dem.composed import friction as cf
    from granforce.dem.composed.static import static_state
    from granforce.config.composed import relax_options

    path = _config(tmp_path, text)
    summary = _export(path, genome, capsys)
    cfg, scene = _scene(path)
    k = _k(scene, genome)
    run = cf.relax(scene, k, cfg.scene.friction.law(), None, **relax_options(cfg))
    last = run.stages[-1]
    assert run.converged and summary["md_steps"] == last.md_steps
    scale = cf.force_scale(scene, k)
    n_atoms = int(scene.active.sum())
    lmp = _lammps(tmp_path, monkeypatch)
    assert int(lmp.get_thermo("step")) == last.md_steps
    _, x, _ = _atoms(lmp, n_atoms)
    assert _gap(scene, x, last.state.q, np.zeros(scene.n, bool)) < 1e-11
    walls = _wall_forces(lmp, n_atoms, _types(tmp_path), scene.periodic)
    active = np.flatnonzero(scene.active)
    floor = np.zeros(scene.n)
    floor[active] = walls[BOTTOM]
    unit = scene.f_in or 1.0
    np.testing.assert_allclose(floor[scene.bottom] / unit, last.floor, rtol=0, atol=1e-10 * scale / unit)
    if scene.free_top:
        _, plate, _ = _atoms(lmp, n_atoms + 1)
        assert abs(plate[-1, 1] - last.state.q[2 * scene.n]) < 1e-11
    lmp.close()
    frictionless = static_state(scene, k).wall_forces(BOTTOM)[scene.bottom] / unit
    assert np.abs(last.floor - frictionless).max() > 1e-6 * scale / unit


# ---- the data file against the scene -------------------------------------------------------------

def _data(path: Path):
    """(header comments, counts, box, atoms (id, type, diameter, density, x, y)) of a data file."""
    lines = path.read_text().splitlines()
    comments = [line[2:] for line in lines if line.startswith("# ")]
    counts = {line.split()[1]: int(line.split()[0]) for line in lines if line.endswith((" atoms", " atom types"))}
    box = {line.split()[2]: (float(line.split()[0]), float(line.split()[1])) for line in lines
           if line.endswith(("xlo xhi", "ylo yhi", "zlo zhi"))}
    start = lines.index("Atoms # sphere") + 2
    atoms = np.array([[float(v) for v in line.split()] for line in lines[start:] if line.strip()])
    return comments, counts, box, atoms


def _law_constant(law: str, rule: str, ki, kj, ri, rj) -> float:
    kij = ki if rule == "equal_same" and ki == kj else ki * kj / (ki + kj)
    return kij / (ri + rj) ** 2 if law == "harmonic" else kij


@pytest.mark.parametrize("text, genome, law, rule", [
    (BOX.format(law="harmonic", rule="series", extra="  vacancies: [6]\n", side="", friction=""), "0110100110",
     "harmonic", "series"),
    (PERIODIC.format(law="harmonic", top="fixed", box=", compression: 0.02", load="", friction=""), "01101001101",
     "harmonic", "series"),
    (BOX.format(law="linear", rule="equal_same", extra="", side="", friction=LINEAR_HISTORY), "0110100110",
     "linear", "equal_same"),
])
def test_the_data_file_is_the_scene(tmp_path, capsys, text, genome, law, rule):
    """One atom per disk (a vacancy none, the ids the particle numbers without it), at the
    solved state (frictionless) or the relaxation's start (friction), its diameter 2R and the
    density that gives mass 1; the box the walls; a type per distinct k (harmonic: per (k, R)),
    each atom's type's k (and radius) its disk's; every pair_coeff of the deck the law's constant
    computed here from the disks of its two types, every wall fix's the disk's own."""
    from granforce.dem.composed.static import static_state

    path = _config(tmp_path, text)
    _export(path, genome, capsys)
    cfg, scene = _scene(path)
    k = _k(scene, genome)
    comments, counts, box, atoms = _data(tmp_path / "s.data")
    active = np.flatnonzero(scene.active)
    assert counts["atoms"] == active.size == atoms.shape[0]
    np.testing.assert_array_equal(atoms[:, 0], np.arange(1, active.size + 1))
    np.testing.assert_array_equal(atoms[:, 2], 2 * scene.radius[active])
    np.testing.assert_allclose(atoms[:, 3] * 4 / 3 * np.pi * scene.radius[active] ** 3, 1.0, rtol=1e-15)
    if cfg.scene.friction is None:
        state = static_state(scene, k)
        q, top = state.q, (state.q[2 * scene.n] if scene.free_top else scene.height)
    else:
        q, top = scene.q0, (scene.top_start if scene.free_top else scene.height)
    x = q[2 * active] % scene.width if scene.periodic else q[2 * active]
    np.testing.assert_array_equal(atoms[:, 4], x)
    np.testing.assert_array_equal(atoms[:, 5], q[2 * active + 1])
    assert box == {"xlo": (0.0, scene.width), "ylo": (0.0, top), "zlo": (-0.5, 0.5)}
    # the types
    kinds = {(k[i], scene.radius[i] if law == "harmonic" else 0.0) for i in active}
    assert counts["atom"] == len(kinds)
    of_type = {}
    for line in comments:
        if line.startswith("atom type "):
            t = int(line.split()[2].rstrip(":"))
            of_type[t] = (float(line.split("k ")[1].split()[0]),
                          float(line.split("radius ")[1].split(",")[0]) if law == "harmonic" else 0.0)
    assert sorted(of_type.values()) == sorted(kinds) and len(of_type) == len(kinds)
    types = atoms[:, 1].astype(int)
    for a, i in enumerate(active):
        assert of_type[types[a]] == (k[i], scene.radius[i] if law == "harmonic" else 0.0)
    # the deck's pair_coeff and wall constants, from the disks of each type
    deck = (tmp_path / "s.data.in").read_text().splitlines()
    pairs = {}
    for line in deck:
        if line.startswith("pair_coeff ") and "*" not in line:
            w = line.split()
            pairs[(int(w[1]), int(w[2]))] = float(w[4])
            assert w[3] == "hooke"
    assert len(pairs) == len(kinds) * (len(kinds) + 1) // 2
    for a in range(active.size):
        for b in range(active.size):
            i, j = active[a], active[b]
            ta, tb = sorted((types[a], types[b]))
            want = _law_constant(law, rule, k[i], k[j], scene.radius[i], scene.radius[j])
            assert abs(pairs[(ta, tb)] - want) <= 1e-15 * want, (i, j)
    for line in deck:
        if line.startswith("fix floor"):
            t = int(line.split()[1].removeprefix("floor"))
            kt, rt = of_type[t]
            want = kt / rt ** 2 if law == "harmonic" else kt
            assert float(line.split()[6]) == pytest.approx(want, rel=1e-15)
    if cfg.scene.friction is not None:
        assert all("linear_history" in line for line in deck if line.startswith("pair_coeff "))
        assert any(line.startswith("fix stop all halt 1 ") for line in deck)
    else:
        assert deck[-1] == "run 0"


@needs
def test_lammps_reads_the_data_file_as_written(tmp_path, capsys, monkeypatch):
    """LAMMPS itself: the atoms, radii, unit masses, types and box that the data file states."""
    path = _config(tmp_path, PERIODIC.format(law="harmonic", top="fixed", box=", compression: 0.02", load="",
                                             friction=""))
    _export(path, "01101001101", capsys)
    _, _, box, atoms = _data(tmp_path / "s.data")
    lmp = _lammps(tmp_path, monkeypatch)
    n = atoms.shape[0]
    assert lmp.get_natoms() == n
    ids = np.asarray(lmp.numpy.extract_atom("id"))[:n]
    order = np.argsort(ids)
    np.testing.assert_array_equal(np.asarray(lmp.numpy.extract_atom("radius"))[:n][order], atoms[:, 2] / 2)
    np.testing.assert_allclose(np.asarray(lmp.numpy.extract_atom("rmass"))[:n][order], 1.0, rtol=1e-14)
    np.testing.assert_array_equal(np.asarray(lmp.numpy.extract_atom("type"))[:n][order], atoms[:, 1])
    np.testing.assert_array_equal(np.asarray(lmp.numpy.extract_atom("x"))[:n][order][:, :2], atoms[:, 4:6])
    lo, hi = lmp.extract_box()[:2]
    assert (lo[0], hi[0], lo[1], hi[1]) == (*box["xlo"], *box["ylo"])
    assert list(lmp.extract_box()[5][:2]) == [1, 0]   # periodic x, walls in y
    lmp.close()


# ---- refusals ---------------------------------------------------------------------------------

def _refused(tmp_path, capsys, args) -> str:
    capsys.readouterr()
    code = run_cli(args)
    err = capsys.readouterr().err
    assert code == 2 and len(err.strip().splitlines()) == 1 and "Traceback" not in err, err
    left = sorted(p.name for p in tmp_path.iterdir() if p.suffix in (".data", ".in", ".vtp") or "partial" in p.name)
    assert left == [], left
    return err


def test_friction_with_lammps_and_vtk_writes_the_start_and_the_end(tmp_path, capsys):
    """Both outputs of one relaxation: the deck its start (the data file's atoms at the scene's
    start), the VTK file its end (tests/test_scene_files.py checks that state's balance)."""
    import xml.etree.ElementTree as ET

    path = _config(tmp_path, BOX.format(law="linear", rule="series", extra="", side="", friction=LINEAR_HISTORY))
    capsys.readouterr()
    assert run_cli(["export", str(path), "--genome", "0110100110", "--lammps", str(tmp_path / "s.data"),
                    "--vtk", str(tmp_path / "s.vtp"), "--json"]) == 0
    done = json.loads(capsys.readouterr().out)
    assert done["vtk"] and done["lammps"] and (tmp_path / "s.data.in").exists()
    names = {a.get("Name") for a in ET.parse(tmp_path / "s.vtp").getroot().iter("DataArray")}
    assert {"force", "tangential", "wall"} <= names


def test_a_relaxation_that_does_not_converge_writes_nothing(tmp_path, capsys):
    text = BOX.format(law="linear", rule="series", extra="", side="", friction=LINEAR_HISTORY) + \
        "solver: {max_steps: 10}\n"
    path = _config(tmp_path, text)
    err = _refused(tmp_path, capsys, ["export", str(path), "--genome", "0110100110", "--lammps",
                                      str(tmp_path / "s.data")])
    assert "did not converge" in err and "nothing was written" in err


def test_a_static_gate_config_is_refused(tmp_path, capsys):
    err = _refused(tmp_path, capsys, ["export", str(ROOT / "configs" / "welch_size.yaml"), "--genome", "0" * 10,
                                      "--lammps", str(tmp_path / "s.data")])
    assert "static gate config" in err


def test_a_relaxation_nudged_off_a_saddle_is_refused():
    """granforce nudges a mirror-symmetric frictional state off a saddle by a seeded random push;
    the deck's plain LAMMPS run makes no such push, so the export says so rather than write it."""
    from granforce.io.lammps_composed import refuse_buckled

    run = SimpleNamespace(stages=(SimpleNamespace(buckled=False), SimpleNamespace(buckled=True)))
    with pytest.raises(UserError, match="saddle.*nothing was written"):
        refuse_buckled(run, "c.yaml", "0110")
    refuse_buckled(SimpleNamespace(stages=(SimpleNamespace(buckled=False),)), "c.yaml", "0110")


@needs
def test_a_point_load_is_a_fix_addforce_that_balances(tmp_path, monkeypatch):
    """A composed scene's point load (the library's; configs give composed scenes none) is the
    deck's `fix addforce` on its atom: after `run 0` every disk's force balances (1e-12 of F_i),
    and without the fix the pressed disk's is minus the press."""
    from dataclasses import replace

    from granforce.dem.composed.friction import md_step
    from granforce.dem.composed.static import static_state
    from granforce.io.export import write_pair
    from granforce.io.lammps_composed import composed_data, composed_input

    path = _config(tmp_path, BOX.format(law="harmonic", rule="series", extra="", side="", friction=""))
    _, scene = _scene(path)
    points = np.zeros((scene.n, 2))
    points[4] = (0.001, -0.002)
    scene = replace(scene, points=points)
    k = _k(scene, "0110100110")
    state = static_state(scene, k)
    assert state.converged
    write_pair(tmp_path / "s.data", composed_data(scene, k, state.q, scene.height, "t", "s.data.in"),
               composed_input(scene, k, scene.height, "s.data", "t", md_step(scene, k)))
    deck = (tmp_path / "s.data.in").read_text()
    assert "group point5 id 5\nfix load5 point5 addforce 0.001 -0.002 0.0\n" in deck
    lmp = _lammps(tmp_path, monkeypatch)
    _, _, f = _atoms(lmp, scene.n)
    assert np.abs(f).max() < 1e-12 * scene.f_in
    lmp.command("unfix load5")
    lmp.command("run 0")
    _, _, f = _atoms(lmp, scene.n)
    np.testing.assert_allclose(f[4], -points[4], rtol=0, atol=1e-12 * scene.f_in)
    lmp.close()
