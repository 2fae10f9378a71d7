"""Load cases and load sweeps on frictionless composed scenes (docs/scenes.md): simulate, evolve,
random-search, enumerate and sensitivity see every case; simulate sweeps every load under a free
top. Each test checks numbers from outside the code under test:

- a case's floor forces are the composed static solver's state of a ComposedScene built here with
  the case's top load and point loads (1e-12), and scipy's energy minimum of the same scene
  (tests/energy_reference.py, 1e-9);
- under a free top each case's floor forces, measured here from the positions by the law, carry
  the top load and the presses (the side walls are frictionless and flat: they push along x only);
- a sweep's states are independent solves at each load, and each load's state from the one
  before equals the state from the start where the state is unique;
- a column of disks between the side walls under the linear law: every overlap and position is
  the statics' (each contact carries the load above it), so twice the loads give twice the forces;
- a mirror case of a mirror pattern is its mirror image; an evolve over two cases has the best of
  its patterns solved one by one here; the refusals are one line and exit code 2.
"""
from __future__ import annotations

import json
from dataclasses import replace

import h5py
import numpy as np
import pytest

from granforce.config.composed import composed_scene_from_config
from granforce.config.load import parse_config
from granforce.dem.composed.static import static_state
from granforce.dem.geometry.boundary import BOTTOM
from granforce.genome import mirror_genome, parse_genome
from tests.conftest import run_cli
from tests.energy_reference import minimise, wall_force

LOAD = """\
scene:
  rows: [3, 2, 3]
  contact: harmonic
  boundary: {x: walls, top: load}
  load: 0.02
"""
BOX = """\
scene:
  rows: [3, 2, 3]
  contact: linear
  boundary: {x: walls, top: fixed, compression: 0.02}
"""
# a mirror pair of presses on the top row (particles 6 and 8), and a case of its own top load
CASES = {"left": (None, {6: (0.0, -0.01)}), "right": (None, {8: (0.0, -0.01)}),
         "heavy": (0.035, {7: (0.004, -0.006), 4: (-0.002, 0.0)})}
OBJECTIVES = """\
objectives:
  - {name: FL, kind: force, particles: [1], case: left}
  - {name: FR, kind: force, particles: [3], case: right}
afpo: {population: 8, generations: 4, seed: 3}
"""


def _cases_yaml(cases: dict, box: bool) -> str:
    lines = ["load_cases:"]
    for name, (top, points) in cases.items():
        if box:
            top = None
        pts = ", ".join(f"{p}: [{fx!r}, {fy!r}]" for p, (fx, fy) in points.items())
        lines.append(f"  - {{name: {name}{'' if top is None else f', top: {top!r}'}, points: {{{pts}}}}}")
    return "\n".join(lines) + "\n"


def _write(tmp_path, text: str, name="c.yaml") -> str:
    path = tmp_path / name
    path.write_text(text)
    return str(path)


def _cli(capsys, *args):
    capsys.readouterr()
    code = run_cli(list(args))
    out = capsys.readouterr()
    return code, out.out, out.err


def _hand_scene(base_text: str, top, points: dict):
    """The config's scene without load cases (its geometry, walls and law), given the case's top
    load and point loads here."""
    base = composed_scene_from_config(parse_config(base_text))
    p = np.zeros((base.n, 2))
    for particle, f in points.items():
        p[particle - 1] = f
    if base.free_top:
        return replace(base, load=float(base.load if top is None else top), points=p)
    return replace(base, points=p)


def _floor(scene, state_q, k) -> np.ndarray:
    """Each disk's floor force from the positions, by the law (tests/energy_reference.py)."""
    return wall_force(state_q, scene.radius, k, scene.laws.normal, "bottom")


