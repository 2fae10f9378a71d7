"""LAMMPS as the outside reference (issue 24): the frictionless LAMMPS model of tests/lammps_dem.py
(``pair_style granular`` hertz with mu = 0, ``fix wall/gran`` per soft/stiff group, the free top
wall a dummy atom carrying a moving ``region plane``, ``fix viscous``, ``nve/sphere``,
``enforce2d``, ``fix halt`` on the largest force) against the paper's published values.

The protocol is the paper's: the load F_i/(k_soft D^2) = 0.01 switched on at t = 0 on the
exactly touching lattice at rest, damped md until every force (the top wall's included) is below
tol F_i (``lammps_ramp(scene, genome, mu = 0, [0.01], tol=...)``). Values are in units of F_i:
O0 = F_o,3 / F_i, O1 = (F_o,1 F_o,3 F_o,5)^(1/3) / F_i, O2 = (F_o,2 F_o,4)^(1/2) / F_i.

What is asserted, at two halt tolerances:

* tight, tol = 1e-12 F_i (the equilibrium): the published value within 9e-9 (the issue's
  figure), for C*, C1*, C2* (../shared/reference/paper_optima.csv), 50 of the 15,000 published
  values (tests/data/lammps_reference_sample.csv, every 300th row; 10 in the default run, the
  other 40 with ``-m slow``) and the five published multi-equilibrium patterns. Measured
  2026-12-23 (LAMMPS 22 Jul 2025 from PyPI): at most 3.0e-9 on the 50, 5.1e-9 on C*, 5.8e-9 on
  the multi-equilibrium pattern of case1 row 1278. That gap is the published values' own: they
  stopped at the authors' force tolerance of 1e-11 (= 1e-9 F_i here), not at the equilibrium.
  LAMMPS's five bottom forces at 1e-12 agree with granforce's md to 8e-13 F_i and with its
  Newton-polished default to 4e-11 F_i, and both differ from the published values by the same
  amounts (to 1e-11). So 9e-9 is met, and what it measures is the published values' halt error,
  not LAMMPS's.
* the authors' halt, tol = 1e-9 F_i (their 1e-11 absolute at F_i = 0.01): LAMMPS stops where
  their code stopped and gives the published value itself, within 1e-10, for the same 50 rows
  (10 by default) and the three optima (measured at most 3.4e-11 on those and on the five
  multi-equilibrium patterns): the same
  damped velocity Verlet along the same trajectory. What is left is fix halt's check on every
  10th step only; checked on every step (``-m slow``, 3x the CPU) LAMMPS stops on the published
  values to at most 2.4e-12, asserted 1e-11.
* the five multi-equilibrium patterns: the state the protocol reaches is the published one,
  none of the other stationary states that the reference README lists (all at least 7e-5 from
  the published value), a stable minimum without a nudge (lammps_ramp's Hessian test finds no
  saddle), and all five bottom forces equal granforce's md (the same protocol) to 1e-9 F_i
  (measured 4e-14).

Skipped where LAMMPS is not installed (``pip install 'granforce[lammps]'``). The default run
takes about 15 s of CPU (about 30 s wall on a loaded 2-core machine).
"""
from __future__ import annotations

import csv
import functools

import numpy as np
import pytest

from tests.conftest import DATA, MULTI_EQUILIBRIUM, REFERENCE, read_published

lammps_dem = pytest.importorskip("tests.lammps_dem")
try:
    lammps_dem.import_lammps()
except ImportError as e:
    pytest.skip(f"LAMMPS is not available: {e}", allow_module_level=True)

import granforce  # noqa: E402
from granforce.dem.laws.friction import Friction  # noqa: E402
from granforce.dem.scene import paper_scene  # noqa: E402
from granforce.design.objectives import evaluate, paper_objectives  # noqa: E402

LOAD = 0.01             # the paper's F_i / (k_soft D^2)
TIGHT = 1e-12           # halt tolerance, F_i: the equilibrium
AUTHORS = 1e-9          # halt tolerance, F_i: the authors' 1e-11 absolute at F_i = 0.01
TIGHT_TOL = 9e-9        # |LAMMPS - published| at TIGHT (measured at most 5.8e-9)
AUTHORS_TOL = 1e-10     # |LAMMPS - published| at AUTHORS (measured at most 3.4e-11)
SPECS = {s.name: s for s in paper_objectives()}
NO_FRICTION = Friction(mu=0.0, mu_wall=0.0)

# the other stationary states of the five patterns, from ../shared/reference/README.md (6 digits)
OTHER_STATES = {1521: (0.242914, 0.243167), 1278: (0.194689, 0.194480), 1451: (0.175067, 0.173563),
                3075: (0.177792,), 1105: (0.284913,)}


def _sample():
    """The 50 rows of tests/data/lammps_reference_sample.csv: (file, row, genome, objective, value)."""
    with open(DATA / "lammps_reference_sample.csv") as f:
        rows = list(csv.DictReader(line for line in f if not line.startswith("#")))
    return [(r["file"], int(r["row"]), r["genome"], r["objective"], float(r["value"])) for r in rows]


