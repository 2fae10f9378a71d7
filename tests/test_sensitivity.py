"""dO/dk_p by the adjoint against central finite differences of tightly converged solves, on the
paper's scene and on a 410-disk lattice, and the mirror symmetry of a symmetric pattern."""
from __future__ import annotations

import json
from dataclasses import replace

import numpy as np
import pytest

import granforce
from granforce.dem.static.adjoint import quantity_gradient, sensitivity, state_contacts
from granforce.dem.scene import lattice_scene
from granforce.dem.solve import SolverSettings, solve_stiffness
from granforce.design.objectives import ObjectiveSpec, paper_objectives
from granforce.genome import mirror_permutation

C_STAR = "00100011001010100110001"
# a plain Newton from the equilibrium itself, to 1e-13 F_i: each step of the difference lands
# on the neighbouring equilibrium of the same contact network
NEAR = SolverSettings(method="static", tol=1e-13, probe=False, max_newton=200)


def _value(scene, spec, k, settings=NEAR):
    r = solve_stiffness(scene, k[None, :], settings)
    assert r.converged[0], r.reason(0)
    return quantity_gradient(spec, scene, state_contacts(scene, k, r.q[0]), scene.f_in).value


def _finite_difference(scene, spec, k, p, settings=NEAR):
    """Central differences at h and h/2 (relative to k_p), Richardson-extrapolated: O(h^4)."""
    def central(h):
        e = np.zeros(k.size)
        e[p] = h * k[p]
        return (_value(scene, spec, k + e, settings) - _value(scene, spec, k - e, settings)) / (2 * h * k[p])

    return (4 * central(5e-4) - central(1e-3)) / 3


def _state(scene, genome):
    r = granforce.solve(scene, [genome] if isinstance(genome, str) else genome[None, :])
    assert r.converged[0]
    return scene.stiffness(r.genomes[0]).astype(float), r.q[0]


SPECS = paper_objectives() + [
    ObjectiveSpec("S12_sum", "contact", (11,), maximize=False, measure="sum"),
    ObjectiveSpec("S3_max", "contact", (2,), maximize=False, measure="max"),
    ObjectiveSpec("left", "force", (9,), wall="left"),
]


@pytest.mark.parametrize("spec", SPECS, ids=[s.name for s in SPECS])
def test_paper_scene_adjoint_against_finite_differences(spec):
    scene = granforce.paper_scene()
    k, q = _state(scene, C_STAR)
    s = sensitivity(scene, k, q, spec)
    assert not s.reason and not s.near_opening
    near = replace(scene, q0=q.copy())
    for p in range(scene.n):
        fd = _finite_difference(near, spec, k, p)
        assert s.dk[p] == pytest.approx(fd, rel=1e-5, abs=1e-10), (spec.name, p + 1)


def test_a_mirror_symmetric_pattern_has_mirror_symmetric_sensitivities():
    scene = granforce.paper_scene()
    k, q = _state(scene, C_STAR)     # C* is its own mirror image
    perm = mirror_permutation(scene.rows)
    s = sensitivity(scene, k, q, paper_objectives()[0])
    np.testing.assert_allclose(s.dk[perm], s.dk, rtol=1e-7, atol=1e-12)