@pytest.mark.parametrize("box", [False, True], ids=["load", "box"])
def test_case_forces_are_the_solver_state_of_the_hand_built_scene(tmp_path, capsys, box):
    base = BOX if box else LOAD
    cases = {k: v for k, v in CASES.items() if not box or k != "heavy"}
    path = _write(tmp_path, base + _cases_yaml(cases, box) + OBJECTIVES)
    bits = "01101001"
    code, out, err = _cli(capsys, "simulate", path, "--genome", bits, "--json")
    assert code == 0, err
    payload = json.loads(out)
    assert payload["units"] == ("k_soft D" if box else "F_i")
    row = payload["results"][0]
    assert list(row["cases"]) == list(cases)
    g = parse_genome(bits, 8)
    for name, (top, points) in cases.items():
        scene = _hand_scene(base, top, points)
        k = scene.stiffness(g)
        state = static_state(scene, k)
        # F_i of the case from the config's numbers: its top load less the points' fy
        f_in = 1.0 if box else (0.02 if top is None else top) - sum(fy for _, fy in points.values())
        mine = state.wall_forces(BOTTOM)[scene.bottom] / f_in
        got = np.array(row["cases"][name]["forces"])
        assert np.max(np.abs(got - mine)) < 1e-12, name
        assert row["cases"][name]["status"] == "converged"
        if not box:
            assert payload["cases"][name]["f_in"] == pytest.approx(f_in, rel=1e-15)
        # scipy's minimum of the same energy, from the same start
        q, grad = minimise(scene.q0, radius=scene.radius, k=k, law=scene.laws.normal, rule=scene.laws.pair_rule,
                           periodic=scene.periodic, width=scene.width, height=scene.height,
                           load=scene.load if scene.free_top else 0.0, points=scene.points)
        assert grad < 1e-11
        assert np.max(np.abs(_floor(scene, q, k)[scene.bottom] / f_in - got)) < 1e-9, name
    # the objectives read their own case
    assert row["objectives"]["FL"] == pytest.approx(row["cases"]["left"]["forces"][0], rel=1e-15)
    assert row["objectives"]["FR"] == pytest.approx(row["cases"]["right"]["forces"][2], rel=1e-15)


def test_each_case_under_a_free_top_carries_its_top_load_and_presses(tmp_path, capsys):
    path = _write(tmp_path, LOAD + _cases_yaml(CASES, False))
    for bits in ("00000000", "10110100"):
        code, out, err = _cli(capsys, "simulate", path, "--genome", bits, "--json")
        assert code == 0, err
        row = json.loads(out)["results"][0]
        g = parse_genome(bits, 8)
        for name, (top, points) in CASES.items():
            scene = _hand_scene(LOAD, top, points)
            k = scene.stiffness(g)
            state = static_state(scene, k)
            down = (0.02 if top is None else top) - sum(fy for _, fy in points.values())
            floor = _floor(scene, state.q, k).sum()    # every disk's, from the positions
            # frictionless flat side walls push along x: their vertical parts are zero
            assert abs(floor - down) < 1e-9 * down, name
            assert abs(sum(row["cases"][name]["forces"]) * down - down) < 1e-9 * down, name


def test_a_mirror_case_of_the_mirror_pattern_is_the_mirror_image(tmp_path, capsys):
    for base, box in ((LOAD, False), (BOX, True)):
        cases = {k: v for k, v in CASES.items() if k != "heavy"}
        path = _write(tmp_path, base + _cases_yaml(cases, box))
        bits = "11010010"
        mirrored = mirror_genome(bits, (3, 2, 3))
        assert mirrored != bits
        rows = []
        for g in (bits, mirrored):
            code, out, err = _cli(capsys, "simulate", path, "--genome", g, "--json")
            assert code == 0, err
            rows.append(json.loads(out)["results"][0]["cases"])
        left, right = np.array(rows[0]["left"]["forces"]), np.array(rows[1]["right"]["forces"])
        assert np.max(np.abs(left - right[::-1])) < 1e-12


SWEEP = """\
scene:
  rows: [3, 2, 3]
  contact: harmonic
  boundary: {x: walls, top: load}
  load: {start: 0.01, stop: 0.04, count: 4}
objectives:
  - {name: F2, kind: force, particles: [2]}
"""


