"""evolve, random-search and sensitivity of composed scenes with friction (granforce.design.problems.
composed_friction, granforce.design.sensitivity.composed_friction), each against a number from
outside the code under test: the derivative against central differences of an independent re-solve
of the sticking state (this file's own numpy forces, springs held, scipy's root), at mu = 0 against
the frictionless composed adjoint; the searches' values at mu = 0 against the frictionless composed
searches' values of the same patterns; a random search's best against its patterns each relaxed by
granforce.dem.composed.friction.relax and valued here; a seed twice; the command's refusals."""
from __future__ import annotations

import json

import numpy as np
import pytest
import scipy.optimize

from granforce.config.composed import composed_scene_from_config
from granforce.config.load import parse_config
from granforce.dem.composed import friction as cf
from granforce.design.sensitivity.composed_friction import composed_frictional_sensitivity
from granforce.design.objectives import ObjectiveSpec
from tests.conftest import run_cli

# a 12-disk bidisperse packing (granforce pack --n 12 --seed 1)
P12 = """# width 3.396
x,y,radius
0.3950985082604266,0.3897539324848474,0.4166666666666667
1.2040774949398547,0.39891839423881315,0.4166666666666667
2.9952755758572405,0.3925612442029361,0.4166666666666667
2.1002792796312364,0.7620791660105438,0.5833333333333334
2.9902294616754403,1.1850267337900682,0.4166666666666667
0.7581542394576346,1.2635371797593746,0.5833333333333334
1.7252366628361189,1.8423357547056225,0.5833333333333334
2.8301820726453903,2.1298326317144642,0.5833333333333334
0.3894009151208834,2.136389260220178,0.4166666666666667
0.9000923902210192,2.9306469535741595,0.5833333333333334
2.031948012998281,2.931324787554895,0.5833333333333334
2.994002299545476,3.089235774120599,0.4166666666666667
"""


def _text(law="linear", x="walls", top="fixed", friction="{mu: 0.3, tangential: linear_history}", disks=None,
          load="{start: 0.01, stop: 0.03, count: 3}", objectives="", tol=1e-10):
    geometry = f"  disks: {disks}\n" if disks else "  rows: [3, 2, 3]\n"
    boundary = f"{{x: {x}, top: fixed, compression: 0.02}}" if top == "fixed" else f"{{x: {x}, top: load}}"
    text = (f"scene:\n{geometry}  contact: {law}\n  boundary: {boundary}\n"
            + (f"  friction: {friction}\n" if friction else "")
            + (f"  load: {load}\n" if top == "load" else "") + ("  ramp_steps: 200\n" if top == "load" and friction else "")
            + f"solver: {{tol: {tol}}}\nafpo: {{population: 4, generations: 3, seed: 1}}\n")
    return text + (f"objectives:\n{objectives}" if objectives else "")


FORCE = "  - {name: F, kind: force, particles: [2]}\n  - {name: soft, kind: count}\n"


def _with_force(text: str, plain_text: str):
    """The friction config with the frictionless one's force objectives, parsed from its text (the
    schema takes a bottom force objective on a composed friction scene: its relaxation's end)."""
    return parse_config(text + "objectives:\n" + plain_text.split("objectives:\n", 1)[1])


def test_simulate_reports_the_force_objective_of_the_relaxation_it_reports(tmp_path, capsys):
    """From the config itself (a force objective on a frictional box): simulate's objective F is the
    floor force of particle 2 in the same JSON (the geometric mean of one force is that force), and
    evolve's best holds the value simulate gives its genome."""
    path = tmp_path / "box.yaml"
    path.write_text(_text("linear", "walls", "fixed", objectives=FORCE))
    capsys.readouterr()
    assert run_cli(["evolve", str(path), "--json"]) == 0
    best = json.loads(capsys.readouterr().out)["best"]
    assert run_cli(["simulate", str(path), "--genome", best["genome"], "--json"]) == 0
    got = json.loads(capsys.readouterr().out)["results"][0]
    assert got["objectives"]["F"] == got["forces"][1] == best["objectives"]["F"]
    assert got["objectives"]["soft"] == best["genome"].count("0")


# ---- sensitivity: the sticking tangent ---------------------------------------------------------

