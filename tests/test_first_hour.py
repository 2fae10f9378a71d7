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
from pathlib import Path

import h5py
import numpy as np
import pytest

from conftest import REFERENCE, ROOT, run_cli
from granforce.genome import NAMED_GENOMES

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
    assert "not a named packing; the names are C*, C1*, C1*m, C2*" in err and args[1] in err
    assert "*3C" not in err


def test_an_unknown_start_name_in_a_config_lists_the_known_ones(tmp_path, capsys):
    text = (ROOT / "configs/case3.yaml").read_text().replace('start: "C1*m"', 'start: "C9*"')
    path = tmp_path / "c.yaml"
    path.write_text(text)
    assert "C9*" in text
    assert run_cli(["switch", str(path)]) == 2
    assert "C*, C1*, C1*m, C2*" in capsys.readouterr().err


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


# ---- the Makefile's interpreter (PEP 668) -------------------------------------------------------

def _make(*args, env=None):
    import shutil

    if shutil.which("make") is None:
        pytest.skip("no make on this machine")
    return subprocess.run(["make", "--no-print-directory", "-s", "-C", str(ROOT), *args], capture_output=True,
                          text=True, env=env, timeout=120)


def test_make_uses_a_virtual_environment_first_on_the_path_as_it_is():
    if sys.prefix == sys.base_prefix:
        pytest.skip("the tests do not run in a virtual environment")
    bin_dir = Path(sys.executable).parent            # this venv's bin first on the PATH, not activated
    env = dict(os.environ, PATH=f"{bin_dir}:{os.environ['PATH']}")
    env.pop("VIRTUAL_ENV", None)
    r = _make("which-python", env=env)
    assert r.returncode == 0, r.stderr
    assert r.stdout.strip() == str(bin_dir / "python3")


def test_make_gives_any_other_python_the_checkouts_venv(tmp_path):
    system = Path(sys.base_prefix) / "bin" / "python3"
    if not system.exists():
        pytest.skip(f"no base interpreter at {system}")
    r = _make("which-python", f"PYTHON={system}", "VENV=" + str(tmp_path / "v"))
    assert r.returncode == 0, r.stderr
    assert r.stdout.strip() == str(tmp_path / "v" / "bin" / "python")


def test_a_failing_venv_names_python3_venv_in_one_line(tmp_path):
    """Debian or Ubuntu without python3-venv: `python3 -m venv` fails (ensurepip is missing)."""
    system = Path(sys.base_prefix) / "bin" / "python3"
    if not system.exists():
        pytest.skip(f"no base interpreter at {system}")
    fake = tmp_path / "python3"
    fake.write_text(f"""#!/bin/sh
if [ "$1" = "-m" ] && [ "$2" = "venv" ]; then
  mkdir -p "$3"; echo "The virtual environment was not created successfully because ensurepip is not available." >&2
  exit 1
fi
exec {system} "$@"
""")
    fake.chmod(0o755)
    venv = tmp_path / "v"
    r = _make("install", f"PYTHON={fake}", f"VENV={venv}")
    assert r.returncode != 0
    # make's own "*** Error" lines (make[1] under a parent make such as `make test`) are not ours
    ours = [ln for ln in r.stderr.splitlines() if not re.match(r"make(\[\d+\])?: \*\*\*", ln)]
    assert len(ours) == 1 and "python3-venv" in ours[0], r.stderr
    assert "ensurepip" not in r.stderr
    assert not venv.exists()   # no half-made environment left to trip the next run


def test_ctrl_c_stops_a_large_simulate_between_chunks(tmp_path, monkeypatch, capsys):
    """Python sees Ctrl-C only between calls into the compiled solver: the batch is solved in
    chunks, and an interrupt during one stops the command after it, with one line."""
    import threading

    import granforce.design.executor as executor

    monkeypatch.setattr(executor, "LOCAL_CHUNK", 64)
    rng = np.random.default_rng(7)
    path = tmp_path / "g.txt"
    path.write_text("\n".join("".join(map(str, g)) for g in rng.integers(0, 2, (64 * 40, 23))) + "\n")
    real_solve, calls = executor.solve, []

    def solve(*args, **kwargs):
        calls.append(1)
        if len(calls) == 2:   # "the user presses Ctrl-C" while the second chunk is solving
            threading.Timer(0.002, os.kill, (os.getpid(), signal.SIGINT)).start()
        return real_solve(*args, **kwargs)

    monkeypatch.setattr(executor, "solve", solve)
    out = tmp_path / "x.h5"
    code = run_cli(["simulate", FEAS, "--genomes", str(path), "--out", str(out)])
    err = capsys.readouterr().err.strip().splitlines()[-1]
    assert code == 130
    m = re.search(r"interrupted after ([\d,]+) of 2,560 genomes; nothing was written to", err)
    assert m, err
    done = int(m.group(1).replace(",", ""))
    assert done % 64 == 0 and 64 <= done < 2560
    assert len(calls) < 40 and not out.exists()