def test_a_sweep_is_every_load_solved(tmp_path, capsys):
    from granforce.pipeline.composed.cases import CONTINUATION, FRESH, composed_sweep

    path = _write(tmp_path, SWEEP)
    bits = "01011010"
    code, out, err = _cli(capsys, "simulate", path, "--genome", bits, "--json")
    assert code == 0, err
    sweep = json.loads(out)
    loads = [0.01, 0.02, 0.03, 0.04]
    assert sweep["loads"] == pytest.approx(loads, rel=1e-12) and sweep["n_converged"] == 4
    assert "state before" in sweep["path"]
    base = composed_scene_from_config(parse_config(LOAD))
    g = parse_genome(bits, 8)
    k = base.stiffness(g)
    for s, load in enumerate(loads):
        scene = replace(base, load=load)       # the scene at this load, from its start
        fresh = static_state(scene, k).wall_forces(BOTTOM)[scene.bottom] / load
        assert np.max(np.abs(np.array(sweep["forces"][s]) - fresh)) < 1e-9, s
        assert sweep["objectives"]["F2"][s] == pytest.approx(sweep["forces"][s][1], rel=1e-15)
        assert sweep["residual"][s] < 1e-11 and sweep["status"][s] == "converged"
    # the forces change with the load (a sweep solved at its first load alone would not)
    assert abs(sweep["forces"][3][1] - sweep["forces"][0][1]) > 1e-3
    # the continuation and the fresh path end in the same states where the state is unique
    options = {}
    a = composed_sweep(base, g, loads, options, CONTINUATION)
    b = composed_sweep(base, g, loads, options, FRESH)
    assert a.converged.all() and b.converged.all()
    assert np.max(np.abs(a.forces - b.forces)) < 1e-9
    assert np.max(np.abs(a.q - b.q)) < 1e-9


COLUMN = """\
# width 0.98
x,y,radius
0.49,0.5,0.5
0.49,1.5,0.5
0.49,2.5,0.5
"""


def test_a_column_under_the_linear_law_is_the_statics(tmp_path, capsys):
    """Three disks stacked between side walls 0.98 D apart (each squeezed 0.01 D by each wall),
    the linear law F = k d: each vertical contact carries the top load and the presses above it,
    so every overlap is that force over its stiffness (k_i at a wall, k_i k_j / (k_i + k_j) between
    disks) and every position follows; twice the loads give exactly twice the forces."""
    (tmp_path / "column.csv").write_text(COLUMN)
    bits = "101"
    k = np.where(parse_genome(bits, 3) == 1, 3.0, 1.0)
    results = {}
    for factor in (1.0, 2.0):
        top, press = 0.01 * factor, 0.004 * factor
        text = (f"scene:\n  disks: column.csv\n  contact: linear\n  load: {top!r}\n"
                f"load_cases:\n  - {{name: pressed, points: {{2: [0.0, {-press!r}]}}}}\n"
                "  - {name: plain}\n")
        path = _write(tmp_path, text, f"column{factor}.yaml")
        code, out, err = _cli(capsys, "simulate", path, "--genome", bits, "--json")
        assert code == 0, err
        payload = json.loads(out)
        results[factor] = payload
        for name, above in (("pressed", (top + press, top + press, top)), ("plain", (top, top, top))):
            f_in = top + (press if name == "pressed" else 0.0)
            floor = payload["results"][0]["cases"][name]["forces"]
            assert floor == pytest.approx([(top + (press if name == "pressed" else 0.0)) / f_in], abs=1e-12)
            # the positions: the floor contact carries everything, then each pair the load above it
            scene = _hand_scene(text.replace("column.csv", str(tmp_path / "column.csv")), None,
                                {2: (0.0, -press)} if name == "pressed" else {})
            q = static_state(scene, k).q
            y0 = 0.5 - above[0] / k[0]
            y1 = y0 + 1.0 - above[1] / (k[0] * k[1] / (k[0] + k[1]))
            y2 = y1 + 1.0 - above[2] / (k[1] * k[2] / (k[1] + k[2]))
            wall = y2 + 0.5 - top / k[2]
            assert np.max(np.abs(q[1::2][:3] - [y0, y1, y2])) < 1e-12
            assert abs(q[6] - wall) < 1e-12
            assert np.max(np.abs(q[0:6:2] - 0.49)) < 1e-12
    # forces in the law's units (over F_i times F_i): twice the loads, twice the forces
    for name in ("pressed", "plain"):
        one = np.array(results[1.0]["results"][0]["cases"][name]["forces"]) * results[1.0]["cases"][name]["f_in"]
        two = np.array(results[2.0]["results"][0]["cases"][name]["forces"]) * results[2.0]["cases"][name]["f_in"]
        assert np.max(np.abs(two - 2.0 * one)) < 1e-14


