"""granforce vibrate: options, --json shape, files, figures, and bad input (one line, exit 2)."""
from __future__ import annotations

import json

import h5py
import numpy as np
import pytest

from conftest import ROOT, run_cli

NAND = str(ROOT / "configs" / "nand.yaml")
# nand_s1 of ../shared/reference/gecco2023/configs.csv (inputs 29, 2 there are 0-based)
S1 = "9.1 6.1 6.8 2.3 7.2 9.5 8.5 7.3 1.4 6.6 6.5 6.2 7.9 8.1 1.6 7.4 4.3 3.8 3.9 8.1 9.4 5.8 4.9 3.1 9.4 8.2 6.3 7.2 5.9 8.3"
S1_W10 = [1.03551, 1.15364, 0.858433, 0.153346]  # published, frequency_sweep.csv, w = 10


def vib_json(capsys, *args):
    capsys.readouterr()
    assert run_cli(["vibrate", NAND, "--stiffness", S1, "--inputs", "30,3", "--json", *args]) == 0
    return json.loads(capsys.readouterr().out)


def test_json_shape_and_published_value(capsys):
    d = vib_json(capsys, "--omegas", "9:11", "--method", "md")
    assert d["method"] == "md" and d["omegas"] == [9.0, 10.0, 11.0] and d["outputs"] == [28]
    g = np.array(d["gains"])
    assert g.shape == (3, 1, 4)
    assert np.allclose(g[1, 0], S1_W10, rtol=1e-5)


def test_outputs_all_and_linear_default(capsys):
    d = vib_json(capsys, "--outputs", "all", "--omega", "10")
    assert d["method"] == "linear"
    assert d["outputs"] == [i for i in range(1, 31) if i not in (4, 30, 3)]
    g = np.array(d["gains"])
    assert g.shape == (1, 27, 4)
    j = d["outputs"].index(28)
    assert np.allclose(g[0, j], S1_W10, rtol=0.03)
    assert d["static"]["converged"] and d["static"]["residual"] < 1e-11
    assert 0 < d["modes"][0] < d["modes"][-1]


def test_files_and_figures(tmp_path, capsys):
    out, fig7, fig8 = tmp_path / "v.h5", tmp_path / "sweep.png", tmp_path / "packing.png"
    assert run_cli(["vibrate", NAND, "--stiffness", S1, "--inputs", "30,3", "--omegas", "1:54:0.5",
                    "--out", str(out), "--plot", str(fig7)]) == 0
    with h5py.File(out) as h5:
        assert h5.attrs["kind"] == "vibrate" and h5["gains"].shape == (107, 1, 4)
        assert "equal_same" in h5.attrs["config_yaml"] and h5["static"].attrs["converged"]
        assert json.loads(h5.attrs["inputs"]) == [30, 3]
    assert fig7.stat().st_size > 10_000
    assert run_cli(["vibrate", NAND, "--stiffness", S1, "--inputs", "30,3", "--outputs", "all",
                    "--plot", str(fig8)]) == 0
    assert fig8.stat().st_size > 10_000
    # an existing output is refused before any work
    assert run_cli(["vibrate", NAND, "--stiffness", S1, "--inputs", "30,3", "--out", str(out)]) == 2


BAD = [
    (["--stiffness", "5 " * 29, "--inputs", "30,3"], "expected 30"),
    (["--stiffness", S1.replace("9.1", "10.5", 1), "--inputs", "30,3"], "outside [1, 10]"),
    (["--stiffness", S1, "--inputs", "4,3"], "source"),
    (["--stiffness", S1, "--inputs", "3,3"], "same particle"),
    (["--stiffness", S1, "--inputs", "28,3"], "output"),
    (["--stiffness", S1, "--inputs", "31,3"], "31"),
    (["--stiffness", S1, "--inputs", "30,3", "--output", "0"], "0"),
    (["--stiffness", S1, "--inputs", "30,3", "--omega", "-1"], "omega -1"),
    (["--stiffness", S1, "--inputs", "30,3", "--omega", "0"], "omega 0"),
    (["--stiffness", S1, "--inputs", "30,3", "--amplitude", "0"], "amplitude 0"),
    (["--stiffness", S1, "--inputs", "30,3", "--omegas", "5:1"], "--omegas"),
    (["--stiffness", S1, "--inputs", "30,3", "--method", "fem"], "fem"),
    (["--stiffness", S1], "--inputs"),
]


@pytest.mark.parametrize("args,needle", BAD)
def test_bad_input_is_one_line_exit_2(args, needle, capsys):
    capsys.readouterr()
    assert run_cli(["vibrate", NAND, *args]) == 2
    err = capsys.readouterr().err.strip()
    assert len(err.splitlines()) == 1 and needle in err and "Traceback" not in err


def test_paper_config_is_refused(capsys):
    assert run_cli(["vibrate", str(ROOT / "configs" / "feasibility.yaml"), "--stiffness", S1, "--inputs", "30,3"]) == 2
    assert "vibration scene" in capsys.readouterr().err
