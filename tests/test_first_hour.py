"""What a new user meets in the first hour (issue 16): the README's own Python block, named
packings everywhere, output through pipes, and messages that say what went wrong."""
from __future__ import annotations

import csv
import os
import re
import signal
import subprocess
import sys
import time

import h5py
import numpy as np
import pytest

from conftest import REFERENCE, ROOT, run_cli
from granforce.named import NAMED_GENOMES

FEAS = str(ROOT / "configs/feasibility.yaml")
CLI = [sys.executable, "-c", "from granforce.cli.app import main; main()"]


def published_c_star() -> float:
    with open(REFERENCE / "paper_optima.csv") as fh:
        return next(float(r["value"]) for r in csv.DictReader(fh) if r["objective"] == "O0")


def readme_python_block() -> str:
    text = (ROOT / "README.md").read_text()
    blocks = re.findall(r"```python\n(.*?)```", text, flags=re.S)
    api = [b for b in blocks if "granforce.solve" in b]
    assert api, "README.md has no ```python block calling granforce.solve"
    return api[0]


def test_the_readme_python_block_runs_as_written(monkeypatch, capsys):
    monkeypatch.chdir(ROOT)   # its config path is relative to the checkout, as a user types it
    namespace: dict = {}
    exec(compile(readme_python_block(), "README.md", "exec"), namespace)
    result = namespace["result"]
    assert result.converged.all()
    # C* by name and by its bits: the paper's optimum (paper_optima.csv gives 10 digits)
    np.testing.assert_allclose(result.forces[:, 2], published_c_star(), atol=1e-9)
    assert "0.4753" in capsys.readouterr().out


def test_solve_takes_the_named_packings(scene):
    import granforce

    for name, bits in NAMED_GENOMES.items():
        by_name, by_bits = granforce.solve(scene, name), granforce.solve(scene, bits)
        np.testing.assert_array_equal(by_name.forces, by_bits.forces)
        np.testing.assert_array_equal(by_name.genomes, by_bits.genomes)


@pytest.mark.parametrize("args", [["--genome", "C3*"], ["--genome", "c*"], ["--genome", "C9"]])
def test_an_unknown_name_lists_the_known_ones(args, capsys):
    assert run_cli(["simulate", FEAS] + args) == 2
    err = capsys.readouterr().err.strip()
    assert len(err.splitlines()) == 1
    assert "C*, C1*, C1*m, C2*" in err and args[1] in err
    assert "*3C" not in err


def test_a_long_bad_genome_line_is_cut_and_numbered(tmp_path, capsys):
    path = tmp_path / "g.txt"
    path.write_text(NAMED_GENOMES["C*"] + "\n\n" + "1" * 1190 + "\n")
    assert run_cli(["simulate", FEAS, "--genomes", str(path)]) == 2
    err = capsys.readouterr().err.strip()
    assert "line 3" in err and "1190 characters" in err and len(err) < 300


def test_output_into_a_pipe_or_file_is_not_cut(tmp_path, monkeypatch, capsys):
    """`granforce report runs > R.md` with an 80-column terminal beside it: whole rows."""
    monkeypatch.setenv("COLUMNS", "80")
    (tmp_path / "runs").mkdir()
    assert run_cli(["report", str(tmp_path / "runs"), "--reference", str(REFERENCE)]) == 0
    out = capsys.readouterr().out
    rows = [ln for ln in out.splitlines() if ln.startswith("|")]
    assert len(rows) > 10 and all(ln.endswith("|") for ln in rows)
    assert any(len(ln) > 80 for ln in rows)
    assert not any("\u2026" in ln for ln in out.splitlines())
    assert "| O0_sim of C* in the authors' data (paper_optima.csv) | 0.4753476990 | not run |" in out


def test_report_refuses_a_missing_reference_folder(tmp_path, capsys):
    (tmp_path / "runs").mkdir()
    missing = tmp_path / "shared" / "reference"
    assert run_cli(["report", str(tmp_path / "runs"), "--reference", str(missing), "--out",
                    str(tmp_path / "R.md")]) == 2
    err = capsys.readouterr().err
    assert str(missing) in err and "--reference" in err
    assert not (tmp_path / "R.md").exists()


def _small_run(path, capsys, *extra):
    code = run_cli(["evolve", FEAS, "--seed", "1", "--population", "6", "--generations", "3", "--out", str(path),
                    "--json", *extra])
    captured = capsys.readouterr()
    assert code == 0, captured.err
    return captured


def test_resume_of_a_truncated_file_says_it_is_truncated(tmp_path, capsys):
    path = tmp_path / "run.h5"
    _small_run(path, capsys)
    data = path.read_bytes()
    path.write_bytes(data[: len(data) // 2])
    code = run_cli(["evolve", FEAS, "--seed", "1", "--population", "6", "--generations", "3", "--out", str(path),
                    "--resume"])
    err = capsys.readouterr().err
    assert code == 2
    assert "damaged or truncated" in err and str(path) in err and "in use" not in err


def test_a_file_held_by_another_run_is_still_named_in_use(tmp_path, capsys):
    path = tmp_path / "run.h5"
    _small_run(path, capsys)
    holder = subprocess.Popen([sys.executable, "-c", "import h5py, sys, time; f = h5py.File(sys.argv[1], 'a'); "
                               "print('open', flush=True); time.sleep(60)", str(path)], stdout=subprocess.PIPE)
    try:
        assert holder.stdout.readline().strip() == b"open"
        code = run_cli(["evolve", FEAS, "--seed", "1", "--population", "6", "--generations", "3", "--out",
                        str(path), "--resume"])
        assert code == 2 and "in use by another run" in capsys.readouterr().err
    finally:
        holder.kill()
        holder.wait()


def test_resuming_a_complete_run_says_so(tmp_path, capsys):
    path = tmp_path / "run.h5"
    _small_run(path, capsys)
    code = run_cli(["evolve", FEAS, "--seed", "1", "--population", "6", "--generations", "3", "--out", str(path),
                    "--resume"])
    err = capsys.readouterr().err
    assert code == 0
    assert f"{path}: already complete (3 generations)" in err
    assert "gen 0/" not in err and "gen 3/3" not in err   # no progress bar for work that is not there


def test_a_stopped_random_search_leaves_no_file(tmp_path):
    path = tmp_path / "rs.h5"
    proc = subprocess.Popen(CLI + ["random-search", FEAS, "--n", "2000000", "--out", str(path), "--json"],
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE)
    t0 = time.time()
    while not path.exists() and time.time() - t0 < 120 and proc.poll() is None:
        time.sleep(0.01)
    assert path.exists(), proc.stderr.read().decode()[-500:] if proc.poll() is not None else "no file in 120 s"
    time.sleep(0.5)
    proc.send_signal(signal.SIGINT)
    _, err = proc.communicate(timeout=120)
    assert proc.returncode == 130, err.decode()
    assert not path.exists()
    # so the same command runs again without --overwrite
    assert not (tmp_path / "rs.h5.partial").exists()
