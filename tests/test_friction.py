"""Friction (granforce.dem.laws.friction, frictional_md, granforce.dem.friction.ramp) against numbers from outside
the code: the frictionless solvers and the published values at mu = 0, closed forms for a
sheared contact (Mindlin stiffness, the Coulomb cap, the hysteresis loop's area) and for a disk
on a floor under tilted gravity (rolling at 2/3 g sin(theta), or slipping), and the energy
balance of the damped dynamics."""
from __future__ import annotations

import numpy as np
import pytest

import granforce
from granforce.dem.laws.friction import Friction
from granforce.dem.friction.md import advance, contact_forces, inertia, start_state
from granforce.dem.relax.md import md_timestep
from granforce.dem.scene import Scene, paper_scene
from granforce.dem.status import CONVERGED, MAX_STEPS
from granforce.design.objectives import evaluate, paper_objectives
from granforce.dem.friction.ramp import bottom_forces, frictional_ramp
from tests.conftest import MULTI_EQUILIBRIUM, read_published

SPECS = {s.name: s for s in paper_objectives()}
NO_FRICTION = Friction(mu=0.0, mu_wall=0.0)


def _relax(scene, genome, friction, tol=1e-12):
    k = scene.stiffness(np.frombuffer(genome.encode(), np.uint8) - 48).astype(float)
    state = start_state(scene, k, friction, scene.load)
    status, steps, res = advance(scene, k, friction, state, scene.load, 0, md_timestep(scene.k_ratio),
                                 tol * scene.f_in, 2_000_000)
    assert status == CONVERGED, (status, res)
    return state, k


# ---- mu = 0 is the frictionless model -----------------------------------------------------------

@pytest.mark.parametrize("name,row,genome", MULTI_EQUILIBRIUM)
def test_without_friction_the_published_multistable_patterns_reach_the_published_state(name, row, genome):
    scene = paper_scene()
    genomes, published = read_published(name)
    state, k = _relax(scene, genome, NO_FRICTION)
    forces = bottom_forces(scene, k, state.q)
    value = evaluate([SPECS[name]], np.array([list(map(int, genome))], np.uint8), forces[None, :])[0, 0]
    assert abs(value - published[row]) < 2e-8
    # and the same state as the frictionless md, to round-off (its own kernel, the paper's protocol)
    md = granforce.solve(scene, [genome], granforce.SolverSettings(method="md"))
    np.testing.assert_allclose(state.q, md.q[0], rtol=0, atol=1e-9)
    assert np.abs(state.w).max() < 1e-14    # nothing turns a frictionless disk


def test_without_friction_the_ramp_is_the_quasi_static_sweep():
    from granforce.design.evaluate import sweep_load

    scene = paper_scene(0.005)
    loads = np.round(np.arange(1, 13) * 0.005, 10)   # up to 0.06, below C*'s rearrangement at 0.065-0.08
    ramp = frictional_ramp(scene, "00100011001010100110001", NO_FRICTION, loads, ramp_steps=200, tol=1e-11)
    sweep = sweep_load(scene, "00100011001010100110001", loads, granforce.SolverSettings(tol=1e-11))
    assert ramp.converged.all() and sweep.converged.all() and not ramp.rearranged.any()
    np.testing.assert_allclose(ramp.forces, sweep.forces, rtol=0, atol=1e-9)
    assert (ramp.sliding == 0).all()


# ---- one contact, sheared: Mindlin stiffness, the Coulomb cap, the hysteresis loop ---------------

def _shear_path(friction, overlap, k, path):
    """Disk 1 carried around disk 0 (at (5, 5), far from every wall) at a fixed overlap,
    through the arc lengths ``path`` (from 0), without turning: the normal force stays the
    same and the whole motion is tangential. Returns the tangential force on disk 0 along
    t = z x n and its torque, after each move."""
    r0 = 1.0 - overlap
    centre = np.array([5.0, 5.0])
    q = np.array([5.0, 5.0, 5.0 + r0, 5.0, 100.0])
    radius = np.full(2, 0.5)
    pairs = np.array([[0, 1]], np.int64)
    xi = np.zeros(1)
    xiw = np.zeros((2, 4))
    fext = np.zeros(5)
    f = np.empty(5)
    tau = np.empty(2)
    forces, torques = [], []
    for s in path:
        phi = s / r0
        new = centre + r0 * np.array([np.cos(phi), np.sin(phi)])
        vh = np.zeros(5)
        vh[2:4] = new - q[2:4]      # over dt = 1
        q[2:4] = new
        contact_forces(q, vh, np.zeros(2), k, radius, np.ones(2, bool), pairs, 1, 1000.0, fext, friction.mu,
                       friction.mu_wall, friction.kt_ratio, friction.mindlin, xi, xiw, 1.0, f, tau)
        t = np.array([-np.sin(phi), np.cos(phi)])
        forces.append(f[0:2] @ t)
        torques.append(tau[0])
    return np.array(forces), np.array(torques)