SAMPLE = _sample()
# every 5th of the 50 in the default run: 4 of O0, 3 of O1, 3 of O2
SAMPLE_PARAMS = [pytest.param(i, id=f"{f}:{row}", marks=() if i % 5 == 0 else pytest.mark.slow)
                 for i, (f, row, _, _, _) in enumerate(SAMPLE)]


def _optima():
    path = REFERENCE / "paper_optima.csv"
    if not path.exists():
        pytest.fail(f"reference data missing: {path} (CI keeps ../shared beside the checkout)")
    with open(path) as f:
        return {r["name"]: (r["genome"], r["objective"], float(r["value"])) for r in csv.DictReader(f)}


@functools.lru_cache(maxsize=None)
def _lammps(genome: str, tol: float, check_every: int = 10):
    r = lammps_dem.lammps_ramp(paper_scene(LOAD), genome, NO_FRICTION, [LOAD], tol=tol, check_every=check_every)
    assert r.converged[0], (genome, tol, r.status[0], r.residual[0])
    assert not r.buckled[0], "the protocol stopped on a saddle"
    assert not r.rearranged[0]   # every published pattern keeps the lattice's contact network
    return r


def _value(objective: str, genome: str, forces) -> float:
    g = np.frombuffer(genome.encode(), np.uint8)[None, :] - 48
    return float(evaluate([SPECS[objective]], g, np.atleast_2d(forces))[0, 0])


def _gap(objective: str, genome: str, published: float, tol: float) -> float:
    return abs(_value(objective, genome, _lammps(genome, tol).forces[0]) - published)


def test_sample_is_the_published_rows():
    """The 50 rows are the reference files' own, unchanged, every 300th of the three in turn."""
    assert len(SAMPLE) == 50
    files = {"O0": "random_search_feasibility.csv", "O1": "random_search_case1.csv", "O2": "random_search_case2.csv"}
    reference = {objective: read_published(objective) for objective in files}
    for k, (f, row, genome, objective, value) in enumerate(SAMPLE):
        assert files[objective] == f
        assert 300 * k == {"O0": 0, "O1": 5000, "O2": 10000}[objective] + row
        genomes, published = reference[objective]
        assert genomes[row] == genome and published[row] == value


@pytest.mark.parametrize("name", ["C*", "C1*", "C2*"])
def test_paper_optimum_from_lammps(name):
    genome, objective, published = _optima()[name]
    assert _gap(objective, genome, published, TIGHT) < TIGHT_TOL
    assert _gap(objective, genome, published, AUTHORS) < AUTHORS_TOL


@pytest.mark.parametrize("i", SAMPLE_PARAMS)
def test_published_value_from_lammps_at_equilibrium(i):
    _, _, genome, objective, published = SAMPLE[i]
    assert _gap(objective, genome, published, TIGHT) < TIGHT_TOL


@pytest.mark.parametrize("i", SAMPLE_PARAMS)
def test_published_value_from_lammps_at_the_authors_halt(i):
    _, _, genome, objective, published = SAMPLE[i]
    assert _gap(objective, genome, published, AUTHORS) < AUTHORS_TOL


@pytest.mark.parametrize("name,row,genome", MULTI_EQUILIBRIUM)
def test_multi_equilibrium_pattern_reaches_the_published_state_in_lammps(name, row, genome):
    genomes, published = read_published(name)
    assert genomes[row] == genome
    r = _lammps(genome, TIGHT)   # converged, and stable without a nudge
    value = _value(name, genome, r.forces[0])
    assert abs(value - published[row]) < TIGHT_TOL
    # the protocol's state, not one of the others (the nearest is 7e-5 from the published value)
    for other in OTHER_STATES[row]:
        assert abs(value - other) > 1e-5, (value, other)
    # granforce's md from the same start: the same state, every bottom force
    md = granforce.solve(paper_scene(LOAD), [genome], granforce.SolverSettings(method="md", tol=TIGHT))
    assert md.converged[0]
    np.testing.assert_allclose(r.forces[0], md.forces[0], rtol=0, atol=1e-9)


@pytest.mark.slow
def test_lammps_halting_on_every_step_stops_on_the_published_value():
    """With fix halt checked on every step, as the authors' loop checks, LAMMPS's md at their
    tolerance stops on the published value to round-off: on all 50 rows, the three optima and
    the five multi-equilibrium patterns (measured at most 2.4e-12, C*; about 50 s of CPU)."""
    cases = [(g, o, v) for (_, _, g, o, v) in SAMPLE] + list(_optima().values())
    cases += [(g, name, read_published(name)[1][row]) for name, row, g in MULTI_EQUILIBRIUM]
    gaps = [abs(_value(o, g, _lammps(g, AUTHORS, check_every=1).forces[0]) - v) for g, o, v in cases]
    assert max(gaps) < 1e-11, max(gaps)
