"""Figures say what they show (the new-user issue, item 9): a gradient run is not titled AFPO,
a large scene's title stays inside its figure, the particle numbers of a packing read on every
fill, and a contact objective's target particle is marked on the best pattern."""
from __future__ import annotations

import h5py
import numpy as np

from tests.conftest import ROOT, run_cli

CASE1 = str(ROOT / "configs" / "case1.yaml")
SHIELD = str(ROOT / "configs" / "shield.yaml")
FEAS = str(ROOT / "configs" / "feasibility.yaml")



def test_a_gradient_run_is_drawn_against_its_evaluations(tmp_path, open_figures, capsys):
    run = tmp_path / "g.h5"
    assert run_cli(["evolve", CASE1, "--algorithm", "gradient", "--evaluations", "12", "--seed", "1",
                    "--out", str(run)]) == 0
    assert run_cli(["plot", str(run), "--out", str(tmp_path / "g")]) == 0
    capsys.readouterr()
    curves = next(f for f in open_figures() if "evaluations" in f.axes[0].get_xlabel())
    ax = curves.axes[0]
    assert "gradient design" in ax.get_title() and "AFPO" not in ax.get_title()
    assert ax.get_xlabel() != "generation"
    with h5py.File(run) as h5:
        budget = int(h5.attrs["evaluations_budget"])
    # the last step sits at the evaluations the run spent, within the budget it was given
    ends = [line.get_xdata()[-1] for line in ax.get_lines()]
    assert max(ends) <= budget == 12 and min(ends) >= 2


def test_an_afpo_and_a_gradient_run_are_not_drawn_as_one(tmp_path, capsys):
    a, g = tmp_path / "a.h5", tmp_path / "g.h5"
    assert run_cli(["evolve", CASE1, "--seed", "1", "--population", "6", "--generations", "2", "--out", str(a)]) == 0
    assert run_cli(["evolve", CASE1, "--algorithm", "gradient", "--evaluations", "6", "--seed", "1",
                    "--out", str(g)]) == 0
    capsys.readouterr()
    assert run_cli(["plot", str(a), str(g), "--out", str(tmp_path / "mixed")]) == 2
    err = capsys.readouterr().err
    assert "different algorithms" in err and len(err.strip().splitlines()) == 1
    assert not list(tmp_path.glob("mixed*"))


def test_a_large_scene_title_stays_inside_the_thermal_figure(tmp_path, open_figures, capsys):
    config = tmp_path / "big.yaml"
    config.write_text("scene:\n  rows: [10, 9, 10, 9, 10, 9, 10, 9, 10, 9]\n"
                      "objectives:\n  - {name: O0, kind: force, particles: [3]}\n")
    genome = "01" * 47 + "0"
    assert run_cli(["thermal", str(config), "--genome", genome, "--plot", str(tmp_path / "t.png")]) == 0
    capsys.readouterr()
    fig = open_figures()[-1]
    renderer = fig.canvas.get_renderer()
    title = fig.axes[0].title
    box, page = title.get_window_extent(renderer), fig.bbox
    assert box.x0 >= page.x0 and box.x1 <= page.x1 and box.y1 <= page.y1
    assert "".join(title.get_text().split("\n")[:-1]).replace("\n", "") == genome   # wrapped, not cut


def test_particle_numbers_read_over_every_fill_and_line(tmp_path, open_figures, capsys):
    assert run_cli(["simulate", FEAS, "--genome", "C*", "--plot", str(tmp_path / "c.png")]) == 0
    capsys.readouterr()
    ax = open_figures()[-1].axes[0]
    numbers = [t for t in ax.texts if t.get_text().isdigit()]
    assert sorted(int(t.get_text()) for t in numbers) == list(range(1, 24))
    lines = max(c.get_zorder() for c in ax.collections)
    from matplotlib.colors import to_rgb

    for t in numbers:
        # white glyphs inside a black stroke: one of the two contrasts with any fill beneath
        assert to_rgb(t.get_color()) == (1.0, 1.0, 1.0)
        strokes = [e for e in t.get_path_effects() if type(e).__name__ == "withStroke"]
        assert strokes and to_rgb(strokes[0]._gc["foreground"]) == (0.0, 0.0, 0.0)
        assert t.get_zorder() > lines


def test_a_contact_objective_target_is_ringed_on_the_best_pattern(tmp_path, open_figures, capsys):
    run = tmp_path / "s.h5"
    assert run_cli(["evolve", SHIELD, "--seed", "1", "--population", "6", "--generations", "2", "--out", str(run)]) == 0
    assert run_cli(["plot", str(run), "--out", str(tmp_path / "s")]) == 0
    capsys.readouterr()
    with h5py.File(run) as h5:
        q = h5["best/q"][:]
    best = next(f for f in open_figures() if "S12" in f.axes[0].get_title())
    from matplotlib.colors import to_rgb

    centres = []
    for c in best.axes[0].collections:
        if type(c).__name__ == "PatchCollection" and len(c.get_edgecolor()) and \
                np.allclose(c.get_edgecolor()[0][:3], to_rgb("#2ca02c")):
            centres += [(v.min(axis=0) + v.max(axis=0)) / 2 for v in (path.vertices for path in c.get_paths())]
    # particle 12 (index 11) of shield.yaml's contact objective, at its solved position
    assert any(np.allclose(ctr, (q[22], q[23])) for ctr in centres), centres
