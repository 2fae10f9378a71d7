"""The router's part of `python -m granforce.reproduce.designs` (docs/design.md): the most even design of
an exact front, its figures and its REPORT row."""
from __future__ import annotations

import json
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
# four router packings of docs/design.md's short AFPO run, as a front would list them
FRONT = [("01001100111010001101110", 0.2645, 0.1195), ("10001100110010011111010", 0.2598, 0.2111),
         ("10001100111000111111111", 0.2179, 0.2282), ("10011100101001101111011", 0.1716, 0.2446)]


def test_most_even_design_and_figures(tmp_path):
    from granforce.reproduce.designs import router
    from granforce.reproduce.report import build_report

    front = [{"genome": g, "objectives": {"F5_left": a, "F1_right": b}} for g, a, b in FRONT]
    (tmp_path / "enumerate_router.json").write_text(json.dumps({"front": front}))
    out = router(tmp_path, ROOT / "configs" / "router.yaml")
    # the largest smaller force of the two: 0.2111, 0.2179, 0.1195, 0.1716 -> the third
    assert out["most_even"]["genome"] == "10001100111000111111111"
    assert out["most_even_converged"] and len(out["front"]) == 4
    for name in ("fig_router_front.png", "fig_router_network.png"):
        assert (tmp_path / name).stat().st_size > 10_000
    (tmp_path / "design.json").write_text(json.dumps({"router": out}))
    report = build_report(tmp_path, ROOT.parent / "shared" / "reference")
    assert "| router: exact front size (F_5 left against F_1 right) |  | 4 (certified here" in report
    assert "10001100111000111111111, F5_left 0.2179, F1_right 0.2282" in report


def test_the_right_press_is_the_left_press_mirrored():
    # the router's two cases are mirror images: F_1 under the press on 23 of a packing is F_5
    # under the press on 19 of its mirror image (to round-off)
    from granforce.config import case_scenes, load_config
    from granforce.dem.solve import solve
    from granforce.genome import mirror_genome

    cfg, _ = load_config(ROOT / "configs" / "router.yaml")
    left, right = case_scenes(cfg)
    g = FRONT[2][0]
    m = mirror_genome(g, left.rows)
    a, b = solve(right, g), solve(left, m)
    assert a.converged[0] and b.converged[0]
    np.testing.assert_allclose(a.forces[0], b.forces[0, ::-1], rtol=0, atol=1e-12)
