"""Static logic gates (docs/gates.md): Welch et al.'s fitness written out from their formulas,
the margin, the input cases, the genes, their scene's outputs against an independent energy
minimiser, and the adjoint gradient against central differences of the whole solve."""
from __future__ import annotations

import numpy as np
import pytest

from granforce.design.gate_inputs import GateInputs
from granforce.design.gate_measures import WELCH_FLOOR, gate_value, truth_table
from granforce.design.genes import gene_space
from granforce.design.problems.static_gate import StaticGateProblem, StaticGateSpec
from tests.energy_reference import minimise, wall_force
from tests.test_composed_static import welch_box

CASES = ("00", "01", "10", "11")
OUTPUT = (1, -3)   # their particle 1 (our 2) on the bottom wall


def _theirs(gate, F):
    """Their afpo.py's fitness, case by case as they wrote it (F a dict of case -> output)."""
    F = {c: (WELCH_FLOOR if abs(v) == 0 else abs(v)) for c, v in F.items()}
    ratio = {"AND": F["11"] / ((F["01"] + F["10"] + F["00"]) / 3),
             "XOR": ((F["01"] + F["10"]) / 2) / ((F["00"] + F["11"]) / 2),
             "OR": ((F["01"] + F["10"] + F["11"]) / 3) / F["00"],
             "NAND": ((F["01"] + F["10"] + F["00"]) / 3) / F["11"]}[gate]
    return np.log(ratio)


@pytest.mark.parametrize("gate", ["AND", "OR", "XOR", "NAND"])
def test_welch_measure_is_their_fitness(gate):
    rng = np.random.default_rng(1)
    for _ in range(20):
        out = rng.uniform(0.0, 0.1, 4) * (rng.random(4) > 0.3)   # some outputs exactly 0: the floor
        value = gate_value("welch", truth_table(gate, CASES), out)
        assert value == pytest.approx(_theirs(gate, dict(zip(CASES, out))), rel=1e-14, abs=1e-14)


def test_margin_is_the_smallest_on_less_the_largest_off():
    assert gate_value("margin", truth_table("XOR", CASES), np.array([0.01, 0.05, 0.07, 0.02])) \
        == pytest.approx(0.05 - 0.02, abs=1e-15)
    assert gate_value("margin", truth_table("AND", CASES), np.array([0.0, 0.0, 0.0, 0.04])) == pytest.approx(0.04)
    with pytest.raises(ValueError, match="no gate"):
        truth_table({"00": 1, "01": 1, "10": 1, "11": 1}, CASES)


def test_input_cases_write_the_first_input_first():
    inputs = GateInputs((7, 9), "size", 0.0, 0.04)
    assert inputs.cases == CASES
    k, e, p = inputs.apply("01", np.ones(10), np.full(10, 0.01), np.zeros((10, 2)))
    assert e[7] == 0.0 and e[9] == 0.04 and e[0] == 0.01 and np.all(k == 1)
    _, _, p = GateInputs((7, 9), "press", 0.0, 0.2).apply("10", np.ones(10), np.zeros(10), np.zeros((10, 2)))
    assert tuple(p[7]) == (0.0, -0.2) and tuple(p[9]) == (0.0, 0.0)


def test_genes_decode_sample_and_mutate_within_bounds():
    space = gene_space(10, stiffness=(0.5, 10.0), expansion=(0.0, 0.04), fixed_stiffness={0: 2.0})
    assert space.size == 19
    rng = np.random.default_rng(3)
    genes = space.sample(rng, 500)
    assert np.all(genes >= space.lower) and np.all(genes <= space.upper)
    k, e = space.decode(genes)
    assert np.all(k[:, 0] == 2.0) and k.shape == (500, 10)
    assert np.allclose(space.encode(k[0], e[0]), genes[0], rtol=0, atol=0)
    child = space.mutate(genes, 0.2, rng)
    moved = child != genes
    assert 0.17 < moved.mean() < 0.23          # each gene with probability 0.2 (clipping can hide a move)
    steps = np.abs(child - genes)
    assert steps[:, :9].max() <= 0.5 and steps[:, 9:].max() <= 0.005
    assert np.all(child >= space.lower) and np.all(child <= space.upper)
    assert "outside its bounds" in space.problem(np.full(19, 20.0))
    assert "expected 19 genes" in space.problem(np.ones(3))