@pytest.mark.parametrize("tangential", ["mindlin", "linear_history"])
def test_a_sheared_contact_grows_with_its_stiffness_and_stops_at_mu_fn(tangential):
    d, mu, kt_ratio = 0.02, 0.3, 0.8
    k = np.array([1.0, 3.0])
    k_eff, r_eff = 0.75, 0.25
    fn = k_eff * np.sqrt(r_eff) * d ** 1.5
    kt = kt_ratio * k_eff * (np.sqrt(r_eff * d) if tangential == "mindlin" else 1.0)
    friction = Friction(mu=mu, mu_wall=0.0, tangential=tangential, kt_ratio=kt_ratio)
    s_c = mu * fn / kt
    path = np.linspace(0, 3 * s_c, 301)[1:]
    ft, torque = _shear_path(friction, d, k, path)
    # disk 1 drags disk 0 along +y: the spring pulls it that way
    stick = path < 0.99 * s_c
    np.testing.assert_allclose(ft[stick], kt * path[stick], rtol=1e-6)
    np.testing.assert_allclose(ft[path > 1.01 * s_c], mu * fn, rtol=1e-9)
    # the force acts at R - d/2 from the centre
    np.testing.assert_allclose(torque[stick], (0.5 - d / 2) * ft[stick], rtol=1e-12)


def test_a_shear_cycle_dissipates_the_parallelogram_of_coulomb_friction():
    d, mu = 0.02, 0.4
    k = np.array([1.0, 1.0])
    friction = Friction(mu=mu, mu_wall=0.0, tangential="linear_history", kt_ratio=1.0)
    fn = 0.5 * np.sqrt(0.25) * d ** 1.5
    kt = 0.5
    s_c = mu * fn / kt
    s0 = 4 * s_c
    m = 4000
    path = np.concatenate([np.linspace(0, s0, m), np.linspace(s0, -s0, 2 * m), np.linspace(-s0, s0, 2 * m)])
    ft, _ = _shear_path(friction, d, k, path)
    # the loop from the first +s0 back to +s0: what carries disk 1 round pushes with +ft along t,
    # so it puts in int ft ds, and over a closed loop the contact dissipates all of it
    loop = slice(m - 1, None)
    work_in = np.trapezoid(ft[loop], path[loop])
    assert work_in == pytest.approx(4 * mu * fn * (s0 - s_c), rel=2e-3)
    assert np.abs(ft).max() <= mu * fn * (1 + 1e-12)
    # without friction nothing is dissipated
    ft0, _ = _shear_path(Friction(mu=0.0, mu_wall=0.0), d, k, path)
    assert np.abs(ft0).max() < 1e-12


# ---- a disk on a floor under tilted gravity: it rolls, or it slips --------------------------------

def _disk_on_floor(g: float, theta: float):
    """One soft disk resting on the floor of a wide box, pressed to its static overlap, gravity
    g tilted by theta (a point load on the disk); the top wall far above, unloaded."""
    rows = (1,)
    radius = np.array([0.5])
    d0 = (g * np.cos(theta) / (1.0 * np.sqrt(0.5))) ** (2 / 3)
    q0 = np.array([50.0, 0.5 - d0, 100.0])
    mass = np.ones(3)
    points = np.array([[g * np.sin(theta), -g * np.cos(theta)]])
    return Scene(rows, radius, q0, mass, np.ones(1, bool), 100.0, 1.0, 0.0, np.arange(1), points)


@pytest.mark.parametrize("mu,rolls", [(0.3, True), (0.2, True), (0.08, False), (0.0, False)])
def test_a_disk_on_a_tilted_floor_rolls_at_two_thirds_g_sin_theta_or_slips(mu, rolls):
    g, theta = 1e-4, np.radians(25.0)
    assert (mu >= np.tan(theta) / 3) == rolls
    scene = _disk_on_floor(g, theta)
    friction = Friction(mu=mu, mu_wall=mu)
    k = np.ones(1)
    state = start_state(scene, k, friction, 0.0)
    dt = md_timestep(1.0)
    steps = 3000
    status, used, _ = advance(scene, k, friction, state, 0.0, 0, dt, 0.0, steps, drag=0.0)
    assert (status, used) == (MAX_STEPS, steps)
    t = steps * dt
    a = 2 * (state.q[0] - 50.0) / t ** 2
    expected = 2 / 3 * g * np.sin(theta) if rolls else g * (np.sin(theta) - mu * np.cos(theta))
    assert a == pytest.approx(expected, rel=2e-3)
    if rolls:
        # rolling without slipping: the rim's speed is the centre's (omega negative: clockwise),
        # up to the stuck spring's own undamped oscillation (stretch ~ m a / 2 k_t, at
        # sqrt(3 k_t / m): about 6e-5 against 0.027)
        assert -state.w[0] * 0.5 == pytest.approx(state.v[0], rel=5e-3)
    else:
        assert -state.w[0] * 0.5 < 0.99 * state.v[0]
    np.testing.assert_allclose(inertia(scene), [0.125])


