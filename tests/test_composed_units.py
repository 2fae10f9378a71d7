"""``scene.units`` on a composed scene in a fixed box (issue 32, item 2): a box has no F_i, so its
forces are in the contact law's own unit, k_soft D^2 under Hertz and k_soft D under the linear
and harmonic laws, and ``simulate`` gives them in newtons too (``forces_N``): Hertz's unit is
E_soft D^2 (the paper scene's conversion, k_soft_MPa and diameter_mm), the spring laws' k_soft D
with k_soft in N/m (``units.k_soft_N_per_m``). Under a loaded top the forces are over F_i and
``scene.units`` is refused in one line, as is a spring law without its spring constant.
"""
from __future__ import annotations

import json

import pytest
import yaml

from tests.conftest import run_cli

BOX = {"rows": [3, 2, 3], "boundary": {"top": "fixed", "compression": 0.02}}


def _run(tmp_path, capsys, scene):
    path = tmp_path / "box.yaml"
    path.write_text(yaml.safe_dump({"scene": scene}))
    rc = run_cli(["simulate", str(path), "--genome", "01010101", "--json"])
    out = capsys.readouterr()
    return rc, out


@pytest.mark.parametrize("law, units, per_unit", [
    ("harmonic", {"k_soft_N_per_m": 1000.0, "diameter_mm": 12.0}, 1000.0 * 0.012),
    ("linear", {"k_soft_N_per_m": 250.0, "diameter_mm": 20.0}, 250.0 * 0.020),
    ("hertz", {"k_soft_MPa": 0.34, "diameter_mm": 12.0}, 0.34e6 * 0.012 ** 2),
])
def test_a_boxs_forces_in_newtons(tmp_path, capsys, law, units, per_unit):
    rc, out = _run(tmp_path, capsys, {**BOX, "contact": law, "units": units})
    assert rc == 0, out.err
    payload = json.loads(out.out)
    assert payload["units"] == ("k_soft D^2" if law == "hertz" else "k_soft D")
    result = payload["results"][0]
    assert result["converged"]
    for reduced, newtons in zip(result["forces"], result["forces_N"]):
        assert newtons == pytest.approx(reduced * per_unit, rel=1e-14)
    assert max(result["forces"]) > 0.0


def test_a_frictional_boxs_stages_in_newtons(tmp_path, capsys):
    rc, out = _run(tmp_path, capsys, {**BOX, "units": {"k_soft_MPa": 0.34}, "friction": {"mu": 0.3}})
    assert rc == 0, out.err
    result = json.loads(out.out)["results"][0]
    per_unit = 0.34e6 * 0.012 ** 2
    assert result["forces_N"] == pytest.approx([f * per_unit for f in result["forces"]], rel=1e-14)
    assert result["stages"][-1]["forces_N"] == pytest.approx([f * per_unit for f in result["stages"][-1]["forces"]],
                                                              rel=1e-14)


@pytest.mark.parametrize("scene, words", [
    ({"rows": [3, 2, 3], "contact": "harmonic", "units": {"diameter_mm": 12.0}}, "over F_i"),
    ({**BOX, "contact": "harmonic", "units": {"diameter_mm": 12.0}}, "units.k_soft_N_per_m"),
])
def test_what_units_refuses(tmp_path, capsys, scene, words):
    rc, out = _run(tmp_path, capsys, scene)
    assert rc == 2 and out.out == ""
    lines = out.err.strip().splitlines()
    assert len(lines) == 1 and words in lines[0] and "box.yaml" in lines[0] and "scene.units" in lines[0]
