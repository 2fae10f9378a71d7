"""Switching in place (granforce.design.in_place, `granforce switch --in-place`) against what lies
outside it: Hertz's law for one disk softened under its load, the paper's own solver for the
target assembled fresh, and the refusals of what it does not serve."""
from __future__ import annotations

import json
from dataclasses import replace

import numpy as np
import pytest

from granforce.dem import status as st
from granforce.dem.composed.scene import ComposedScene, composed_from_scene
from granforce.dem.geometry.boundary import Boundary
from granforce.dem.laws import Laws
from granforce.genome import NAMED_GENOMES, genome_to_str
from tests.conftest import ROOT, run_cli

CASE3 = str(ROOT / "configs" / "case3.yaml")
LOAD = 0.02


def one_disk() -> ComposedScene:
    """A disk of radius 1/2 on the floor under a free top wall carrying LOAD (k_ratio 3: stiff 3, soft 1)."""
    return ComposedScene(radius=np.array([0.5]), positions=np.array([0.5, 0.5]), active=np.array([True]),
                         boundary=Boundary("walls", "free"), laws=Laws("hertz", "series"), width=1.0,
                         top_start=1.0, load=LOAD)


def hertz_overlap(k: float) -> float:
    """Hertz's law at a wall, F = k sqrt(R) d^(3/2), solved for d at F = LOAD, R = 1/2."""
    return (LOAD / (k * np.sqrt(0.5))) ** (2.0 / 3.0)


def test_one_disk_softened_in_place_follows_hertz():
    """Stiff (k = 3) to soft (k = 1) in 8 steps: at every step the floor carries the load, the
    disk sits its overlap d(k) into the floor, and the top wall has travelled by the change of
    both walls' overlaps, 2 (d(k) - d(3))."""
    from granforce.design.in_place import switch_in_place

    r = switch_in_place(one_disk(), "1", "0", steps=8)
    assert len(r.path) == 9 and not r.failed and not r.split and not r.rearranged
    top0 = r.path[0].state.q[2]
    for p in r.path:
        k = 3.0 - 2.0 * p.step / 8
        assert p.converged and abs(p.fraction - p.step / 8) < 1e-15
        # / F_i: the floor force is the load, to the solver's 1e-12 F_i at the disk and at the wall
        assert abs(p.forces[0] - 1.0) < 2e-12
        assert abs((0.5 - p.state.q[1]) - hertz_overlap(k)) < 1e-12
        assert abs((p.state.q[2] - top0) + 2.0 * (hertz_overlap(k) - hertz_overlap(3.0))) < 1e-12
    assert r.same_state and r.max_difference < 1e-12


BOX_H, PUSH = 0.98, 5e-4   # a fixed box 2R - 0.02 high; the point load pressing the disk down


def disk_in_a_box(law: str) -> ComposedScene:
    """A disk of radius 1/2 squeezed between the floor and a fixed top wall BOX_H above it, pressed
    down by a point load PUSH."""
    return ComposedScene(radius=np.array([0.5]), positions=np.array([0.5, 0.5]), active=np.array([True]),
                         boundary=Boundary("walls", "fixed"), laws=Laws(law, "series"), width=1.0, height=BOX_H,
                         points=np.array([[0.0, -PUSH]]))


def box_floor_overlap(law: str, k: float) -> float:
    """The floor overlap d of the disk in the box at stiffness k: the floor's force less the top's
    is the load, k g(d) - k g(c - d) = PUSH with c = 1 - BOX_H both overlaps together; linear
    g(d) = d gives d = (c + PUSH / k) / 2, Hertz g(d) = sqrt(R) d^(3/2) a root of one variable."""
    from scipy.optimize import brentq

    c = 1.0 - BOX_H
    if law == "linear":
        return 0.5 * (c + PUSH / k)
    g = lambda d: np.sqrt(0.5) * d ** 1.5   # noqa: E731
    return brentq(lambda d: k * (g(d) - g(c - d)) - PUSH, 0.5 * c, c, xtol=1e-16, rtol=1e-15)


@pytest.mark.parametrize("law", ["linear", "hertz"])
def test_one_disk_in_a_fixed_box_softened_in_place_follows_its_law(law):
    """Stiff (3) to soft (1) in 8 steps in the fixed box: at every step the disk sits the law's
    overlap into the floor (its travel down is the change of it), and the floor force is
    k g(d), in the law's units as every force in a box (it has no F_i), both from the law alone
    (1e-12 D and 1e-12 k_soft D^p)."""
    from granforce.design.in_place import switch_in_place

    r = switch_in_place(disk_in_a_box(law), "1", "0", steps=8)
    assert not r.failed and not r.split and not r.rearranged and r.same_state
    y0 = r.path[0].state.q[1]
    for p in r.path:
        k = 3.0 - 2.0 * p.step / 8
        d = box_floor_overlap(law, k)
        assert abs((0.5 - p.state.q[1]) - d) < 1e-12
        assert abs((y0 - p.state.q[1]) - (d - box_floor_overlap(law, 3.0))) < 1e-12
        floor = k * (d if law == "linear" else np.sqrt(0.5) * d ** 1.5)
        assert abs(p.forces[0] - floor) < 1e-12
    # softer, the disk sinks further under the same push
    assert r.path[-1].state.q[1] < y0


