"""granforce thermal and granforce switch (the plan) on composed scenes (docs/scenes.md): another
law, a fixed top, a periodic x. Every number is checked against something the commands do not
compute themselves: the composed static solver's state solved here, the overlaps of its
positions measured here in numpy, the paper scene's own heat network, the load balance, the
published holding power of C*, and mirror symmetry."""
from __future__ import annotations

import json
import math

import numpy as np
import pytest
import yaml

from tests.conftest import run_cli
# the lattice (rows 3, 2, 3) as a file of width 3: periodic, each row of 3 touches itself across it
from tests.test_composability import _disk_file

ROWS = (3, 2, 3)
N = sum(ROWS)
MIRROR = [2, 1, 0, 4, 3, 7, 6, 5]   # particle p of rows (3, 2, 3) seen in a mirror at x = width / 2
A, B = "11111111", "01101011"       # a start and an asymmetric target


def _config(folder, name, *, law="harmonic", x="walls", top="fixed", disks=False, friction=False,
            objectives=True) -> str:
    scene: dict = {"contact": law, "boundary": {"x": x, "top": top}}
    if disks:
        scene["disks"] = _disk_file(folder)
    else:
        scene["rows"] = list(ROWS)
    if top == "fixed":
        scene["boundary"]["compression"] = 0.02
    if friction:
        scene["friction"] = {"mu": 0.3, "tangential": "linear_history"}
    cfg: dict = {"scene": scene, "afpo": {"population": 4, "generations": 2, "seed": 1},
                 "switch": {"weights": [0.0, 1.0]}}
    if objectives:
        cfg["objectives"] = [{"name": "F", "kind": "force", "particles": [2]},
                             {"name": "flips", "kind": "flips", "start": A}]
    path = folder / f"{name}.yaml"
    path.write_text(yaml.safe_dump(cfg, sort_keys=False))
    return str(path)


def _json(capsys, args) -> dict:
    capsys.readouterr()
    rc = run_cli(args + ["--json"])
    out, err = capsys.readouterr()
    assert rc == 0, err
    return json.loads(out)


def _refused(capsys, args) -> str:
    capsys.readouterr()
    rc = run_cli(args)
    err = capsys.readouterr().err.strip()
    assert rc == 2 and len(err.splitlines()) == 1 and "Traceback" not in err, (rc, err)
    return err


def _scene(path):
    from granforce.config import load_config
    from granforce.config.composed import composed_scene_from_config

    return composed_scene_from_config(load_config(path)[0])


def _state(scene, bits: str):
    from granforce.dem.composed.static import static_state

    g = np.array([int(c) for c in bits], np.uint8)
    state = static_state(scene, scene.stiffness(g))
    assert state.converged
    return state


def _floor(scene, state) -> np.ndarray:
    from granforce.dem.geometry.boundary import BOTTOM

    return state.wall_forces(BOTTOM)[scene.bottom]


# ---- switch: the plan's forces are the composed solver's states --------------------------------

@pytest.mark.parametrize("law, unit", [("harmonic", "k_soft D"), ("linear", "k_soft D"), ("hertz", "k_soft D^2")])
def test_switch_in_a_box_reports_the_composed_states_in_the_laws_units(tmp_path, capsys, law, unit):
    cfg = _config(tmp_path, "box", law=law)
    p = _json(capsys, ["switch", cfg, "--from", A, "--to", B])
    scene = _scene(cfg)
    assert scene.f_in is None and p["units"] == unit
    assert p["scene"] == f"8 disks, {law} contacts (series), side walls, a fixed top wall"
    for key, bits in (("forces_before", A), ("forces_after", B)):
        # in a box there is no F_i: the floor forces themselves, k_soft D
        np.testing.assert_allclose(p[key], _floor(scene, _state(scene, bits)), rtol=1e-12, atol=1e-15)
    assert p["value_before"] == p["forces_before"][1] and p["value_after"] == p["forces_after"][1]
    assert p["heat"] == [1, 4, 6] and p["cool"] == [] and p["thermal_feasible"]


