"""Friction on a scene from a file of disks (docs/scenes.md): the frictional ramp runs on any
disk file between side walls under the loaded top, by md and by the quasi-static return map.

- Two routes, one physics: the paper's lattice written as a disk file gives the lattice's own
  frictional ramp, md and quasi-static, to 1e-9 F_i at every step.
- A disordered packing from ``granforce pack``: every step converges, and the quasi-static ramp
  follows md's within 5e-3 F_i (3.0e-3 measured on this 100-disk file; the 1,000-disk file's
  comparison with LAMMPS is benchmarks/friction_pack.py).
"""
from __future__ import annotations

import json

import numpy as np
import pytest
import yaml

from granforce.dem.disks import write_disks
from granforce.dem.scene import paper_scene
from tests.conftest import run_cli

C_STAR = "00100011001010100110001"


def _ramp(tmp_path, capsys, scene: dict, genome: str, name: str) -> dict:
    path = tmp_path / f"{name}.yaml"
    path.write_text(yaml.safe_dump({"scene": scene, "solver": {"method": "md", "tol": 1e-8}}))
    capsys.readouterr()
    code = run_cli(["simulate", str(path), "--genome", genome, "--json"])
    out = capsys.readouterr()
    assert code == 0, out.err
    return json.loads(out.out)


@pytest.mark.parametrize("ramp_solver", ["md", "quasistatic"])
def test_the_lattice_as_a_disk_file_ramps_as_the_lattice(tmp_path, capsys, ramp_solver):
    lattice = paper_scene()
    n = lattice.n
    write_disks(tmp_path / "lattice.csv", lattice.q0[0:2 * n:2], lattice.q0[1:2 * n:2], lattice.radius,
                lattice.width)
    ramp = {"load": {"start": 0.005, "stop": 0.02, "count": 4}, "ramp_steps": 200, "ramp_solver": ramp_solver,
            "friction": {"mu": 0.3, "mu_wall": 0.3}}
    own = _ramp(tmp_path, capsys, ramp, C_STAR, "lattice")
    from_file = _ramp(tmp_path, capsys, {**ramp, "disks": "lattice.csv"}, C_STAR, "file")
    assert own["n_converged"] == from_file["n_converged"] == 4
    assert np.max(np.abs(np.array(own["forces"]) - np.array(from_file["forces"]))) < 1e-9
    assert own["rearranged"] == from_file["rearranged"]


def test_a_packed_file_ramps_by_md_and_quasi_statically(tmp_path, capsys):
    capsys.readouterr()
    assert run_cli(["pack", str(tmp_path / "p.csv"), "--n", "100", "--seed", "1", "--json"]) == 0
    width = json.loads(capsys.readouterr().out)["width"]
    ramps = {}
    for solver in ("md", "quasistatic"):
        scene = {"disks": "p.csv", "load": {"start": 0.001 * width, "stop": 0.04 * width, "count": 8},
                 "ramp_steps": 1000, "ramp_solver": solver, "friction": {"mu": 0.3, "mu_wall": 0.3}}
        ramps[solver] = _ramp(tmp_path, capsys, scene, "0" * 100, solver)
        assert ramps[solver]["n_converged"] == 8
    md, qs = (np.array(ramps[s]["forces"]) for s in ("md", "quasistatic"))
    assert np.max(np.abs(md - qs)) < 5e-3
    assert ramps["md"]["rearranged"] == ramps["quasistatic"]["rearranged"]