def test_chunked_batches_are_the_one_batch_bit_for_bit(scene, monkeypatch):
    import granforce.design.executor as executor
    from granforce.design.evaluate import simulate_genomes

    genomes = np.random.default_rng(3).integers(0, 2, (300, 23)).astype(np.uint8)
    whole = simulate_genomes(scene, genomes)
    monkeypatch.setattr(executor, "LOCAL_CHUNK", 70)
    seen = []
    chunked = simulate_genomes(scene, genomes, progress=lambda done, total: seen.append((done, total)))
    assert seen == [(70, 300), (140, 300), (210, 300), (280, 300), (300, 300)]
    for name in ("forces", "q", "residual", "status", "iterations", "stable", "multistable"):
        np.testing.assert_array_equal(getattr(chunked.result, name), getattr(whole.result, name), err_msg=name)


# ---- config messages in the project's words ---------------------------------------------------

@pytest.mark.parametrize("text,words", [
    ("scene: {load: abc}\n", "key 'scene.load': expected a number or a mapping with keys start, stop, count, got 'abc'"),
    ("scene: {load: 0}\n", "key 'scene.load': load must be > 0, got 0.0"),
    ("scene: 3\n", "key 'scene': expected a mapping with keys rows, k_ratio, load"),
    ("scene: {load: {start: 0.01, count: 3}}\n", "key 'scene.load.stop' is missing (required)"),
    ("afpo: {population: x}\n", "key 'afpo.population': expected a whole number, got 'x'"),
    ("solver: {tol: -1}\n", "key 'solver.tol': expected a number > 0"),
    ("scene: {rows: [5, 4]}\nafpo: {seed: 2}\nscene: {load: 0.1}\n",
     "key 'scene' (first at line 1) is given again at line 3"),
    ("scene:\n  load: 0.1\n  load: 0.2\n", "key 'load' (first at line 2) is given again at line 3"),
])
def test_config_errors_say_what_is_allowed(tmp_path, text, words):
    from granforce.config import load_config
    from granforce.errors import UserError

    path = tmp_path / "c.yaml"
    path.write_text(text)
    with pytest.raises(UserError) as err:
        load_config(path)
    message = str(err.value)
    assert message.startswith(f"{path}: ") and words in message, message
    assert "Input should" not in message and "instance of" not in message and ".float" not in message
    assert message.count("got") <= 1 and "\n" not in message


# ---- one kernel cache, and a note when it is cold ---------------------------------------------

def test_a_cold_kernel_cache_is_noticed_and_a_warm_one_is_not(tmp_path, scene):
    import granforce

    granforce.solve(scene, "C*")      # this session's cache now holds the solver
    probe = ("import granforce; from granforce.dem.compile_note import solver_needs_compiling as s; "
             "import os; print(s(), os.environ['NUMBA_CACHE_DIR'])")
    warm = subprocess.run([sys.executable, "-c", probe], capture_output=True, text=True, check=True,
                          env=dict(os.environ))
    cold = subprocess.run([sys.executable, "-c", probe], capture_output=True, text=True, check=True,
                          env=dict(os.environ, NUMBA_CACHE_DIR=str(tmp_path / "cold")))
    assert warm.stdout.split()[0] == "False"
    assert cold.stdout.split()[0] == "True" and str(tmp_path / "cold") in cold.stdout


def test_the_makefile_and_the_tests_share_the_commands_kernel_cache():
    """No NUMBA_CACHE_DIR of their own: `make demo`, `make test` and a typed `granforce` compile once."""
    makefile = (ROOT / "Makefile").read_text()
    assert not re.search(r"^\s*(export\s+)?NUMBA_CACHE_DIR\s*[:?]?=", makefile, flags=re.M)
    assert "setdefault(\"NUMBA_CACHE_DIR\"" not in (ROOT / "tests" / "conftest.py").read_text()


# ---- info -----------------------------------------------------------------------------------