def test_switch_in_place_in_a_box_ends_on_the_targets_own_state(tmp_path, capsys):
    """The plan's switch in place in a harmonic box: B has one stable state here, so the end of
    the 50 linear steps is B solved on its own (the composed static solver, 1e-9 of its largest
    floor force), reported in the law's units as the plan's forces are."""
    cfg = _config(tmp_path, "box")
    p = _json(capsys, ["switch", cfg, "--from", A, "--to", B, "--in-place"])
    scene = _scene(cfg)
    fresh = _floor(scene, _state(scene, B))
    m = p["in_place"]
    assert m["same_state"] and m["max_difference"] < 1e-9 * fresh.max()
    np.testing.assert_allclose(m["forces_end"], fresh, rtol=0, atol=1e-9 * fresh.max())
    np.testing.assert_allclose(m["path"][0]["forces"], _floor(scene, _state(scene, A)), rtol=0,
                               atol=1e-9 * fresh.max())


def test_switch_under_a_load_is_over_f_i_and_balances_the_load(tmp_path, capsys):
    cfg = _config(tmp_path, "linear_load", law="linear", top="load")
    p = _json(capsys, ["switch", cfg, "--from", A, "--to", B])
    scene = _scene(cfg)
    assert p["units"] == "F_i" and scene.f_in == 0.01   # the paper's load, the config's default
    for key, bits in (("forces_before", A), ("forces_after", B)):
        np.testing.assert_allclose(p[key], _floor(scene, _state(scene, bits)) / 0.01, rtol=1e-12)
        # frictionless side walls push sideways only: the floor carries the whole top load
        assert abs(sum(p[key]) - 1.0) < 1e-9


def _write_run(path, genomes, start, values):
    """A run file's fronts in the layout of `granforce evolve` (docs/afpo.md), written with h5py."""
    import h5py

    g = np.array([[int(c) for c in x] for x in genomes], np.uint8)
    s = np.array([int(c) for c in start], np.uint8)
    with h5py.File(path, "w") as h5:
        h5.attrs["seed"] = 7
        for name in ("front_archive", "front_final"):
            grp = h5.create_group(name)
            grp["genomes"] = g
            grp["flips"] = np.count_nonzero(g != s, axis=1).astype(np.int64)
            grp["value"] = np.asarray(values, float)
            grp.attrs.update({"force_objective": "F", "flips_objective": "flips", "start": start})
    return str(path)


def test_switch_searches_a_composed_front_and_reuses_a_run(tmp_path, capsys):
    cfg = _config(tmp_path, "box")
    scene = _scene(cfg)
    p = _json(capsys, ["switch", cfg])
    # W = [0, 1]: the largest force the search found; the plan's value is its solved state's
    assert p["weights"] == [0.0, 1.0] and p["candidates"] >= 2 and p["units"] == "k_soft D"
    assert abs(p["value_after"] - _floor(scene, _state(scene, p["to"]))[1]) < 1e-12
    # a front of the composed scene's values, solved here: TOPSIS at W = [0, 1] picks its largest
    front = [A, "01111111", "01101111", B]
    values = [_floor(scene, _state(scene, g))[1] for g in front]
    q = _json(capsys, ["switch", cfg, "--run", _write_run(tmp_path / "run.h5", front, A, values)])
    assert q["to"] == front[int(np.argmax(values))] and q["value_after"] == pytest.approx(max(values), abs=1e-12)
    # a front whose values another scene gave is refused, not planned
    wrong = _write_run(tmp_path / "wrong.h5", front, A, [v * 1.01 for v in values])
    assert "another scene" in _refused(capsys, ["switch", cfg, "--run", wrong])