def _problem(encoding, gate="XOR", measure="welch", law="linear"):
    space = gene_space(10, stiffness=(0.5, 10.0), expansion=(0.0, 0.04))
    inputs = GateInputs((7, 9), encoding, *((0.5, 10.0) if encoding == "stiffness" else (0.0, 0.04)))
    return StaticGateProblem(welch_box(law), space, inputs, [StaticGateSpec(gate, gate, measure, OUTPUT)])


@pytest.mark.parametrize("encoding", ["stiffness", "size"])
def test_welch_scene_outputs_are_the_energy_minimum(encoding):
    """Each case's output force of random designs equals an independent minimiser's (scipy on
    the energy, from the lattice) to 1e-9 (k_soft D units)."""
    problem = _problem(encoding)
    rng = np.random.default_rng(8)
    for genes in problem.space.sample(rng, 2):
        k, e = problem.space.decode(genes)
        for outcome in problem.outcomes(genes):
            scene, kc = problem.case_scene_and_k(outcome.case, k, e)
            q, grad = minimise(scene.q0, radius=scene.radius, k=kc, law="linear", width=scene.width,
                               height=scene.height)
            assert grad < 1e-11
            assert abs(outcome.output - wall_force(q, scene.radius, kc, "linear", "bottom")[1]) < 1e-9


@pytest.mark.parametrize("measure", ["welch", "margin"])
def test_adjoint_gradient_against_central_differences(measure):
    problem = _problem("size", "XOR", measure)
    genes = problem.space.sample(np.random.default_rng(4), 1)[0]
    value, grad, ok = problem.value_and_gradient(genes)
    assert ok
    h = 1e-6 * (problem.space.upper - problem.space.lower)
    for i in range(problem.space.size):
        up, down = genes.copy(), genes.copy()
        up[i] += h[i]
        down[i] -= h[i]
        fd = (problem.value_and_gradient(up)[0] - problem.value_and_gradient(down)[0]) / (2 * h[i])
        assert abs(grad[i] - fd) <= 1e-5 * max(1.0, np.abs(grad).max()), i


def test_press_inputs_on_a_loaded_lattice_against_the_energy():
    """The press encoding on the paper's lattice under its loaded top (Hertz): each case is a
    point load on the input particles, and the output equals the independent minimiser's."""
    from granforce.dem.composed.scene import composed_from_scene
    from granforce.dem.scene import paper_scene

    scene = composed_from_scene(paper_scene(load=0.01))
    space = gene_space(23, stiffness=(1.0, 3.0))
    inputs = GateInputs((19, 21), "press", 0.0, 0.01)
    problem = StaticGateProblem(scene, space, inputs, [StaticGateSpec("A", "AND", "margin", (2, -3))])
    genes = space.sample(np.random.default_rng(2), 1)[0]
    k, e = space.decode(genes)
    outcomes = problem.outcomes(genes)
    for outcome in outcomes:
        case_scene, kc = problem.case_scene_and_k(outcome.case, k, e)
        assert outcome.state.converged, outcome.state.reason
        q, grad = minimise(outcome.state.q + 1e-7, radius=case_scene.radius, k=kc, law="hertz",
                           width=case_scene.width, load=case_scene.load, points=case_scene.points)
        assert grad < 1e-12
        assert abs(outcome.output - wall_force(q, case_scene.radius, kc, "hertz", "bottom")[2]) < 1e-9
    # pressing adds load: the floor carries the top load plus the presses, case by case
    for outcome in outcomes:
        presses = 0.01 * outcome.case.count("1")
        assert outcome.state.wall_forces(2).sum() == pytest.approx(0.01 + presses, rel=1e-10)


