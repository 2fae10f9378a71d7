"""The thermal schedule of a switch in place (granforce.design.in_place_path.thermal_path,
`granforce switch --in-place --schedule thermal`): its stiffness is the modulus law of the heat
model's molten fractions at its step times, its end is the target's fresh state where that is
unique, and a modulus curve sets k as written; against Hertz's law for one disk, the paper's
solver for the target, and the heat model's own transient."""
from __future__ import annotations

import json
from types import SimpleNamespace

import numpy as np
import pytest

from granforce.genome import NAMED_GENOMES, parse_genome
from tests.conftest import ROOT, run_cli
from tests.test_in_place import LOAD, hertz_overlap, one_disk

CASE3 = str(ROOT / "configs" / "case3.yaml")


def _heat(start: str, target: str):
    import granforce
    from granforce.design.switching import switching_plan

    scene = granforce.paper_scene()
    plan = switching_plan(scene, NAMED_GENOMES[start], NAMED_GENOMES[target])
    assert plan.heat_plan.feasible
    return scene, plan


def _ends(scene, start, target):
    k = [scene.stiffness(parse_genome(NAMED_GENOMES[g])) for g in (start, target)]
    return k[0], k[1], scene.stiffness(np.zeros(scene.n)), scene.stiffness(np.ones(scene.n))


@pytest.mark.parametrize("start, target", [("C1*m", "C2*"), ("C*", "C2*")])
def test_thermal_path_is_the_law_of_the_heat_models_molten_fractions(start, target):
    """At every step time, each particle's molten fraction is the transient's (interpolated in
    time), its k is k_stiff - (k_stiff - k_soft) m, the steps travel equal sums of |dk|, the
    particles heated melt (0 to 1) and those let cool solidify (1 to 0), and the rest keep theirs."""
    from granforce.design.in_place_path import thermal_path

    scene, plan = _heat(start, target)
    tr = plan.heat_plan.transient
    k_a, k_b, k_soft, k_stiff = _ends(scene, start, target)
    path = thermal_path(tr, k_a, k_b, k_soft, k_stiff, 30)
    assert path.schedule == "thermal" and path.steps == 30
    assert path.times_s[0] == 0.0 and np.all(np.diff(path.times_s) > 0) and path.times_s[-1] <= tr.times_s[-1]
    for s, t in enumerate(path.times_s):
        m = np.array([np.interp(t, tr.times_s, tr.molten_fraction[:, p]) for p in range(scene.n)])
        assert np.max(np.abs(path.molten[s] - m)) < 1e-12
        assert np.max(np.abs(path.k[s] - (k_stiff - (k_stiff - k_soft) * m))) < 1e-12
    assert np.array_equal(path.k[0], k_a) and np.array_equal(path.k[-1], k_b)
    travel = np.abs(np.diff(path.k, axis=0)).sum(axis=1)
    assert np.max(np.abs(travel / travel.mean() - 1.0)) < 1e-9
    a, b = (parse_genome(NAMED_GENOMES[g]) for g in (start, target))
    heat, cool, keep = (a == 1) & (b == 0), (a == 0) & (b == 1), a == b
    assert np.all(path.molten[0, heat] == 0) and np.all(path.molten[-1, heat] == 1)
    assert np.all(path.molten[0, cool] == 1) and np.all(path.molten[-1, cool] == 0)
    assert np.all(np.diff(path.k[:, heat], axis=0) <= 0) and np.all(np.diff(path.k[:, cool], axis=0) >= 0)
    assert np.all(path.k[:, keep] == k_a[keep])