def _sticking_forces(scene, k, friction, state, touching, z):
    """Every force, torque / R and a free top's net force at z (x, y of each disk, a free top's
    height, then each disk's turn R theta), the springs held at the state's and stretched by the
    slip; the linear and harmonic laws, series pair rule. Written here from the model's
    definition (docs/scenes.md), not from the kernel."""
    n, m = scene.n, state.q.size
    u, phi = z[:m], z[m:]
    q = state.q + u
    f = state.fext.copy()
    tau = np.zeros(n)
    harmonic = scene.laws.normal == "harmonic"
    top = q[2 * n] if scene.free_top else scene.height
    for c, (i, j) in touching["pairs"]:
        dx = q[2 * j] - q[2 * i]
        if scene.periodic:
            dx -= np.rint(dx / scene.width) * scene.width
        dy = q[2 * j + 1] - q[2 * i + 1]
        r = np.hypot(dx, dy)
        s = scene.radius[i] + scene.radius[j]
        d = s - r
        kn = k[i] * k[j] / (k[i] + k[j]) / (s * s if harmonic else 1.0)
        nv = np.array([dx, dy]) / r
        t = np.array([-nv[1], nv[0]])
        slip = (u[2 * i:2 * i + 2] - u[2 * j:2 * j + 2]) @ t + phi[i] + phi[j]
        ft = -friction.kt_ratio * kn * (state.xi[c] + slip) if friction.mu > 0 else 0.0
        force = -kn * d * nv + ft * t
        f[2 * i:2 * i + 2] += force
        f[2 * j:2 * j + 2] -= force
        tau[i] += (scene.radius[i] - d / 2) * ft
        tau[j] += (scene.radius[j] - d / 2) * ft
    normals = {0: (-1.0, 0.0), 1: (1.0, 0.0), 2: (0.0, -1.0), 3: (0.0, 1.0)}
    for i, w in touching["walls"]:
        ri = scene.radius[i]
        x, y = q[2 * i], q[2 * i + 1]
        d = {0: ri - x, 1: x + ri - scene.width, 2: ri - y, 3: y + ri - top}[w]
        kn = k[i] / (ri * ri if harmonic else 1.0)
        nv = np.array(normals[w])
        t = np.array([-nv[1], nv[0]])
        ft = -friction.kt_ratio * kn * (state.xiw[i, w] + u[2 * i:2 * i + 2] @ t + phi[i]) if friction.mu_wall > 0 \
            else 0.0
        f[2 * i:2 * i + 2] += -kn * d * nv + ft * t
        tau[i] += ri * ft
        if w == 3 and scene.free_top:
            f[2 * n] += kn * d
    return np.concatenate([f, tau / scene.radius])


def _touching(scene, k, friction, state) -> dict:
    contacts = cf.contact_forces_of(scene, k, friction, state)
    pairs = [(c, (int(i), int(j))) for c, (i, j) in enumerate(state.pairs[:int(state.counts[0])])
             if (int(i), int(j)) in contacts]
    return {"pairs": pairs, "walls": [(i, j - scene.n) for (i, j) in contacts if j >= scene.n]}


def _resolved_objective(scene, k, friction, state, touching, particles, unit):
    """The objective of the sticking state of moduli k, solved by scipy from the state's."""
    size = state.q.size + scene.n
    sol = scipy.optimize.root(lambda z: _sticking_forces(scene, k, friction, state, touching, z), np.zeros(size),
                              method="hybr", options={"xtol": 1e-15})
    # hybr may stop at round-off without calling it a success: the residual decides
    assert np.abs(sol.fun).max() < 1e-14, (sol.message, np.abs(sol.fun).max())
    y = state.q[1::2][:scene.n] + sol.x[1:2 * scene.n:2]
    harmonic = scene.laws.normal == "harmonic"
    floor = [k[p] / (scene.radius[p] ** 2 if harmonic else 1.0) * (scene.radius[p] - y[p]) / unit
             for p in (int(scene.bottom[c]) for c in particles)]
    return float(np.prod(floor) ** (1.0 / len(floor)))