def test_switch_of_a_mirror_pattern_is_the_mirror_plan(tmp_path, capsys):
    cfg = _config(tmp_path, "box")
    mirror = "".join(B[MIRROR[p]] for p in range(N))
    p = _json(capsys, ["switch", cfg, "--from", A, "--to", B])
    m = _json(capsys, ["switch", cfg, "--from", A, "--to", mirror])
    np.testing.assert_allclose(m["forces_after"], p["forces_after"][::-1], rtol=1e-9)
    assert sorted(m["heat"]) == sorted(MIRROR[h - 1] + 1 for h in p["heat"])
    for key in ("holding_W_after", "energy_J", "duration_s"):
        assert m[key] == pytest.approx(p[key], rel=1e-9)


# ---- thermal: the heat model's contacts are the composed state's --------------------------------

def _measured_network(scene, state, params):
    """(pairs -> conductance, particle -> wall loss) from the state's positions, measured here:
    each overlap from the centres (the nearest image across a periodic x) and the walls."""
    n = scene.n
    x, y = state.q[0:2 * n:2], state.q[1:2 * n:2]
    r = scene.radius
    mm = params.diameter_mm
    pairs = {}
    for i in range(n):
        for j in range(i + 1, n):
            dx = x[j] - x[i]
            if scene.periodic:
                dx -= scene.width * round(dx / scene.width)
            d = r[i] + r[j] - math.hypot(dx, y[j] - y[i])
            if d > 0:
                a = math.sqrt(r[i] * r[j] / (r[i] + r[j]) * d)
                pairs[(i, j)] = float(params.contact_conductance(a * mm))
    top = state.q[2 * n] if scene.free_top else scene.height
    wall = np.zeros(n)
    for i in range(n):
        gaps = [y[i], top - y[i]] + ([] if scene.periodic else [x[i], scene.width - x[i]])
        for g in gaps:
            if r[i] - g > 0:
                wall[i] += float(params.wall_conductance(math.sqrt(r[i] * (r[i] - g)) * mm))
    return pairs, wall


@pytest.mark.parametrize("kind", ["box", "periodic"])
def test_thermal_contacts_are_the_composed_states(tmp_path, capsys, kind):
    from granforce.config import load_config, thermal_params
    from granforce.design.heat import network_of

    cfg = _config(tmp_path, kind, x="periodic" if kind == "periodic" else "walls", disks=kind == "periodic")
    scene = _scene(cfg)
    params = thermal_params(load_config(cfg)[0])
    state = _state(scene, B)
    net = network_of(params, scene, np.array([int(c) for c in B]), state.q)
    pairs, wall = _measured_network(scene, state, params)
    got = {tuple(sorted(map(int, ij))): float(g) for ij, g in zip(net.pairs, net.conductance)}
    # the same touching pairs as the solver's contact list, and as the positions say
    solver_pairs = {tuple(sorted((int(i), int(j)))) for i, j in zip(state.contact_i, state.contact_j) if j >= 0}
    assert set(got) == set(pairs) == solver_pairs
    if kind == "periodic":
        assert (0, 2) in got   # the bottom row touches itself across the period
    for ij, g in pairs.items():
        assert got[ij] == pytest.approx(g, rel=1e-9)
    np.testing.assert_allclose(net.loss - params.loss, wall, rtol=1e-9, atol=1e-15)
    walled = {int(i) for i, j in zip(state.contact_i, state.contact_j) if j < 0}
    assert walled == set(np.flatnonzero(wall > 0).tolist())
    p = _json(capsys, ["thermal", cfg, "--genome", B])
    assert p["contacts"] == len(pairs) and p["holdable"]
    assert p["scene"].endswith("a fixed top wall")