# ---- the damped dynamics never makes energy ------------------------------------------------------

def _energy(scene, k, friction, state):
    """Kinetic, rotational, normal (2/5 F d), spring (k_t xi^2 / 2, linear springs) and load
    (-fext . q) energy of a state."""
    from granforce.dem.laws.friction import tangential_stiffness

    n = scene.n
    q = state.q
    e = 0.5 * np.sum(scene.mass * state.v ** 2) + 0.5 * np.sum(inertia(scene) * state.w ** 2) - state.fext @ q
    for c in range(int(state.counts[0])):
        i, j = state.pairs[c]
        s = scene.radius[i] + scene.radius[j]
        r = np.hypot(q[2 * j] - q[2 * i], q[2 * j + 1] - q[2 * i + 1])
        if r < s:
            d = s - r
            k_eff = k[i] * k[j] / (k[i] + k[j])
            r_eff = scene.radius[i] * scene.radius[j] / s
            e += 0.4 * k_eff * np.sqrt(r_eff) * d ** 2.5
            e += 0.5 * tangential_stiffness(friction.kt_ratio, k_eff, r_eff, d, False) * state.xi[c] ** 2
    x, y, ri = q[0:2 * n:2], q[1:2 * n:2], scene.radius
    gaps = np.stack([ri - x, x + ri - scene.width, ri - y, y + ri - q[2 * n]], axis=1)
    for i in range(n):
        for w in range(4):
            d = gaps[i, w]
            if d > 0:
                e += 0.4 * k[i] * np.sqrt(ri[i]) * d ** 2.5 + 0.5 * friction.kt_ratio * k[i] * state.xiw[i, w] ** 2
    return e


def test_the_energy_of_a_frictional_relaxation_only_falls():
    scene = paper_scene(0.01)
    genome = "00100011001010100110001"
    k = scene.stiffness(np.frombuffer(genome.encode(), np.uint8) - 48).astype(float)
    friction = Friction(mu=0.3, mu_wall=0.3, tangential="linear_history")
    state = start_state(scene, k, friction, scene.load)
    dt = md_timestep(scene.k_ratio)
    energies = [_energy(scene, k, friction, state)]
    for _ in range(40):
        status, _, _ = advance(scene, k, friction, state, scene.load, 0, dt, 1e-12 * scene.f_in, 100)
        energies.append(_energy(scene, k, friction, state))
        if status == CONVERGED:
            break
    drops = -np.diff(energies)
    scale = energies[0] - energies[-1]
    assert scale > 0
    # velocity Verlet's energy wobbles by O(dt^2); 100 damped steps dissipate far more
    assert drops.min() > -1e-6 * scale, drops.min() / scale
    # friction dissipates: it ends higher than the frictionless state would, never lower than
    # the energy the drag alone could have taken (the same start, mu = 0)
    state0 = start_state(scene, k, NO_FRICTION, scene.load)
    advance(scene, k, NO_FRICTION, state0, scene.load, 0, dt, 1e-12 * scene.f_in, 2_000_000)
    assert _energy(scene, k, friction, state) >= _energy(scene, k, NO_FRICTION, state0) - 1e-15


# ---- the protocol: loading, unloading, reloading --------------------------------------------------

def test_unloading_is_not_loading_backwards_with_friction_and_is_without():
    scene = paper_scene(0.005)
    genome = "10101110100011111101111"   # Random 1 of Fig. 4
    up = list(np.round(np.arange(1, 9) * 0.005, 10))
    loads = up + up[-2::-1] + up[1:]
    for mu in (0.0, 0.3):
        ramp = frictional_ramp(scene, genome, Friction(mu=mu, mu_wall=mu), loads, ramp_steps=300, tol=1e-11)
        assert ramp.converged.all() and not ramp.rearranged.any()
        m = len(up)
        loading, unloading, reloading = ramp.forces[:m], ramp.forces[m - 1:2 * m - 1][::-1], ramp.forces[2 * m - 2:]
        gap = np.abs(loading - unloading).max()
        if mu == 0.0:
            assert gap < 1e-8          # frictionless: a state of the load alone
        else:
            assert gap > 1e-3          # the springs remember the path: hysteresis
            # reloading returns to the first loading's state at the largest load
            np.testing.assert_allclose(reloading[-1], loading[-1], atol=5e-3)