def resolved_gradient(scene, k, friction, state, particles, unit) -> np.ndarray:
    """dO/dk_p by central differences of the sticking state re-solved here, springs held."""
    touching = _touching(scene, k, friction, state)
    fd = np.empty(scene.n)
    for p in range(scene.n):
        h = 1e-5 * k[p]
        up, down = k.copy(), k.copy()
        up[p] += h
        down[p] -= h
        fd[p] = (_resolved_objective(scene, up, friction, state, touching, particles, unit)
                 - _resolved_objective(scene, down, friction, state, touching, particles, unit)) / (2 * h)
    return fd


def _check_against_resolves(text: str, genome: str, particles=(1,), loads=None):
    cfg = parse_config(text)
    scene = composed_scene_from_config(cfg)
    friction = cfg.scene.friction.law()
    g = np.array([int(c) for c in genome])
    k = scene.stiffness(g).astype(float)
    run = cf.relax(scene, k, friction, loads, ramp_steps=200, tol=1e-12)
    assert run.converged and run.stages[-1].sliding == 0
    spec = ObjectiveSpec("F", "force", tuple(particles))
    s = composed_frictional_sensitivity(run, spec)
    assert not s.reason, s.reason
    state = run.stages[-1].state
    touching = _touching(scene, k, friction, state)
    fd = resolved_gradient(scene, k, friction, state, particles, run.force_unit)
    # the value itself: this file's floor force at the state
    value = _resolved_objective(scene, k, friction, state, touching, particles, run.force_unit)
    assert abs(s.value - value) < 1e-9 * value
    err = np.abs(s.dk - fd).max() / np.abs(fd).max()
    assert err < 1e-6, (err, s.dk, fd)
    return err, s


def test_sticking_derivative_in_a_box_is_central_differences_of_the_resolved_state():
    """rows 3, 2, 3 closed 0.02 D in a box, linear law, mu = 0.3: every contact sticks; dO/dk_p of
    particle 2's floor force (k_soft D) against central differences of the sticking state re-solved
    by scipy with this file's forces (measured 3e-9 of the largest)."""
    err, s = _check_against_resolves(_text("linear", "walls", "fixed"), "01010101")
    assert s.load is None and s.units == "k_soft D"


def test_sticking_derivative_under_a_load_ramp_on_a_disk_file(tmp_path):
    """The 12-disk file under a free top ramped 0.01-0.03, linear law, mu = 0.3: the ramp's last
    state sticks everywhere (its first stage had 10 sliding contacts); dO/dk_p of the first disk's
    floor force (over F_i; the side walls' friction carries the rest) against re-solves with the
    top wall free."""
    (tmp_path / "p12.csv").write_text(P12)
    cfg = parse_config(_text("linear", "walls", "load", disks=tmp_path / "p12.csv"))
    err, s = _check_against_resolves(_text("linear", "walls", "load", disks=tmp_path / "p12.csv"), "111111110110",
                                     (0,), cfg.scene.loads())
    assert s.load == pytest.approx(0.03) and s.units == "F_i"


def test_sticking_derivative_under_a_periodic_x(tmp_path):
    """The 12-disk file in a periodic box closed 0.02 D, harmonic law: the minimum image and the
    walls' springs holding the period's shift."""
    (tmp_path / "p12.csv").write_text(P12)
    _check_against_resolves(_text("harmonic", "periodic", "fixed", disks=tmp_path / "p12.csv"), "111000000111")


def test_at_mu_zero_the_derivative_is_the_frictionless_composed_adjoint():
    """mu = mu_wall = 0: no spring, no turn; the md state is the composed static state and the
    derivative the frictionless composed adjoint's (granforce.design.sensitivity.composed)."""
    from granforce.dem.composed.static import static_state
    from granforce.design.sensitivity.composed import composed_sensitivity

    cfg = parse_config(_text("harmonic", "walls", "fixed", friction="{mu: 0.0, mu_wall: 0.0, tangential: "
                             "linear_history}"))
    scene = composed_scene_from_config(cfg)
    k = scene.stiffness(np.array([0, 1, 1, 0, 1, 0, 0, 1])).astype(float)
    spec = ObjectiveSpec("F", "force", (1,))
    s = composed_frictional_sensitivity(cf.relax(scene, k, cfg.scene.friction.law(), tol=1e-13), spec)
    ref = composed_sensitivity(scene, static_state(scene, k), k, spec)
    assert not s.reason and abs(s.value - ref.value) < 1e-9 * ref.value
    assert np.abs(s.dk - ref.dk).max() < 1e-6 * np.abs(ref.dk).max()