def test_thermal_with_friction_heats_the_relaxed_contacts(tmp_path, capsys):
    """thermal of a frictional box (mu = 0.3): the heat model runs through the contacts of the
    pattern's frictional relaxation, as measured here from its positions; at mu = mu_wall = 0
    the relaxation ends on the frictionless state, and its holding power is the frictionless
    scene's (1e-9 relative at tol 1e-12)."""
    import yaml as _yaml

    from granforce.config import load_config, thermal_params
    from granforce.config.composed import relax_options
    from granforce.dem.composed import friction as cf

    rough = _config(tmp_path, "rough", friction=True, objectives=False)
    cfg = load_config(rough)[0]
    scene, params = _scene(rough), thermal_params(cfg)
    run = cf.relax(scene, scene.stiffness(np.array([int(c) for c in B], np.uint8)), cfg.scene.friction.law(), None,
                   **relax_options(cfg))
    assert run.converged
    pairs, _ = _measured_network(scene, run.stages[-1].state, params)
    p = _json(capsys, ["thermal", rough, "--genome", B])
    assert p["contacts"] == len(pairs) and p["holdable"]
    still = _yaml.safe_load(open(rough))
    still["scene"]["friction"].update(mu=0.0, mu_wall=0.0)
    still["solver"] = {"tol": 1e-12}
    (tmp_path / "still.yaml").write_text(_yaml.safe_dump(still))
    plain = _yaml.safe_load(open(_config(tmp_path, "plain", objectives=False)))
    plain["solver"] = {"tol": 1e-12}
    (tmp_path / "plain.yaml").write_text(_yaml.safe_dump(plain))
    a = _json(capsys, ["thermal", str(tmp_path / "still.yaml"), "--genome", B])
    b = _json(capsys, ["thermal", str(tmp_path / "plain.yaml"), "--genome", B])
    assert a["contacts"] == b["contacts"]
    assert a["power_W"] == pytest.approx(b["power_W"], rel=1e-9)     # measured 2.3e-13
    np.testing.assert_allclose(a["temperatures_C"], b["temperatures_C"], rtol=1e-9)
    # friction holds the box where md came to rest, with other contact widths: 10.3479 W
    # against the frictionless 10.3566 (measured)
    assert abs(p["power_W"] / b["power_W"] - 1) > 1e-4


def test_thermal_on_the_paper_scene_composed_is_the_paper_heat_model():
    """The paper's scene built as a composed scene: the composed route's heat network is the
    paper route's, and C*'s holding power the published 48.69 W (docs/switching.md)."""
    import granforce
    from granforce.dem.composed.scene import composed_from_scene
    from granforce.design.heat import network_of
    from granforce.genome import NAMED_GENOMES, parse_genome
    from granforce.thermal import ThermalParams
    from granforce.thermal.steady import hold

    paper = granforce.paper_scene()
    composed = composed_from_scene(paper)
    params = ThermalParams(diameter_mm=12.0)
    g = parse_genome(NAMED_GENOMES["C*"])
    res = granforce.solve(paper, [g])
    state = _state(composed, NAMED_GENOMES["C*"])
    a, b = network_of(params, paper, g, res.q[0]), network_of(params, composed, g, state.q)
    np.testing.assert_allclose(b.matrix(), a.matrix(), rtol=0, atol=1e-12)
    held = hold(b, params, g == 0)
    assert held.holdable and round(held.power_W, 2) == 48.69
    assert held.power_W == pytest.approx(hold(a, params, g == 0).power_W, rel=1e-10)


def test_thermal_of_a_mirror_pattern_is_the_mirror_image(tmp_path, capsys):
    cfg = _config(tmp_path, "box")
    mirror = "".join(B[MIRROR[p]] for p in range(N))
    p = _json(capsys, ["thermal", cfg, "--genome", B])
    m = _json(capsys, ["thermal", cfg, "--genome", mirror])
    assert m["power_W"] == pytest.approx(p["power_W"], rel=1e-9)
    np.testing.assert_allclose(m["temperatures_C"], np.array(p["temperatures_C"])[MIRROR], rtol=1e-9)
    np.testing.assert_allclose(m["heaters_W"], np.array(p["heaters_W"])[MIRROR], rtol=1e-9, atol=1e-12)