def test_bad_friction_is_refused():
    with pytest.raises(ValueError, match="mu -0.1"):
        Friction(mu=-0.1)
    with pytest.raises(ValueError, match="tangential 'coulomb'"):
        Friction(tangential="coulomb")
    with pytest.raises(ValueError, match="kt_ratio 0"):
        Friction(kt_ratio=0)


# ---- the command ---------------------------------------------------------------------------------

def _config(tmp_path, body: str):
    path = tmp_path / "case.yaml"
    path.write_text(body)
    return str(path)


def test_simulate_runs_the_ramp_of_a_friction_scene(tmp_path, capsys):
    import json

    import h5py

    from tests.conftest import run_cli

    cfg = _config(tmp_path, "scene:\n  load: {start: 0.005, stop: 0.02, count: 4}\n  ramp_steps: 200\n"
                            "  friction: {mu: 0.3}\nsolver: {method: md, tol: 1.0e-9}\n")
    out = tmp_path / "ramp.h5"
    assert run_cli(["simulate", cfg, "--genome", "C*", "--json", "--out", str(out)]) == 0
    payload = json.loads(capsys.readouterr().out)
    scene = paper_scene(0.005)
    ramp = frictional_ramp(scene, "00100011001010100110001", Friction(0.3, 0.3), [0.005, 0.01, 0.015, 0.02],
                           ramp_steps=200, tol=1e-9)
    np.testing.assert_array_equal(payload["forces"], ramp.forces)   # the same seedless path, to the bit
    assert payload["friction"] == {"mu": 0.3, "mu_wall": 0.3, "tangential": "mindlin", "kt_ratio": 1.0}
    assert payload["n_converged"] == 4 and payload["first_rearranged"] is None
    # C* is mirror symmetric: so are its forces, with friction too
    f = np.array(payload["forces"])
    np.testing.assert_allclose(f, f[:, ::-1], atol=1e-12)
    with h5py.File(out) as h5:
        assert h5.attrs["kind"] == "simulate-ramp"
        assert json.loads(h5.attrs["friction"])["mu"] == 0.3
        np.testing.assert_array_equal(h5["forces"][()], ramp.forces)
        assert "friction" in h5.attrs["config_yaml"]


@pytest.mark.parametrize("body,message", [
    ("scene:\n  friction: {mu: -0.5}\n", "key 'scene.friction.mu': expected a number >= 0.0, got -0.5"),
    ("scene:\n  friction: {tangential: coulomb}\n",
     "key 'scene.friction.tangential': expected one of mindlin or linear_history, got 'coulomb'"),
    ("scene:\n  friction: {mu: true}\n", "key 'scene.friction.mu': expected a number, got true"),
    ("scene:\n  friction: {mu: .nan}\n", "key 'scene.friction.mu': expected a finite number, got nan"),
    ("scene:\n  friction: {kt: 1}\n", "unknown key 'scene.friction.kt'"),
    ("scene:\n  ramp_steps: 10\n", "key 'scene': ramp_steps sets the frictional ramp; it needs scene.friction "
                                   "(a frictionless sweep is quasi-static, docs/solver.md)"),
    ("scene:\n  friction: {mu: 0.3}\nsolver: {method: newton}\n",
     "key 'solver.method': a friction scene is relaxed by md (its states depend on the path), got 'newton'"),
])
def test_bad_friction_input_gives_one_line(tmp_path, capsys, body, message):
    from tests.conftest import run_cli

    cfg = _config(tmp_path, body)
    assert run_cli(["simulate", cfg, "--genome", "C*", "--out", str(tmp_path / "x.h5")]) == 2
    err = capsys.readouterr().err.strip()
    assert err == f"granforce: error: {cfg}: {message}"
    assert not (tmp_path / "x.h5").exists()


def test_a_frictionless_command_refuses_a_friction_scene(tmp_path, capsys):
    from tests.conftest import run_cli

    cfg = _config(tmp_path, "scene:\n  load: 0.05\n  friction: {mu: 0.3}\nsolver: {method: md}\n")
    assert run_cli(["bench", cfg]) == 2
    assert capsys.readouterr().err.strip() == (
        f"granforce: error: {cfg}: key 'scene.friction': bench does not use it; it is used by simulate, compare "
        "--config, fit-friction, evolve, random-search, enumerate, sensitivity, export, thermal and switch")
