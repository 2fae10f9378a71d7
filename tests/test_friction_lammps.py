"""granforce's frictional DEM against LAMMPS (tests/lammps_dem.py, its own script of the same
model), on the paper's scene under the Instron ramp of configs/friction_ramp.yaml: 0.005 to 0.2
in 40 steps, each ramped over 1,000 md steps and relaxed to 1e-8 F_i.

Skipped where LAMMPS is not installed (``pip install 'granforce[lammps]'``; ``make install``
installs it). The default run is mu = 0.3 on the three Fig. 4 packings, mu = 0.1 and 0.5 on C*,
and the frictionless ramp of all three; ``-m slow`` adds the rest of the Fig. 4 grid and two
seeded random patterns at every mu.

What is asserted, per packing and mu (mu_wall = mu): every step's F_o,p / F_i of every bottom
disk within 0.01 (before the first rearrangement and after it), the slope of F_o,3 over 0.08-0.2
within 0.01, and the same steps rearranged. Without friction the two are the same md and agree
to round-off before any rearrangement (1e-6 asserted, about 1e-9 measured).

Measured (docs/solver.md, "Friction"): the frictional differences, up to 0.008 F_i and 0.008 in
a slope, come from one convention. granforce takes a disk-disk contact's slip at the lever arm
R - d/2; LAMMPS (granular_model.cpp, ``wr = radi*omegai + radj*omegaj``) takes it at the full
radius R, and only its torque at R - d/2. With LAMMPS's slip the differences fall below 5e-5.
One slow case fails on it (RANDOM_GRID below).
"""
from __future__ import annotations

import functools

import numpy as np
import pytest

from tests.conftest import fig4_packings

lammps_dem = pytest.importorskip("tests.lammps_dem")
try:
    lammps_dem.import_lammps()
except ImportError as e:
    pytest.skip(f"LAMMPS is not available: {e}", allow_module_level=True)

from granforce.dem.laws.friction import Friction  # noqa: E402
from granforce.dem.scene import paper_scene  # noqa: E402
from granforce.genome import mirror_genome  # noqa: E402
from granforce.dem.friction.ramp import frictional_ramp  # noqa: E402

LOADS = np.round(np.arange(1, 41) * 0.005, 10)   # configs/friction_ramp.yaml
RAMP_STEPS = 1000
TOL = 1e-8
FORCE_TOL = 0.01
SLOPE_TOL = 0.01


FIG4 = fig4_packings()
_rng = np.random.default_rng(20261223)
RANDOM = {f"seeded {i + 1}": "".join(map(str, _rng.integers(0, 2, 23))) for i in range(2)}


@functools.lru_cache(maxsize=None)
def _ramps(genome: str, mu: float):
    scene = paper_scene(float(LOADS[0]))
    friction = Friction(mu=mu, mu_wall=mu)
    ours = frictional_ramp(scene, genome, friction, LOADS, RAMP_STEPS, TOL)
    theirs = lammps_dem.lammps_ramp(scene, genome, friction, LOADS, RAMP_STEPS, TOL)
    return ours, theirs


def _force_gap(genome: str, ours, theirs) -> np.ndarray:
    """|F_o,p / F_i| differences, step by step. A mirror-symmetric pattern's state can break its
    symmetry under load, to the side round-off picks (C* does at mu = 0.1 from about 0.16), and
    either side is the same physics: there LAMMPS's ramp counts as its own mirror image too (the
    whole ramp one way or the other, never mixed)."""
    gap = np.abs(ours.forces - theirs.forces)
    if mirror_genome(genome, paper_scene().rows) == genome:
        mirrored = np.abs(ours.forces - theirs.forces[:, ::-1])
        if mirrored.max() < gap.max():
            return mirrored
    return gap


def _compare(genome: str, mu: float):
    ours, theirs = _ramps(genome, mu)
    assert ours.converged.all() and theirs.converged.all(), (ours.converged, theirs.converged)
    np.testing.assert_array_equal(ours.rearranged, theirs.rearranged,
                                  err_msg=f"rearranged steps: granforce {np.flatnonzero(ours.rearranged)}, "
                                          f"LAMMPS {np.flatnonzero(theirs.rearranged)}")
    assert ours.first_rearranged == theirs.first_rearranged
    gap = _force_gap(genome, ours, theirs)
    worst = int(gap.max(axis=1).argmax())
    assert gap.max() < FORCE_TOL, f"F_o,p / F_i differs by {gap.max():.4f} at F_i = {LOADS[worst]}"
    slope_ours, slope_theirs = ours.slope(2, 0.08, 0.2), theirs.slope(2, 0.08, 0.2)
    assert abs(slope_ours - slope_theirs) < SLOPE_TOL, (slope_ours, slope_theirs)
    return ours, theirs, gap


def _frictional(genome: str, mu: float):
    ours, theirs, gap = _compare(genome, mu)
    # no nudge off a saddle on either side: the same protocol (lammps_dem.lammps_ramp)
    assert not ours.buckled.any()
    # with LAMMPS's lever arms (slip at R, torque at R - d/2) the same law: before any
    # rearrangement within 5e-5 F_i (measured 2026-12-23; fix halt stops on every 10th step)
    before = ~(ours.rearranged | theirs.rearranged)
    assert gap[before].max() < 1e-3, gap[before].max()


def _frictionless(genome: str):
    ours, theirs, gap = _compare(genome, 0.0)
    np.testing.assert_array_equal(ours.buckled, theirs.buckled)
    before = ~(ours.rearranged | theirs.rearranged)
    assert gap[before].max() < 1e-6


def test_frictionless_lammps_is_granforce_md_at_the_papers_load():
    import granforce

    genome = FIG4["C*"]
    scene = paper_scene(0.01)
    theirs = lammps_dem.lammps_ramp(scene, genome, Friction(mu=0.0, mu_wall=0.0), [0.01], tol=1e-12)
    md = granforce.solve(scene, [genome], granforce.SolverSettings(method="md"))
    assert theirs.converged[0] and md.converged[0]
    np.testing.assert_allclose(theirs.forces[0], md.forces[0], rtol=0, atol=1e-6)
    np.testing.assert_allclose(theirs.q[0], md.q[0], rtol=0, atol=1e-8)


# the default run (about a minute on a quiet 2-core machine): the mu = 0.3 on the three
# packings and the whole mu range on C*; -m slow adds the rest of the grid
DEFAULT = {("C*", 0.1), ("C*", 0.3), ("C*", 0.5), ("Random 1", 0.3), ("Random 2", 0.3)}
FIG4_GRID = [pytest.param(name, mu, marks=() if (name, mu) in DEFAULT else pytest.mark.slow)
             for name in FIG4 for mu in (0.1, 0.3, 0.5)]


@pytest.mark.parametrize("name,mu", FIG4_GRID)
def test_fig4_packing_ramps_as_in_lammps(name, mu):
    _frictional(FIG4[name], mu)


@pytest.mark.parametrize("name", list(FIG4))
def test_fig4_packing_without_friction_rearranges_at_the_loads_lammps_does(name):
    _frictionless(FIG4[name])


RANDOM_GRID = [pytest.param(name, mu, marks=pytest.mark.slow) for name in RANDOM for mu in (0.1, 0.3, 0.5)]


@pytest.mark.parametrize("name,mu", RANDOM_GRID)
def test_random_pattern_ramps_as_in_lammps(name, mu):
    _frictional(RANDOM[name], mu)


@pytest.mark.slow
@pytest.mark.parametrize("name", list(RANDOM))
def test_random_pattern_without_friction_rearranges_at_the_loads_lammps_does(name):
    _frictionless(RANDOM[name])