def test_info_exports_a_run_files_archive_and_shows_list_attributes(tmp_path, capsys):
    run = tmp_path / "run.h5"
    _small_run(run, capsys)
    out = tmp_path / "run.csv"
    assert run_cli(["info", str(run), "--csv", str(out)]) == 0
    text = capsys.readouterr().out
    assert "[true]" in text                  # maximize = [true], not swallowed as markup
    with open(out) as fh:
        rows = list(csv.DictReader(fh))
    with h5py.File(run, "r") as h5:
        genomes = ["".join(map(str, g)) for g in h5["archive/genomes"][()]]
        values = h5["archive/objectives"][:, 0]
    assert list(rows[0]) == ["genome", "O0", "converged", "generation", "id"]
    assert [r["genome"] for r in rows] == genomes
    np.testing.assert_array_equal([float(r["O0"]) for r in rows], values)


def test_info_csv_writes_strings_not_bytes(tmp_path, capsys):
    from granforce.io.hdf5 import new_file, write_provenance, write_strings

    path = tmp_path / "plan.h5"
    with new_file(path) as h5:
        write_provenance(h5, "switch", "", 1, source_run="/tmp/run.h5")
        g = h5.create_group("ranking")
        write_strings(g, "genomes", [NAMED_GENOMES["C*"], NAMED_GENOMES["C2*"]])
        g.create_dataset("flips", data=np.array([0, 11]))
        g.create_dataset("value", data=np.array([0.5, 0.25]))
        g.create_dataset("score", data=np.array([1.0, 0.0]))
    out = tmp_path / "plan.csv"
    assert run_cli(["info", str(path), "--csv", str(out)]) == 0
    text = capsys.readouterr().out
    assert "b'" not in out.read_text() and "b'" not in text
    with open(out) as fh:
        rows = list(csv.DictReader(fh))
    assert [r["genome"] for r in rows] == [NAMED_GENOMES["C*"], NAMED_GENOMES["C2*"]]
    assert [r["flips"] for r in rows] == ["0", "11"]


def test_a_flip_count_prints_as_a_whole_number(capsys):
    from granforce.genome import flips, parse_genome

    expected = int(flips(parse_genome("C*"), parse_genome("C2*")))   # case4 counts flips from C2*
    assert run_cli(["simulate", str(ROOT / "configs/case4.yaml"), "--genome", "C*"]) == 0
    out = capsys.readouterr().out
    row = next(ln for ln in out.splitlines() if " O4 " in ln)
    assert re.search(rf"\s{expected}\s", row) and "." not in row.split("O4")[1]


# ---- figures ----------------------------------------------------------------------------------

def _captured_figure(monkeypatch, module):
    """Run a figure function and keep its figure open (it is laid out as when saved)."""
    kept = []

    def save(fig, path):
        fig.tight_layout()
        fig.canvas.draw()
        kept.append(fig)

    monkeypatch.setattr(module, "save_figure", save)
    return kept


def test_bench_plot_tolerance_labels_do_not_overlap(monkeypatch, tmp_path):
    """The README's table (Newton's 1e-10 and 1e-12 land on one spot, static beside them)."""
    from granforce.dem import bench
    from granforce.plots import packing as figures

    rows = [bench.BenchRow(m, tol, us, us, err, err, 2000, 0, 2000, 8) for m, tol, us, err in [
        ("newton", 1e-6, 150, 6e-7), ("newton", 1e-8, 153, 8.4e-9), ("newton", 1e-10, 154, 2.3e-11),
        ("newton", 1e-12, 154, 2.2e-11), ("fire", 1e-4, 120, 2e-4), ("fire", 1e-6, 160, 2.1e-6),
        ("fire", 1e-8, 202, 2.1e-7), ("fire", 1e-10, 260, 2e-9), ("fire", 1e-12, 324, 4.4e-11),
        ("md", 1e-6, 3000, 2e-6), ("md", 1e-8, 4200, 2e-8), ("md", 1e-10, 5421, 2.1e-9),
        ("static", 1e-12, 42, 2.2e-11), ("flow", 1e-12, 160, 2.2e-11)]]
    kept = _captured_figure(monkeypatch, figures)
    figures.bench_figure(tmp_path / "b.png", bench.BenchReport(rows, 2000, 0, "md"))
    fig = kept[0]
    ax = fig.axes[0]
    renderer = fig.canvas.get_renderer()
    boxes = [t.get_window_extent(renderer) for t in ax.texts]
    labels = [t.get_text() for t in ax.texts]
    assert any("1e-10" in t and "1e-12" in t for t in labels)     # a shared spot gets one label
    assert sum(t.count("e-") for t in labels) == len(rows)          # and every tolerance is named
    for i in range(len(boxes)):
        for j in range(i):
            assert not boxes[i].overlaps(boxes[j]), (labels[i], labels[j])