def _contacts_over_fi(i, j, force, f_in):
    return {(min(a, b), max(a, b)): f / f_in for a, b, f in zip(i.tolist(), j.tolist(), force.tolist())}


@pytest.mark.parametrize("start, target", [
    ("C*", "C2*"),
    ("C2*", "C1*"),
    ("C*", genome_to_str(np.random.default_rng(34).integers(0, 2, 23))),
])
def test_frictionless_switch_ends_on_the_fresh_state_of_a_unique_target(start, target):
    """On the paper's scene, a target the paper's solver finds one stable state for: the end of
    the switch in place is that state, every contact force (walls included) within 1e-9 F_i
    of the paper solver's state of the target solved from the touching lattice."""
    import granforce
    from granforce.dem.geometry.network import contact_list
    from granforce.design.in_place import switch_in_place
    from granforce.genome import parse_genome

    scene = granforce.paper_scene()
    b = parse_genome(NAMED_GENOMES.get(target, target))
    fresh = granforce.solve(scene, b[None, :])
    assert fresh.converged[0] and fresh.stable[0] and not fresh.multistable[0]
    theirs, _ = contact_list(scene, b[None, :], fresh.q[0])
    theirs = _contacts_over_fi(theirs.i, theirs.j, theirs.force, 1.0)    # already / F_i

    r = switch_in_place(composed_from_scene(scene), start, target, steps=20)
    assert not r.failed and r.same_state
    end = r.path[-1].state
    ours = _contacts_over_fi(end.contact_i, end.contact_j, end.contact_force, scene.f_in)
    keys = ours.keys() | theirs.keys()
    assert max(abs(ours.get(c, 0.0) - theirs.get(c, 0.0)) for c in keys) < 1e-9
    assert np.max(np.abs(r.forces_end - fresh.forces[0])) < 1e-9
    assert np.max(np.abs(r.forces_fresh - fresh.forces[0])) < 1e-9


def _fussy_solver(monkeypatch, largest: float):
    """The real static solve, but one that ends on no minimum (MAX_STEPS) where its stiffnesses
    are more than ``largest`` from the last ones it solved: a stand-in for a step too large."""
    import granforce.design.in_place as ip
    from granforce.dem.composed.static import static_state as real

    last = [None]

    def solve(scene, k, **kw):
        state = real(scene, k, **kw)
        if last[0] is not None and np.max(np.abs(k - last[0])) > largest + 1e-12:
            return replace(state, status=st.MAX_STEPS)
        last[0] = np.array(k)
        return state

    monkeypatch.setattr(ip, "static_state", solve)


def test_a_step_too_large_is_split_and_one_that_stays_failed_is_flagged(monkeypatch):
    """Steps of dk = 1 against a solver that takes dk <= 0.3: each step is halved twice (dk =
    0.25) and ends on Hertz's state; one step of dk = 2 against dk <= 0.1 fails even at 1/16
    (0.125), and the result says so."""
    from granforce.design.in_place import MAX_SPLIT, switch_in_place

    _fussy_solver(monkeypatch, 0.3)
    r = switch_in_place(one_disk(), "1", "0", steps=2)
    assert r.split == (1, 2) and [p.split for p in r.path] == [0, 2, 2] and not r.failed
    assert abs((0.5 - r.path[-1].state.q[1]) - hertz_overlap(1.0)) < 1e-12
    _fussy_solver(monkeypatch, 0.1)
    r = switch_in_place(one_disk(), "1", "0", steps=1)
    assert r.failed == (1,) and r.path[1].split == MAX_SPLIT == 4 and not r.path[1].converged
    assert not r.same_state


def _switch_json(args, capsys):
    assert run_cli(["switch", *args, "--json"]) == 0
    return json.loads(capsys.readouterr().out)


def test_switch_in_place_from_the_command(tmp_path, capsys):
    """`switch --to --in-place`: the plan as without it, and the in-place end and its fresh
    state both at the plan's forces of the target from the paper's solver (1e-9 F_i); the path
    starts at the plan's forces of the start; the figure is written."""
    png = tmp_path / "in_place.png"
    plain = _switch_json([CASE3, "--from", "C1*m", "--to", "C2*"], capsys)
    p = _switch_json([CASE3, "--from", "C1*m", "--to", "C2*", "--in-place", "--steps", "10", "--plot", str(png)],
                     capsys)
    m = p.pop("in_place")
    assert p == plain and plain["to"] == NAMED_GENOMES["C2*"] and plain["score"] is None
    assert {"forces_end", "forces_fresh", "same_state", "max_difference", "rearranged", "path"} <= set(m)
    assert m["steps"] == 10 and len(m["path"]) == 11 and m["same_state"] and m["max_difference"] < 1e-9
    assert np.max(np.abs(np.array(m["forces_end"]) - plain["forces_after"])) < 1e-9
    assert np.max(np.abs(np.array(m["forces_fresh"]) - plain["forces_after"])) < 1e-9
    assert np.max(np.abs(np.array(m["path"][0]["forces"]) - plain["forces_before"])) < 1e-9
    assert [s["fraction"] for s in m["path"]] == [s / 10 for s in range(11)]
    assert m["rearranged"] == [s["step"] for s in m["path"] if s["changed"]]
    assert png.stat().st_size > 0 and not (tmp_path / "in_place_heat.png").exists()