def test_410_disks_adjoint_against_finite_differences():
    scene = lattice_scene(rows=[20, 19] * 10 + [20], load=0.04)
    rng = np.random.default_rng(1)
    genome = rng.integers(0, 2, scene.n).astype(np.uint8)
    k, q = _state(scene, genome)
    near = replace(scene, q0=q.copy())
    for spec in (ObjectiveSpec("S_centre", "contact", (scene.n // 2,), maximize=False, measure="sum"),
                 ObjectiveSpec("F_11", "force", (10,))):
        s = sensitivity(scene, k, q, spec)
        assert not s.reason
        for p in rng.choice(scene.n, 10, replace=False):
            # 1e-13 F_i is round-off for 410 disks (0.04 F_i each); 1e-12 leaves the difference
            # within 1e-6 of its value
            fd = _finite_difference(near, spec, k, p, replace(NEAR, tol=1e-12))
            assert s.dk[p] == pytest.approx(fd, rel=1e-5), (spec.name, p + 1)


def test_a_disk_held_by_a_single_contact_is_pinned_not_a_singular_hessian(tmp_path):
    """pack --n 150 --seed 6 jams with one disk (128, 0-based) touching a single neighbour. That
    contact carries no force in equilibrium, but the disk turns about it at no cost: a zero mode
    that made every derivative NaN (and the gradient design move at random on pack scenes). The
    disk is pinned like a rattler: its own dk is NaN with the reason, every other one agrees with
    central differences."""
    from granforce.config import parse_config, scene_from_config
    from granforce.dem.pack import pack, write_packing

    path = tmp_path / "p150.csv"
    p = pack(150, 6)
    write_packing(path, p, 6, None)
    scene = scene_from_config(parse_config(f"scene:\n  disks: {path}\n  load: {p.load!r}\n", str(path)))
    r = granforce.solve(scene, "0" * scene.n, SolverSettings(tol=1e-12))
    assert r.converged[0]
    k, q = np.ones(scene.n), r.q[0]
    sc = state_contacts(scene, k, q)
    held = np.flatnonzero(np.bincount(np.r_[sc.i, sc.j[sc.j >= 0]], minlength=scene.n) == 1)
    assert held.tolist() == [128]
    near = replace(scene, q0=q.copy())
    rng = np.random.default_rng(2)
    for spec in (ObjectiveSpec("S_centre", "contact", (75,), maximize=False, measure="sum"),
                 ObjectiveSpec("F_5", "force", (4,))):
        s = sensitivity(scene, k, q, spec)
        assert not s.reason and np.isnan(s.dk[128]) and "single contact" in s.reasons[128]
        assert np.isfinite(np.delete(s.dk, 128)).all()
        neighbour = int(sc.j[sc.i == 128][0] if (sc.i == 128).any() else sc.i[sc.j == 128][0])
        for p_ in np.r_[neighbour, rng.choice(np.delete(np.arange(scene.n), 128), 8, replace=False)]:
            fd = _finite_difference(near, spec, k, p_, replace(NEAR, tol=1e-12))
            assert s.dk[p_] == pytest.approx(fd, rel=1e-5, abs=1e-9), (spec.name, p_ + 1)


def test_the_command_reports_reasons_where_there_is_no_number(tmp_path, capsys):
    from granforce.cli.app import main

    def run(args):
        with pytest.raises(SystemExit) as exc:
            main(args)
        return exc.value.code

    assert run(["sensitivity", "configs/feasibility.yaml", "--genome", "C*", "--json"]) == 0
    p = json.loads(capsys.readouterr().out)
    assert p["objective"] == "O0" and len(p["dk"]) == 23 and p["value"] == pytest.approx(0.4753476990, abs=2e-8)
    # the shield's particle 12 has two contacts of the same force in the symmetric C*: the largest
    # of them has no derivative there
    assert run(["sensitivity", "configs/shield.yaml", "--genome", "C*", "--json"]) == 0
    p = json.loads(capsys.readouterr().out)
    assert p["dk"] == [None] * 23 and p["reason"] == "two contacts of particle 12 tie for its largest force"
    cfg = tmp_path / "count.yaml"
    cfg.write_text("objectives:\n  - {name: soft, kind: count, of: soft}\n")
    assert run(["sensitivity", str(cfg), "--genome", "C*", "--json"]) == 0
    p = json.loads(capsys.readouterr().out)
    assert p["reason"] == "a count does not change with a modulus until a particle flips"
    assert run(["sensitivity", "configs/feasibility.yaml", "--genome", "C*", "--objective", "O9"]) == 2
    assert capsys.readouterr().err == "granforce: error: --objective 'O9': configs/feasibility.yaml has objectives O0\n"


def test_a_singular_hessian_is_a_reason_not_a_crash(scene, monkeypatch):
    """A state with a zero mode (found by the gradient design: a disk held by a single contact
    under a point press) has no first-order derivative. SuperLU calls such a matrix exactly
    singular; the answer is every dk NaN with the reason, as for any other state without one.
    The zero mode is made here by zeroing one particle's rows and columns of C*'s Hessian."""
    import granforce.dem.static.adjoint as adjoint

    k, q = _state(scene, C_STAR)
    real = adjoint.hessian

    def with_zero_mode(scene_, k_, q_):
        h = real(scene_, k_, q_).tolil()
        h[4, :] = 0.0
        h[:, 4] = 0.0
        return h.tocsr()

    spec = paper_objectives()[0]
    assert np.isfinite(sensitivity(scene, k, q, spec).dk).all()
    monkeypatch.setattr(adjoint, "hessian", with_zero_mode)
    s = sensitivity(scene, k, q, spec)
    assert np.isnan(s.dk).all() and s.value == pytest.approx(0.4753476990, abs=2e-8)
    assert s.reason.startswith("the Hessian is singular at this state")
