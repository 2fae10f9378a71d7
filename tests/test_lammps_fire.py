"""LAMMPS's FIRE as an outside reference for granforce's frictionless statics (the scale
benchmark's LAMMPS FIRE column, benchmarks/scale.py).

tests/lammps_dem.py's ``LammpsFire`` puts the scene in LAMMPS as an energy that ``minimize``
sees: ``pair_style table spline`` of the Hertz pair energy 0.4 k_eff sqrt(R_eff) d^2.5 per
soft/stiff type pair, ``fix wall/table spline`` of the wall energy 0.4 k_i sqrt(R_i) d^2.5 on the
side walls, the floor and the top face, the top face at a dummy atom's y (a degree of freedom
of the minimiser, pushed up by the walls' reaction and down by the load, whose energy load * Y
the minimiser counts), ``min_style fire`` with ``min_modify norm inf`` (pair granular and
fix wall/gran add no force under ``minimize``: a FIRE on them stops at step 1).

What is asserted, on the paper's scene (F_i = 0.01):

* the energy landscape is granforce's: at granforce md's state of C* and at a state 2e-3 D off
  it, LAMMPS's energy (``pe``: pairs, walls, load * Y) equals granforce's forces_energy within
  1e-14 (measured 2e-17 of 0.044) and every force, the top wall's included, within 1e-10 F_i
  (measured 6e-13 with the tables, 6e-15 with the exact ``law="lepton"`` expressions);
* LAMMPS FIRE from the touching lattice reaches granforce's state: for C*, C1*m and C2*, to
  granforce FIRE's own stop at 1e-8 F_i (the benchmark's), the five floor forces within 1e-6
  F_i of granforce's md at 1e-12 (measured 5e-8 on C*: the stop's own error, granforce's
  FIRE differs from md by 4e-8); to 1e-12 F_i, within 1e-10 (measured 9e-12), and C*'s F_o,3
  the certified optimum 0.4753476939 (granforce/reproduce/data/certified_enumeration.json)
  within 1e-9; the top wall's height md's within 1e-9 D;
* the tables are not what the agreement rests on: the exact ``pair_style lepton`` /
  ``fix wall/lepton`` model reaches the same floor forces within 1e-10 F_i.

Skipped where LAMMPS is not importable (``pip install 'granforce[lammps]'``). About 14 s wall on the
loaded 2-core host; a tabulated model's set-up (its five 20,001-line tables written and read) is
about 0.7 s of CPU of it, a solve a few ms, the exact lepton model's solve about 2 s.
"""
from __future__ import annotations

import functools

import numpy as np
import pytest

lammps_dem = pytest.importorskip("tests.lammps_dem")
try:
    lammps_dem.import_lammps()
except ImportError as e:
    pytest.skip(f"LAMMPS is not available: {e}", allow_module_level=True)

import granforce  # noqa: E402
from granforce.dem.forces import forces_energy, pair_constants  # noqa: E402
from granforce.dem.scene import paper_scene  # noqa: E402
from granforce.genome import parse_genome  # noqa: E402

C_STAR = "00100011001010100110001"
OPTIMA = {"C*": C_STAR, "C1*m": "10101100101010111010100", "C2*": "01010111110101100101010"}
O0_CERTIFIED = 0.4753476939   # docs/performance.md, the enumeration's certified optimum (C*)
SCENE = paper_scene()


@functools.lru_cache(maxsize=None)
def granforce_md(genome: str):
    return granforce.solve(SCENE, [genome], granforce.SolverSettings(method="md", tol=1e-12))


def granforce_energy(q, genome):
    """granforce's own energy and forces at q, every pair listed."""
    n = SCENE.n
    k = SCENE.stiffness(parse_genome(genome, n)).astype(float)
    pairs = np.array([(i, j) for i in range(n) for j in range(i + 1, n)], dtype=np.int64)
    cpair = np.zeros(len(pairs))
    pair_constants(k, SCENE.radius, pairs, len(pairs), cpair)
    f = np.zeros(SCENE.n_dof)
    e = forces_energy(np.asarray(q, float), k, SCENE.radius, SCENE.active, pairs, cpair, len(pairs), SCENE.width,
                      SCENE.fext, f)
    return e, f


@pytest.mark.parametrize("law", ["table", "lepton"])
def test_energy_and_forces_are_granforces(law):
    md = granforce_md(C_STAR)
    rng = np.random.default_rng(1)
    model = lammps_dem.LammpsFire(SCENE, C_STAR, law=law)
    try:
        for q in (md.q[0], md.q[0] + 2e-3 * rng.standard_normal(SCENE.n_dof)):
            e, f = granforce_energy(q, C_STAR)
            model.set_state(q)
            assert model.energy() == pytest.approx(e, rel=0, abs=1e-14)
            assert np.abs(model.forces() - f).max() < 1e-10 * SCENE.f_in
            np.testing.assert_allclose(model.state(), q, rtol=0, atol=1e-15)
    finally:
        model.close()


@pytest.mark.parametrize("name", list(OPTIMA))
def test_fire_reaches_md_state_at_the_benchmark_tolerance(name):
    genome = OPTIMA[name]
    md = granforce_md(genome)
    r = lammps_dem.lammps_fire(SCENE, genome, tol=1e-8)
    assert r["converged"] and r["residual"] < 1e-8
    assert r["steps"] > 100   # FIRE moved (on the granular model it stopped at step 1)
    assert np.abs(r["forces"] - md.forces[0]).max() < 1e-6


def test_fire_reaches_md_state_tightly():
    md = granforce_md(C_STAR)
    r = lammps_dem.lammps_fire(SCENE, C_STAR, tol=1e-12)
    assert r["converged"]
    assert np.abs(r["forces"] - md.forces[0]).max() < 1e-10
    assert abs(r["forces"][2] - O0_CERTIFIED) < 1e-9
    assert abs(r["q"][-1] - md.q[0][-1]) < 1e-9
    e, f = granforce_energy(r["q"], C_STAR)
    assert np.abs(f).max() < 1e-10 * SCENE.f_in   # an equilibrium in granforce's own forces
    assert r["energy"] == pytest.approx(e, rel=0, abs=1e-14)
    exact = lammps_dem.lammps_fire(SCENE, C_STAR, tol=1e-12, law="lepton")
    assert exact["converged"]
    assert np.abs(exact["forces"] - r["forces"]).max() < 1e-10