def test_sensitivity_command_and_its_refusals(tmp_path, capsys):
    """The command's derivative is the module's; a state with sliding contacts is refused in one
    line that counts them (exit 2), and so is a slope objective."""
    (tmp_path / "p12.csv").write_text(P12)
    box = tmp_path / "box.yaml"
    box.write_text(_text("linear", "walls", "fixed"))
    capsys.readouterr()
    assert run_cli(["sensitivity", str(box), "--genome", "01010101", "--json"]) == 0
    out = json.loads(capsys.readouterr().out)
    assert out["units"] == "k_soft D" and out["sliding"] == 0 and out["objective"] == "O0"
    assert all(v is not None for v in out["dk"])
    slides = tmp_path / "slides.yaml"
    slides.write_text(_text("linear", "walls", "load", disks=tmp_path / "p12.csv",
                            friction="{mu: 0.1, tangential: linear_history}", tol=1e-8))
    capsys.readouterr()
    assert run_cli(["sensitivity", str(slides), "--genome", "111000000111", "--json"]) == 2
    err = capsys.readouterr().err.strip()
    assert len(err.splitlines()) == 1 and "contacts slide at the final state (F_i = 0.03)" in err
    slope = tmp_path / "slope.yaml"
    slope.write_text(_text("harmonic", "walls", "load",
                           objectives="  - {name: S, kind: slope, particles: [1], loads: [0.01, 0.03]}\n"))
    assert run_cli(["sensitivity", str(slope), "--genome", "01010101"]) == 2
    assert len(capsys.readouterr().err.strip().splitlines()) == 1


# ---- the searches ------------------------------------------------------------------------------

SLOPE = "  - {name: S, kind: slope, particles: [1, 3], loads: [0.01, 0.03]}\n"


def _own_slope(scene, friction, genome, loads, particles):
    """d F_o / d F_i of a pattern, relaxed by cf.relax and fitted here."""
    run = cf.relax(scene, scene.stiffness(genome), friction, loads, ramp_steps=200, tol=1e-10)
    if not run.converged:
        return np.nan
    x = np.array([s.load for s in run.stages])
    return float(np.mean([np.polyfit(x, np.array([s.floor[p] for s in run.stages]) * x, 1)[0]
                          for p in particles]))


def test_random_search_best_is_the_best_of_its_patterns_relaxed_one_by_one(tmp_path, capsys):
    """random-search --n 6 of a slope under a load ramp (rows 3, 2, 3, harmonic, mu = 0.3): its
    best is the best of its six patterns (numpy's draw of the seed), each relaxed by
    granforce.dem.composed.friction.relax and its slope fitted here, and its mean theirs."""
    path = tmp_path / "rs.yaml"
    text = _text("harmonic", "walls", "load", objectives=SLOPE)
    path.write_text(text)
    capsys.readouterr()
    assert run_cli(["random-search", str(path), "--n", "6", "--seed", "3", "--json"]) == 0
    out = json.loads(capsys.readouterr().out)
    cfg = parse_config(text)
    scene = composed_scene_from_config(cfg)
    genomes = np.random.default_rng(3).integers(0, 2, size=(6, scene.n), dtype=np.uint8)
    own = [_own_slope(scene, cfg.scene.friction.law(), g, cfg.scene.loads(), (0, 2)) for g in genomes]
    best = int(np.nanargmax(own))
    assert out["best"]["genome"] == "".join(map(str, genomes[best]))
    assert out["best"]["objectives"]["S"] == pytest.approx(own[best], rel=1e-12)
    assert out["mean"]["S"] == pytest.approx(np.nanmean(own), rel=1e-12)
    assert out["not_converged"] == int(np.isnan(own).sum())


def test_evolve_is_the_same_run_for_the_same_seed(tmp_path, capsys):
    path = tmp_path / "ev.yaml"
    path.write_text(_text("harmonic", "walls", "load", objectives=SLOPE))
    runs = []
    for _ in range(2):
        capsys.readouterr()
        assert run_cli(["evolve", str(path), "--seed", "5", "--json"]) == 0
        out = json.loads(capsys.readouterr().out)
        out.pop("seconds")
        runs.append(out)
    assert runs[0] == runs[1] and runs[0]["evaluations"] > 4