def test_bench_says_when_p95_is_one_chunk(scene):
    from granforce.dem.bench import run_bench

    report = run_bench(scene, n=20, ladder={"static": (1e-12,)}, scaling=False)
    assert report.rows[0].chunks == 1
    report = run_bench(scene, n=300, ladder={"static": (1e-12,)}, scaling=False)
    assert report.rows[0].chunks == 2



def test_the_packing_figure_explains_its_marks(tmp_path, open_figures, capsys):
    assert run_cli(["simulate", FEAS, "--genome", "C*", "--plot", str(tmp_path / "c.png")]) == 0
    fig = open_figures()[-1]
    legend = fig.axes[0].get_legend()
    assert legend is not None
    words = " ".join(t.get_text() for t in legend.get_texts())
    for word in ("soft", "stiff", "output particle", "width"):
        assert word in words


def test_run_figures_one_seed_integer_generations_and_the_best_a_seed_reached(tmp_path, open_figures, capsys):
    from granforce.plots.evolution import curves_figure, histogram_figure
    from granforce.io.run_h5 import read_run

    paths = []
    for seed in (1, 2):
        paths.append(tmp_path / f"r{seed}.h5")
        code = run_cli(["evolve", FEAS, "--seed", str(seed), "--population", "6", "--generations", "4", "--out",
                        str(paths[-1]), "--json"])
        assert code == 0
    rs = tmp_path / "rs.h5"
    assert run_cli(["random-search", FEAS, "--n", "40", "--seed", "1", "--out", str(rs), "--json"]) == 0
    capsys.readouterr()
    runs = [read_run(p) for p in paths]

    curves_figure(tmp_path / "one.png", runs[:1])
    ax = open_figures()[-1].axes[0]
    assert "std" not in ax.get_title() and "seed 1" in ax.get_title()
    assert not ax.collections                      # no band drawn for one seed
    ticks = [t for t in ax.get_xticks() if ax.get_xlim()[0] <= t <= ax.get_xlim()[1]]
    assert ticks and all(float(t).is_integer() for t in ticks)

    curves_figure(tmp_path / "two.png", runs)
    ax = open_figures()[-1].axes[0]
    assert "std" in ax.get_title() and ax.collections

    histogram_figure(tmp_path / "h.png", [read_run(rs)], runs)
    ax = open_figures()[-1].axes[0]
    with h5py.File(paths[0], "r") as a, h5py.File(paths[1], "r") as b:
        finals = [a["curves/best"][-1, 0], b["curves/best"][-1, 0]]
    best_line = next(line for line in ax.get_lines() if "EA best" in line.get_label())
    assert best_line.get_xdata()[0] == max(finals)   # O0 is maximised; a seed reached it


def test_switch_takes_the_search_budget_and_shows_its_progress(tmp_path, capsys):
    """The search of `switch` with --population/--generations is the evolve run of that budget."""
    from granforce.config import load_config
    from granforce.pipeline.evolve import evolve

    case3 = ROOT / "configs/case3.yaml"
    out = tmp_path / "plan.h5"
    code = run_cli(["switch", str(case3), "--seed", "5", "--population", "8", "--generations", "3", "--out", str(out)])
    captured = capsys.readouterr()
    assert code == 0, captured.err
    assert "gen 3/3" in captured.err                   # the progress bar of the search
    cfg, text = load_config(case3)
    same = evolve(cfg, text, 5, population=8, generations=3)
    with h5py.File(out, "r") as h5:
        assert h5.attrs["population"] == 8 and h5.attrs["generations"] == 3
        stored = ["".join(map(str, g)) for g in h5["front_archive/genomes"][()]]
    assert stored == [p.genome for p in same.front_archive]
    assert run_cli(["switch", str(case3), "--run", str(out), "--generations", "3"]) == 2
    assert "--generations 3" in capsys.readouterr().err


def test_fit_law_table_through_a_pipe_keeps_whole_group_names(monkeypatch, capsys):
    monkeypatch.setenv("COLUMNS", "80")
    stiff = REFERENCE / "experiments" / "particle_stiffness"
    files = [stiff / f"{n}.mat" for n in ("softparticles", "stiffparticles1", "emptyparticles")]
    assert run_cli(["fit-law", *map(str, files)]) == 0
    out = capsys.readouterr().out
    assert "softparticles" in out and "stiffparticles1" in out and "emptyparticles" in out
    assert "\u2026" not in out


def test_the_random_search_bar_counts_genomes(capsys):
    assert run_cli(["random-search", FEAS, "--n", "40", "--seed", "1"]) == 0
    err = capsys.readouterr().err
    assert "genomes 40/40" in err and "gen 40" not in err