def test_an_evolve_over_two_cases_is_the_best_of_its_patterns(tmp_path, capsys):
    cases = {k: v for k, v in CASES.items() if k != "right"}
    text = LOAD + _cases_yaml(cases, False) + """\
objectives:
  - {name: FH, kind: force, particles: [1, 3], case: heavy}
  - {name: FL, kind: force, particles: [2], case: left}
afpo: {population: 8, generations: 4, seed: 5}
"""
    path = _write(tmp_path, text)
    run = tmp_path / "run.h5"
    code, out, err = _cli(capsys, "evolve", path, "--out", str(run), "--json")
    assert code == 0, err
    best = json.loads(out)["best"]
    with h5py.File(run, "r") as h5:
        genomes = h5["archive/genomes"][:]
        stored = h5["archive/objectives"][:]
        final = h5["population/genomes"][-1]    # the final population, where evolve's best is chosen
    assert len(genomes) > 8
    scenes = {name: _hand_scene(LOAD, top, points) for name, (top, points) in cases.items()}
    f_in = {"left": 0.03, "heavy": 0.041}

    def value(g, name, particles):
        sc = scenes[name]
        state = static_state(sc, sc.stiffness(g))
        assert state.converged
        f = state.wall_forces(BOTTOM)[sc.bottom] / f_in[name]
        return float(np.prod(f[list(particles)]) ** (1.0 / len(particles)))

    mine = np.array([[value(g, "heavy", (0, 2)), value(g, "left", (1,))] for g in genomes])
    assert np.max(np.abs(mine - stored)) < 1e-12     # every pattern it valued, valued here
    own = [value(g, "heavy", (0, 2)) for g in final]
    assert best["objectives"]["FH"] == pytest.approx(max(own), abs=1e-12)
    assert best["genome"] == "".join(map(str, final[int(np.argmax(own))]))
    g = parse_genome(best["genome"], 8)
    assert best["objectives"]["FL"] == pytest.approx(value(g, "left", (1,)), abs=1e-12)


def test_random_search_enumerate_and_sensitivity_read_the_objective_case(tmp_path, capsys):
    path = _write(tmp_path, LOAD + _cases_yaml(CASES, False) + OBJECTIVES)
    code, out, err = _cli(capsys, "random-search", path, "--n", "4", "--seed", "2", "--json")
    assert code == 0, err
    best = json.loads(out)["best"]
    scene = _hand_scene(LOAD, None, CASES["left"][1])
    g = parse_genome(best["genome"], 8)
    f = static_state(scene, scene.stiffness(g)).wall_forces(BOTTOM)[scene.bottom] / 0.03
    assert best["objectives"]["FL"] == pytest.approx(f[0], abs=1e-12)
    # sensitivity differentiates the objective's case: dO/dk_p against central differences
    bits = "01101001"
    code, out, err = _cli(capsys, "sensitivity", path, "--genome", bits, "--objective", "FR", "--json")
    assert code == 0, err
    sens = json.loads(out)
    assert sens["case"] == "right"
    right = _hand_scene(LOAD, None, CASES["right"][1])
    k = right.stiffness(parse_genome(bits, 8)).astype(float)
    h = 1e-5
    for p in (0, 4, 7):
        values = []
        for sign in (1.0, -1.0):
            kk = k.copy()
            kk[p] += sign * h
            values.append(static_state(right, kk).wall_forces(BOTTOM)[right.bottom][2] / 0.03)
        assert sens["dk"][p] == pytest.approx((values[0] - values[1]) / (2 * h), rel=1e-6, abs=1e-9)


@pytest.mark.parametrize("text, args, says", [
    (BOX + "load_cases:\n  - {name: a, top: 0.02}\n", ["simulate", "--genome", "01011010"], "the box holds the top"),
    (BOX.replace("compression: 0.02}", "compression: 0.02}\n  friction: {mu: 0.3, tangential: linear_history}")
     + "load_cases:\n  - {name: a, points: {6: [0.0, -0.01]}}\n", ["simulate", "--genome", "01011010"],
     "relaxes once, as the box is closed"),
    (SWEEP + "load_cases:\n  - {name: a, top: 0.02}\n", ["simulate", "--genome", "01011010"],
     "cannot be combined with load_cases"),
    (SWEEP, ["evolve"], "evolve solves at one load, but scene.load is a sweep"),
    (SWEEP, ["random-search", "--n", "3"], "random-search solves at one load, but scene.load is a sweep"),
    (SWEEP, ["enumerate"], "enumerate solves at one load, but scene.load is a sweep"),
    (SWEEP, ["sensitivity", "--genome", "01011010"], "scene.load is a sweep"),
    (SWEEP, ["simulate", "--genomes", "GENOMES"], "takes a single --genome"),
    (LOAD + _cases_yaml(CASES, False) + "switch: {weights: [0.0, 1.0]}\n", ["switch", "--from", "11111111",
                                                                          "--to", "01011010"],
     "key 'load_cases': switch does not use it (its plan is solved under scene.load)"),
    (LOAD + _cases_yaml(CASES, False), ["export", "--genome", "01011010", "--vtk", "OUT.vtp", "--case", "nine"],
     "--case nine: "),
])
def test_refusals_are_one_line(tmp_path, capsys, text, args, says):
    path = _write(tmp_path, text)
    (tmp_path / "g.txt").write_text("01011010\n00000000\n")
    args = [a.replace("GENOMES", str(tmp_path / "g.txt")).replace("OUT.vtp", str(tmp_path / "o.vtp")) for a in args]
    code, out, err = _cli(capsys, args[0], path, *args[1:])
    assert code == 2
    assert says in err and len(err.strip().splitlines()) == 1, err