@pytest.mark.parametrize("top", ["fixed", "load"])
def test_at_mu_zero_the_values_are_the_frictionless_composed_searches(top):
    """A force objective (k_soft D in a box, over F_i under a load) and a count at mu = 0: the
    frictional problem's values of eight patterns are the frictionless composed problem's (its
    static solver), to the md tolerance."""
    from granforce.config.build import problem_from_config

    load = "0.02"
    plain = _text("linear", "walls", top, friction=None, load=load, objectives=FORCE)
    cfg = _with_force(_text("linear", "walls", top, friction="{mu: 0.0, mu_wall: 0.0, tangential: linear_history}",
                            load=load, tol=1e-12), plain)
    fr = problem_from_config(cfg, what="random-search")
    ref = problem_from_config(parse_config(plain), what="random-search")
    genomes = np.random.default_rng(0).integers(0, 2, size=(8, 8), dtype=np.uint8)
    got, ok = fr.evaluator(genomes)
    want, ok_ref = ref.evaluator(genomes)
    assert ok.all() and ok_ref.all()
    assert np.abs(got[:, 0] - want[:, 0]).max() < 1e-8 * np.abs(want[:, 0]).max(), (got, want)
    assert np.array_equal(got[:, 1], want[:, 1])


def test_force_objectives_in_a_box_and_the_excluded_patterns():
    """mu = 0.3 in a box: the force objective of each pattern is its relaxation's final floor force
    (simulate's, k_soft D); patterns whose relaxation does not converge (kt_ratio 4: md's step is too
    long for the springs) are excluded as NOT_CONVERGED and flagged."""
    from granforce.config.build import problem_from_config
    from granforce.design.problems.plain import NOT_CONVERGED
    from granforce.pipeline.evolve import random_search

    plain = _text("linear", "walls", "fixed", friction=None, objectives=FORCE)
    cfg = _with_force(_text("linear", "walls", "fixed"), plain)
    prob = problem_from_config(cfg, what="random-search")
    genomes = np.random.default_rng(1).integers(0, 2, size=(4, 8), dtype=np.uint8)
    values, ok = prob.evaluator(genomes)
    for g, v in zip(genomes, values):
        run = cf.relax(prob.scene, prob.scene.stiffness(g), prob.friction, tol=1e-10)
        assert v[0] == pytest.approx(run.stages[-1].floor[1], rel=1e-12)
        assert v[1] == (g == 0).sum()
    summary = random_search(cfg, "", 2, 5)
    assert summary.best["objectives"]["F"] == pytest.approx(np.nanmax(summary.values[:, 0]), rel=0)
    stiff = _with_force(_text("harmonic", "walls", "load", load="0.02",
                              friction="{mu: 0.3, tangential: linear_history, kt_ratio: 4.0}"),
                        _text("harmonic", "walls", "load", friction=None, load="0.02", objectives=FORCE))
    bad = problem_from_config(stiff, what="random-search")
    values, ok = bad.evaluator(genomes[:2])
    assert not ok.any() and np.isnan(values).all()
    assert all(bad.reasons[g.tobytes()] == NOT_CONVERGED for g in genomes[:2])


def test_the_searches_refuse_in_one_line(tmp_path, capsys):
    """--algorithm gradient (the frictionless adjoint's design), the quasi-static ramp and an
    ensemble are refused on a composed frictional scene, each in one line (exit 2)."""
    path = tmp_path / "g.yaml"
    path.write_text(_text("harmonic", "walls", "load", objectives=SLOPE))
    for args in (["evolve", str(path), "--algorithm", "gradient", "--json"],):
        capsys.readouterr()
        assert run_cli(args) == 2
        assert len(capsys.readouterr().err.strip().splitlines()) == 1
    qs = tmp_path / "qs.yaml"
    qs.write_text(_text("harmonic", "walls", "load", objectives=SLOPE).replace("  ramp_steps: 200\n",
                                                                               "  ramp_steps: 200\n  ramp_solver: "
                                                                               "quasistatic\n"))
    capsys.readouterr()
    assert run_cli(["random-search", str(qs), "--n", "2", "--json"]) == 2
    err = capsys.readouterr().err.strip()
    assert len(err.splitlines()) == 1 and "ramp_solver" in err