def test_switch_in_place_to_the_topsis_pick(tmp_path, capsys):
    """Without --to the target is TOPSIS's, as without --in-place: W = [0, 1] on a front from
    C1*m whose best is C2*."""
    import granforce
    from tests.test_switch import C1M, C2, _path_front, write_run

    genomes, values = _path_front(granforce.paper_scene(), C1M, C2, [1, 3])
    run = str(write_run(tmp_path / "front.h5", genomes, C1M, values))
    plain = _switch_json([CASE3, "--run", run, "--weights", "0,1"], capsys)
    p = _switch_json([CASE3, "--run", run, "--weights", "0,1", "--in-place", "--steps", "5"], capsys)
    m = p.pop("in_place")
    assert p == plain and p["to"] == C2 and m["same_state"]
    assert np.max(np.abs(np.array(m["forces_end"]) - plain["forces_after"])) < 1e-9


def _friction_config(tmp_path):
    """The friction design config with a flips objective: a friction config loads only with slope
    objectives (a force objective is refused as it is read), so switch's own refusal is reached."""
    cfg = tmp_path / "friction.yaml"
    slope = "loads: [0.08, 0.2]}\n"
    cfg.write_text((ROOT / "configs" / "friction_slope.yaml").read_text()
                   .replace(slope, slope + "  - {name: F, kind: flips, start: 'C*'}\n"))
    return str(cfg)


@pytest.mark.parametrize("args, words", [
    (["--from", "C*", "--to", "C*", "--in-place"], "needs a target that differs"),
    (["--to", "C2*", "--in-place", "--steps", "0"], "--steps 0: switching in place takes at least one step"),
    (["--to", "C2*", "--in-place", "--steps", "-3"], "--steps -3"),
    (["--to", "C2*", "--in-place", "--schedule", "cubic"], "--schedule cubic: switching in place serves the linear"),
    (["--to", "C2*", "--in-place", "--cycles", "0"], "--cycles 0: cycling in place takes at least one cycle"),
    (["--to", "C2*", "--cycles", "2"], "--cycles 2: it sets the switch in place; add --in-place"),
    (["--to", "C2*", "--steps", "10"], "add --in-place"),
    (["--to", "C2*", "--weights", "0,1"], "--weights 0,1"),
    (["--to", "C2*", "--out", "x.h5"], "--to names the target without either"),
    (["FRICTION", "--to", "C2*", "--in-place"], "a switch in place needs its start and target named"),
])
def test_refusals_in_one_line_before_any_solve(args, words, tmp_path, monkeypatch, capsys):
    import granforce.dem.solve as paper_solve
    import granforce.design.in_place as in_place

    def no_solve(*a, **k):
        raise AssertionError("a solve ran before the refusal")

    monkeypatch.setattr(paper_solve, "solve", no_solve)
    monkeypatch.setattr(in_place, "static_state", no_solve)
    monkeypatch.chdir(tmp_path)
    config = [_friction_config(tmp_path)] if args[0] == "FRICTION" else [CASE3]
    assert run_cli(["switch", *config, *[a for a in args if a != "FRICTION"]]) == 2
    err = capsys.readouterr().err
    assert words in err and err.count("\n") == 1


def test_switch_in_place_writes_its_path(tmp_path, capsys):
    """--out with --in-place and --to: the file's in_place group holds the path the JSON prints
    (every step's floor forces, to the bit), the plan, the config and no ranking; its table is
    the path, step by step (granforce info --csv)."""
    import json

    import h5py

    out = tmp_path / "in_place.h5"
    capsys.readouterr()
    assert run_cli(["switch", str(ROOT / "configs" / "case3.yaml"), "--from", "C1*m", "--to", "C2*", "--in-place",
                    "--steps", "6", "--out", str(out), "--json"]) == 0
    m = json.loads(capsys.readouterr().out)["in_place"]
    with h5py.File(out) as h5:
        g = h5["in_place"]
        assert np.array_equal(g["forces"][()], np.array([p["forces"] for p in m["path"]]))
        assert np.array_equal(g["forces_end"][()], np.array(m["forces_end"]))
        assert bool(g.attrs["same_state"]) == m["same_state"] and "ranking" not in h5 and "plan" in h5
        assert "scene:" in h5.attrs["config_yaml"]
    csv_path = tmp_path / "path.csv"
    assert run_cli(["info", str(out), "--csv", str(csv_path)]) == 0
    assert len(csv_path.read_text().strip().splitlines()) == 1 + 7