@pytest.mark.parametrize("start, target", [("C1*m", "C2*"), ("C2*", "C*")])
def test_thermal_switch_ends_on_the_fresh_state_of_a_unique_target(start, target):
    """Frictionless, a target with one stable state: the thermal switch in place ends on the paper
    solver's state of the target solved from the lattice, every contact force to 1e-9 F_i."""
    import granforce
    from granforce.dem.composed.scene import composed_from_scene
    from granforce.dem.geometry.network import contact_list
    from granforce.design.in_place import switch_in_place
    from granforce.design.in_place_path import thermal_path

    scene, plan = _heat(start, target)
    b = parse_genome(NAMED_GENOMES[target])
    fresh = granforce.solve(scene, b[None, :])
    assert fresh.converged[0] and fresh.stable[0] and not fresh.multistable[0]
    theirs, _ = contact_list(scene, b[None, :], fresh.q[0])
    path = thermal_path(plan.heat_plan.transient, *_ends(scene, start, target), 20)
    r = switch_in_place(composed_from_scene(scene), NAMED_GENOMES[start], NAMED_GENOMES[target], path=path)
    assert r.schedule == "thermal" and not r.failed and r.same_state and r.max_difference < 1e-9
    end = r.path[-1].state
    ours = {(min(i, j), max(i, j)): f / scene.f_in
            for i, j, f in zip(end.contact_i.tolist(), end.contact_j.tolist(), end.contact_force.tolist())}
    want = {(min(i, j), max(i, j)): f for i, j, f in zip(theirs.i.tolist(), theirs.j.tolist(), theirs.force.tolist())}
    assert max(abs(ours.get(c, 0.0) - want.get(c, 0.0)) for c in ours.keys() | want.keys()) < 1e-9
    assert [p.time_s for p in r.path] == path.times_s.tolist()
    assert all(np.array_equal(p.stiffness, k) for p, k in zip(r.path, path.k))


def _melting(seconds=10.0, samples=11):
    """A stand-in transient: one core melting at a constant rate over ``seconds``."""
    t = np.linspace(0.0, seconds, samples)
    return SimpleNamespace(times_s=t, molten_fraction=(t / seconds)[:, None])


def test_a_modulus_curve_sets_k_and_hertz_follows_it():
    """One disk under the loaded top, melting at a constant rate, k / k_soft from the curve
    (0, 3), (0.5, 1.2), (1, 1): the steps fall at equal stiffness travel (so 9 of 10 in the
    first half, where k falls 1.8 of its 2), at each the curve's k of the molten fraction, and
    the disk sits Hertz's overlap at that k into the floor (1e-12 D), the floor carrying the load."""
    from granforce.design.in_place import switch_in_place
    from granforce.design.in_place_path import stiffness_of_molten, thermal_path

    curve = [(0.0, 3.0), (0.5, 1.2), (1.0, 1.0)]
    path = thermal_path(_melting(), [3.0], [1.0], [1.0], [3.0], 10, modulus=curve)
    m = path.molten[:, 0]
    assert np.allclose(m, np.r_[np.arange(10) / 18, 1.0], atol=1e-12)
    assert np.allclose(path.times_s, 10.0 * m, atol=1e-12)
    g = np.where(m <= 0.5, 3.0 - 3.6 * m, 1.2 - 0.4 * (m - 0.5))
    assert np.max(np.abs(path.k[:, 0] - g)) < 1e-12
    assert np.max(np.abs(stiffness_of_molten(m[:, None], [1.0], [3.0], curve)[:, 0] - g)) < 1e-12
    # the same transient under the linear law: k of the molten fraction as the issue writes it
    plain = thermal_path(_melting(), [3.0], [1.0], [1.0], [3.0], 4)
    assert np.allclose(plain.k[:, 0], 3.0 - 2.0 * plain.molten[:, 0], atol=1e-12)
    assert np.allclose(plain.molten[:, 0], [0, 0.25, 0.5, 0.75, 1], atol=1e-12)
    r = switch_in_place(one_disk(), "1", "0", path=path)
    assert not r.failed and r.same_state
    for p, k in zip(r.path, g):
        assert abs((0.5 - p.state.q[1]) - hertz_overlap(k)) < 1e-12 and abs(p.forces[0] - 1.0) < 2e-12
    assert LOAD == one_disk().load


@pytest.mark.parametrize("points, words", [
    ([(0, 3), (0.5, 1.0), (0.7, 1.5), (1, 1)], "must not rise as the core melts"),
    ([(0, 3), (0.9, 1)], "must run from 0 to 1"),
    ([(0.1, 3), (1, 1)], "must run from 0 to 1"),
    ([(0, 3), (1, 1.5)], "at molten fraction 1 must be 1"),
    ([(0, 3)], "at least two"),
    ([(0, 3), (0.5, 2), (0.5, 1.5), (1, 1)], "must increase"),
])
def test_modulus_problems(points, words):
    from granforce.design.in_place_path import modulus_problem

    assert words in modulus_problem(points, 3.0)