@pytest.mark.parametrize("box", [False, True], ids=["load", "box"])
def test_export_and_thermal_read_a_case_as_the_hand_built_scene(tmp_path, capsys, box):
    """export --case of a frictionless composed scene with load cases writes that case's state:
    its floor forces are the composed static solver's on the scene built here with the case's
    top load and presses (1e-12), under a free top over that case's F_i; its LAMMPS input
    presses the case's particles with the case's forces. Without --case it is the first case's.
    thermal holds the first case's state: the heat model's holding power on the hand-built
    scene's solved state."""
    from granforce.config import thermal_params
    from granforce.design.heat import network_of
    from granforce.thermal.steady import hold

    base = BOX if box else LOAD
    path = _write(tmp_path, base + _cases_yaml(CASES, box))
    bits = "01011010"
    g = parse_genome(bits, 8)
    vtp, deck = tmp_path / "h.vtp", tmp_path / "h.data"
    code, out, err = _cli(capsys, "export", path, "--genome", bits, "--vtk", str(vtp), "--lammps", str(deck),
                          "--case", "heavy", "--json")
    assert code == 0, err
    got = json.loads(out)
    top, points = CASES["heavy"]
    heavy = _hand_scene(base, None if box else top, points)
    state = static_state(heavy, heavy.stiffness(g))
    unit = heavy.f_in if heavy.free_top else 1.0
    assert got["case"] == "heavy" and got["units"] == ("k_soft D" if box else "F_i")
    np.testing.assert_allclose(got["forces"], state.wall_forces(BOTTOM)[heavy.bottom] / unit, rtol=0, atol=1e-12)
    if not box:   # frictionless side walls push along x: the floor carries the top load and the presses' y
        assert heavy.f_in == pytest.approx(0.035 + 0.006, abs=1e-15)
        assert sum(got["forces"]) == pytest.approx(1.0, abs=1e-9)
    deck_in = (tmp_path / "h.data.in").read_text()
    for particle, (fx, fy) in points.items():
        assert f"fix load{particle} point{particle} addforce " in deck_in
    assert deck_in.count("addforce") == len(points)
    assert vtp.stat().st_size > 0 and "<VTKFile" in vtp.read_text()[:200]
    code, out, err = _cli(capsys, "export", path, "--genome", bits, "--vtk", str(tmp_path / "l.vtp"), "--json")
    assert code == 0, err
    first = json.loads(out)
    left = _hand_scene(base, None, CASES["left"][1])
    left_state = static_state(left, left.stiffness(g))
    assert first["case"] == "left"
    np.testing.assert_allclose(first["forces"], left_state.wall_forces(BOTTOM)[left.bottom] /
                               (left.f_in if left.free_top else 1.0), rtol=0, atol=1e-12)
    code, out, err = _cli(capsys, "thermal", path, "--genome", bits, "--json")
    assert code == 0, err
    held = json.loads(out)
    params = thermal_params(parse_config(base))
    expected = hold(network_of(params, left, g, left_state.q), params, g == 0)
    assert held["case"] == "left" and held["holdable"] == expected.holdable
    if expected.holdable:
        assert held["power_W"] == pytest.approx(float(expected.power_W), rel=1e-9)
    assert held["heaters_W"] == pytest.approx(expected.heaters_W.tolist(), rel=1e-9, abs=1e-12)