def test_thermal_transient_and_plot_on_a_box(tmp_path, capsys):
    cfg = _config(tmp_path, "box")
    p = _json(capsys, ["thermal", cfg, "--genome", B, "--heat", "1", "--power", "2", "--seconds", "60"])
    # energy balance of the transient: heater = stored + lost, 2 W for 60 s
    assert p["heater_J"] == pytest.approx(120.0, rel=1e-6)
    assert p["heater_J"] == pytest.approx(p["stored_J"] + p["lost_J"], rel=1e-6)
    png = tmp_path / "hold.png"
    assert run_cli(["thermal", cfg, "--genome", B, "--plot", str(png)]) == 0 and png.stat().st_size > 0


# ---- what is refused, in one line --------------------------------------------------------------

def test_refusals(tmp_path, capsys):
    box = _config(tmp_path, "box")
    periodic = _config(tmp_path, "periodic", x="periodic", disks=True)
    err = _refused(capsys, ["switch", box, "--to", B, "--plot", str(tmp_path / "p.png")])
    assert "--plot" in err and "harmonic contacts (series), side walls, a fixed top wall" in err
    err = _refused(capsys, ["thermal", periodic, "--genome", B, "--plot", str(tmp_path / "t.png")])
    assert "periodic x" in err
    assert not (tmp_path / "p.png").exists() and not (tmp_path / "t.png").exists()
    friction = _config(tmp_path, "friction", friction=True, objectives=False)
    assert "scene.friction" in _refused(capsys, ["switch", friction, "--to", B])


def test_a_start_with_no_stable_state_is_refused(tmp_path, capsys):
    """The uniform pattern on the periodic file: the second row's 2 disks leave one groove of the
    period empty, and the top row's two disks over it (x = 2.5 and 0.5 + 3) each rest on a
    single disk below and press on each other, a flat arch: its symmetric state is a saddle,
    which a non-uniform pattern (B) breaks."""
    from granforce.dem import status as st

    periodic = _config(tmp_path, "periodic", x="periodic", disks=True)
    assert _state(_scene(periodic), B).converged
    from granforce.dem.composed.static import static_state

    scene = _scene(periodic)
    assert static_state(scene, scene.stiffness(np.ones(N, np.uint8))).status == st.SADDLE
    err = _refused(capsys, ["switch", periodic, "--from", A, "--to", B])
    assert f"start genome {A}: the composed solver reaches no stable state" in err and "saddle" in err
    # from a pattern that breaks the symmetry, the periodic file switches as any scene
    p = _json(capsys, ["switch", periodic, "--from", B, "--to", "01010101"])
    for key, bits in (("forces_before", B), ("forces_after", "01010101")):
        np.testing.assert_allclose(p[key], _floor(scene, _state(scene, bits)), rtol=1e-12, atol=1e-15)
    assert p["scene"] == "8 disks, harmonic contacts (series), a periodic x, a fixed top wall"


def test_evolve_out_in_a_box_stores_the_best_state(tmp_path, capsys):
    """evolve --out of a fixed box (no top wall coordinate, no paper contact network): the run
    file's best holds its floor forces, which are the composed solver's state of that pattern."""
    import h5py

    cfg = _config(tmp_path, "box")
    out = tmp_path / "run.h5"
    capsys.readouterr()
    assert run_cli(["evolve", cfg, "--out", str(out)]) == 0
    with h5py.File(out, "r") as h5:
        best = h5["best"]
        genome, forces = best.attrs["genome"], best["forces"][:]
        assert "top_wall_y" not in best.attrs and "network" not in best
    scene = _scene(cfg)
    np.testing.assert_allclose(forces, _floor(scene, _state(scene, genome)), rtol=1e-12, atol=1e-15)