def test_the_gradient_design_maps_a_wide_stiffness_range_logarithmically():
    """gene_map: u = 0 and 1 are the bounds to the bit; a stiffness gene over [0.5, 10] is
    geometric in u (its midpoint sqrt(0.5 * 10)), an expansion linear; the slope is the
    derivative of the map (central differences, 1e-8 relative)."""
    from granforce.config.load import parse_config
    from granforce.config.composed import static_gate_problem
    from granforce.design.continuous.gene_gradient import gene_map

    from tests.conftest import ROOT

    problem = static_gate_problem(parse_config((ROOT / "configs" / "welch_size.yaml").read_text()), "AND")
    space = problem.space
    to_genes, slope = gene_map(space)
    ns = space.stiffness_genes.size
    assert np.array_equal(to_genes(np.zeros(space.size)), space.lower)
    assert np.array_equal(to_genes(np.ones(space.size)), space.upper)
    mid = to_genes(np.full(space.size, 0.5))
    assert np.allclose(mid[:ns], np.sqrt(space.lower[:ns] * space.upper[:ns]), rtol=1e-14)
    assert np.allclose(mid[ns:], 0.5 * (space.lower[ns:] + space.upper[ns:]), rtol=1e-14)
    u = np.random.default_rng(2).uniform(0.1, 0.9, space.size)
    h = 1e-6
    for i in range(space.size):
        up, down = u.copy(), u.copy()
        up[i] += h
        down[i] -= h
        fd = (to_genes(up)[i] - to_genes(down)[i]) / (2 * h)
        assert abs(slope(to_genes(u))[i] - fd) < 1e-8 * abs(fd)


def _welch_cell(gate: str, encoding: str, genes: str):
    """A cell of the table (docs/gates.md): benchmarks/gates_welch.py's config of it."""
    import sys

    from granforce.config.composed import static_gate_problem
    from granforce.config.load import parse_config

    from tests.conftest import ROOT

    sys.path.insert(0, str(ROOT / "benchmarks"))
    try:
        from gates_welch import cell_config
    finally:
        sys.path.remove(str(ROOT / "benchmarks"))
    return static_gate_problem(parse_config(cell_config(gate, encoding, genes, "welch")), gate)


def test_live_genes_and_mirror_pairs_of_their_scene():
    """Their rows of 3, 4, 3 (ours 1-3, 4-7, 8-10): the inputs 8 and 10 are read off the cases,
    so 8 of the 10 size genes are live, and mirror images in x pair 1 with 3, 4 with 7, 5 with 6."""
    problem = _welch_cell("NAND", "size", "size")
    assert problem.live_genes().tolist() == [0, 1, 2, 3, 4, 5, 6, 8]
    assert problem.mirror_gene_pairs() == [(0, 2), (3, 6), (4, 5)]
    assert problem.size_design()
    assert not _welch_cell("NAND", "stiffness", "stiffness").size_design()


def test_scans_hit_a_window_of_a_twentieth_of_the_range():
    """gene_scan: a value that is zero except in a window 5% of a gene's range wide, away from
    every corner and only along the mirror pair moved together, is found by the scans for any
    seed (POINTS values a scan, spacing 1/20)."""
    from granforce.design.continuous import gene_scan

    for seed in range(20):
        rng = np.random.default_rng(seed)
        centre = rng.uniform(0.1, 0.9)

        def value(u):
            return float(abs(u[0] - centre) <= 0.025 and abs(u[2] - centre) <= 0.025)

        starts = gene_scan.scan_starts(value, np.zeros(4), np.array([0, 1, 2]), [(0, 2)], rng, lambda: 10 ** 6)
        assert starts[0][0] == 1.0


def test_the_gradient_design_reaches_their_best_size_nand():
    """The fast sibling of make gates-welch's size-only NAND cell: one seed at 1,100 evaluations (the corners fit in a quarter of it)
    reaches their best of 30 seeds x 100,000 (0.271971049339631, results.csv), which uniform
    restarts did not reach in 5 seeds x 2,000 (0.2502)."""
    from granforce.design.continuous.gene_gradient import gradient_design

    trace = gradient_design(_welch_cell("NAND", "size", "size"), 1100, np.random.default_rng(1))
    assert trace.evaluations == 1100
    assert trace.values[trace.best()] >= 0.271971049339631