def test_modulus_problem_checks_the_solid_end_against_k_ratio():
    from granforce.design.in_place_path import modulus_problem

    assert modulus_problem([(0, 3), (0.4, 3), (1, 1)], 3.0) is None     # a plateau is allowed
    assert "k_ratio 2.5" in modulus_problem([(0, 3), (1, 1)], 2.5)


def _config(tmp_path, modulus: str) -> str:
    cfg = tmp_path / "case3_modulus.yaml"
    text = (ROOT / "configs" / "case3.yaml").read_text()
    assert "\nswitch:\n" in text
    cfg.write_text(text.replace("\nswitch:\n", f"\nswitch:\n  modulus: {modulus}\n"))
    return str(cfg)


@pytest.mark.parametrize("modulus, args, words", [
    ("[[0, 3], [0.5, 1.0], [0.7, 1.5], [1, 1]]", ["--schedule", "thermal"], "key 'switch.modulus': k must not rise"),
    ("[[0, 3], [0.8, 1]]", ["--schedule", "thermal"], "key 'switch.modulus': the molten fractions must run"),
    ("[[0, 2], [1, 1]]", ["--schedule", "thermal"], "key 'switch.modulus': a solid core is stiff"),
    ("[[0, 3], [1, 1]]", [], "key 'switch.modulus': it is the thermal schedule's modulus law"),
])
def test_modulus_refusals_in_one_line_before_any_solve(modulus, args, words, tmp_path, monkeypatch, capsys):
    import granforce.dem.solve as paper_solve
    import granforce.design.in_place as in_place

    def no_solve(*a, **k):
        raise AssertionError("a solve ran before the refusal")

    monkeypatch.setattr(paper_solve, "solve", no_solve)
    monkeypatch.setattr(in_place, "static_state", no_solve)
    cfg = _config(tmp_path, modulus)
    assert run_cli(["switch", cfg, "--from", "C1*m", "--to", "C2*", "--in-place", "--steps", "4", *args]) == 2
    err = capsys.readouterr().err
    assert words in err and err.count("\n") == 1


def test_switch_in_place_thermal_from_the_command(tmp_path, capsys):
    """`switch --in-place --schedule thermal`: the plan as without it; the path against time, from
    0 to when the last core has changed, the molten fractions at each step; the end on the plan's
    target forces (1e-9 F_i); a modulus curve gives other step times but the same end; the figure."""
    png = tmp_path / "thermal.png"
    args = [CASE3, "--from", "C1*m", "--to", "C2*", "--json"]
    assert run_cli(["switch", *args]) == 0
    plain = json.loads(capsys.readouterr().out)
    assert run_cli(["switch", *args, "--in-place", "--schedule", "thermal", "--steps", "12", "--plot", str(png)]) == 0
    p = json.loads(capsys.readouterr().out)
    m = p.pop("in_place")
    assert p == plain and m["schedule"] == "thermal" and m["modulus"] is None and m["cycles"] is None
    times = [s["time_s"] for s in m["path"]]
    assert times[0] == 0.0 and all(b > a for a, b in zip(times, times[1:])) and times[-1] <= plain["duration_s"]
    assert abs(times[-1] - plain["molten_s"]) < 1e-6      # the last core to melt is the switch's last change
    assert all(len(s["molten"]) == 23 for s in m["path"]) and m["same_state"] and m["max_difference"] < 1e-9
    assert np.max(np.abs(np.array(m["forces_end"]) - plain["forces_after"])) < 1e-9
    assert png.stat().st_size > 0
    cfg = _config(tmp_path, "[[0, 3], [0.5, 1.2], [1, 1]]")
    assert run_cli(["switch", cfg, *args[1:], "--in-place", "--schedule", "thermal", "--steps", "12"]) == 0
    curved = json.loads(capsys.readouterr().out)["in_place"]
    assert curved["modulus"] == [[0, 3], [0.5, 1.2], [1, 1]] and curved["same_state"]
    assert [s["time_s"] for s in curved["path"]] != times
