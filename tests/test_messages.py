"""What the commands say (issue 22, Messages): report --json and its paper column, the
interrupt messages, the vibration kernels' compile note, topsis --plot on any two objectives."""
from __future__ import annotations

import csv
import json

from conftest import REFERENCE, ROOT, run_cli


def _ok(capsys, args):
    code = run_cli(args)
    captured = capsys.readouterr()
    assert code == 0, captured.err
    return captured


def test_report_json_and_the_papers_numbers_without_runs(tmp_path, capsys):
    empty = tmp_path / "runs"
    empty.mkdir()
    rows = json.loads(_ok(capsys, ["report", str(empty), "--reference", str(REFERENCE), "--json"]).out)["rows"]
    by_claim = {r["claim"]: r for r in rows}
    with open(REFERENCE / "experiments" / "fig4_configs.csv") as fh:
        published = {r["name"]: r for r in csv.DictReader(fh)}
    for name, label in (("best solution C*", "C*"), ("Random 1", "Random 1"), ("Random 2", "Random 2")):
        sim, exp = by_claim[f"O0_sim of {label} (text)"], by_claim[f"O0_exp of {label}, slope above 4 N"]
        assert float(sim["paper"]) == float(published[name]["O0_sim_paper"]) and sim["granforce"] == "not run"
        assert float(exp["paper"]) == float(published[name]["O0_exp_paper"]) and exp["command"] == "make fig4"
    assert all(r["paper"] != "not run" for r in rows)
    text = _ok(capsys, ["report", str(empty), "--reference", str(REFERENCE)]).out
    assert sum(line.startswith("| ") for line in text.splitlines()) == len(rows) + 1   # and the header


def test_a_cold_vibration_cache_is_said_once_and_a_warm_one_not(tmp_path, capsys):
    import os
    import subprocess
    import sys

    from granforce.vibration.static import static_state  # noqa: F401  (the kernels, loaded below)

    S1 = ("9.1 6.1 6.8 2.3 7.2 9.5 8.5 7.3 1.4 6.6 6.5 6.2 7.9 8.1 1.6 7.4 4.3 3.8 3.9 8.1 9.4 5.8 4.9 3.1 9.4 8.2 "
          "6.3 7.2 5.9 8.3")
    _ok(capsys, ["vibrate", str(ROOT / "configs/nand.yaml"), "--stiffness", S1, "--inputs", "29,16", "--omegas",
                 "10:10:1", "--json"])   # this session's cache now holds the linear kernels
    probe = ("from granforce.dem.compile_note import note_kernels; "
             "from granforce.vibration.static import static_kernel; from granforce.vibration.linear import response_kernel; "
             "[note_kernels('the vibration kernels', 'about 30 s', (static_kernel, response_kernel)) for _ in '12']")
    warm = subprocess.run([sys.executable, "-c", probe], capture_output=True, text=True, check=True,
                          env=dict(os.environ))
    cold_dir = tmp_path / "cold"
    cold = subprocess.run([sys.executable, "-c", probe], capture_output=True, text=True, check=True,
                          env=dict(os.environ, NUMBA_CACHE_DIR=str(cold_dir)))
    assert warm.stderr == ""
    assert cold.stderr.startswith(f"granforce: compiling the vibration kernels once, about 30 s (kept in {cold_dir}")
    assert cold.stderr.count("\n") == 1


# ---- Ctrl-C: what was kept, in one line ------------------------------------------------------

# with --json these commands draw no progress, and none keeps a file it could be watched on: this
# wrapper of the command writes a line on stderr each time a library function returns, so Ctrl-C
# can come once the work is under way and long before its end, however loaded the machine
_MARKED = """
import importlib
import sys
from granforce.cli.app import main

module = importlib.import_module({module!r})
real = getattr(module, {name!r})

def marked(*args, **kwargs):
    value = real(*args, **kwargs)
    sys.stderr.write({name!r} + " returned\\n")
    sys.stderr.flush()
    return value

setattr(module, {name!r}, marked)
main(sys.argv[1:])
"""


def _ctrl_c(args, target: str, timeout: float = 600.0) -> str:
    """The one error line of ``args`` stopped by SIGINT, sent once the module-level callable
    ``target`` (dotted: ``module.name``) has first returned in the command."""
    import signal
    import subprocess
    import sys
    import threading

    module, name = target.rsplit(".", 1)
    ready = f"{name} returned"
    # only stderr is read (to the marker, then to its end): a pipe of stdout, unread meanwhile,
    # could fill and stall the command
    proc = subprocess.Popen([sys.executable, "-c", _MARKED.format(module=module, name=name), *args],
                            stdout=subprocess.DEVNULL, stderr=subprocess.PIPE, text=True)
    # a loaded machine may take minutes to the marker (a cold kernel cache compiles first), but
    # a run that never writes it must fail the test, not hang it
    watchdog = threading.Timer(timeout, proc.kill)
    watchdog.start()
    try:
        err = ""
        for line in proc.stderr:
            err += line
            if line.rstrip("\n") == ready:
                break
        else:
            raise AssertionError(f"{args}: no stderr line {ready!r} before its end (rc {proc.wait()}): "
                                 f"{err[-2000:]}")
        proc.send_signal(signal.SIGINT)
        err += proc.stderr.read()
        proc.wait(timeout=60)
    finally:
        watchdog.cancel()
        if proc.poll() is None:
            proc.kill()
            proc.wait()
    assert proc.returncode == 130, (args, err)
    lines = [ln for ln in err.splitlines() if ln.startswith("granforce: error:")]
    assert len(lines) == 1, err
    return lines[0]


def test_ctrl_c_says_what_was_kept(tmp_path):
    import re

    # switch's generations and random-search's chunks of genomes each end in a Progress, and the md
    # of vibrate takes one spectrum after each run of its 5301 x 4
    progress, spectrum = "granforce.pipeline.evolve.Progress", "granforce.vibration.md._spectrum_at"
    feas = str(ROOT / "configs/feasibility.yaml")
    out = tmp_path / "rs.h5"
    line = _ctrl_c(["random-search", feas, "--n", "3000000", "--seed", "1", "--out", str(out), "--json"], progress)
    assert re.fullmatch(rf"granforce: error: interrupted after [\d,]+ of 3,000,000 genomes; {re.escape(str(out))} "
                        r"holds no sample \(random-search writes it whole, at the end; it cannot be resumed\): run "
                        r"the command again with --overwrite", line), line
    line = _ctrl_c(["random-search", feas, "--n", "3000000", "--seed", "1", "--json"], progress)
    assert re.fullmatch(r"granforce: error: interrupted after [\d,]+ of 3,000,000 genomes; nothing was kept "
                        r"\(no --out run file\)", line), line
    vib = tmp_path / "v.h5"
    S1 = ("9.1 6.1 6.8 2.3 7.2 9.5 8.5 7.3 1.4 6.6 6.5 6.2 7.9 8.1 1.6 7.4 4.3 3.8 3.9 8.1 9.4 5.8 4.9 3.1 9.4 8.2 "
          "6.3 7.2 5.9 8.3")
    line = _ctrl_c(["vibrate", str(ROOT / "configs/nand.yaml"), "--stiffness", S1, "--inputs", "29,16", "--omegas",
                    "1:54:0.01", "--method", "md", "--out", str(vib), "--json"], spectrum)
    assert line == (f"granforce: error: interrupted while computing the gains at 5301 frequencies (md); nothing was "
                    f"written ({vib} not created)")
    line = _ctrl_c(["switch", str(ROOT / "configs/case3.yaml"), "--population", "2000", "--generations", "500",
                    "--json"], progress)
    assert re.fullmatch(r"granforce: error: interrupted after \d+ of 500 generations of the search \(seed 1\), which "
                        r"keeps no run file; nothing was written. To keep one: granforce evolve CONFIG --out RUN.h5, "
                        r"then switch --run RUN.h5", line), line
    assert not vib.exists() and not (tmp_path / "v.h5.partial").exists()


def test_a_refused_enumeration_is_one_line(tmp_path, capsys):
    mid = tmp_path / "mid.yaml"
    mid.write_text("scene: {rows: [6, 5, 6, 5]}\nobjectives:\n  - {name: O, kind: force, particles: [1]}\n")
    code = run_cli(["enumerate", str(mid), "--max-minutes", "0"])
    err = capsys.readouterr().err
    assert code == 2
    assert err.startswith(f"granforce: error: {mid}: 2^22 patterns would take about ") and err.count("\n") == 1
    assert err.endswith("(limit --max-minutes 0)\n")


def test_the_readme_names_configs_that_exist_and_its_genome_file_runs(capsys):
    import re

    readme = (ROOT / "README.md").read_text()
    named = set(re.findall(r"configs/[\w.]+\.(?:yaml|csv)", readme))
    assert {"configs/patterns.csv", "configs/case1.yaml"} <= named
    assert [p for p in sorted(named) if not (ROOT / p).is_file()] == []
    for config in ("nand.yaml", "poly.yaml", "patterns.csv"):
        assert f"`{config}`" in readme, config
    s = json.loads(_ok(capsys, ["simulate", str(ROOT / "configs/case1.yaml"), "--genomes",
                                str(ROOT / "configs/patterns.csv"), "--json"]).out)
    assert s["n"] == 5 and s["n_converged"] == 5


def test_ctrl_c_in_a_static_gate_search_keeps_the_finished_seeds(tmp_path):
    """Stopped during its second seed, a gate search says which seed's run file is written and how
    to go on; the seed in flight leaves no file."""
    out = tmp_path / "g{seed}.h5"
    line = _ctrl_c(["evolve", str(ROOT / "configs" / "welch_size.yaml"), "--objective", "AND", "--seeds", "1-3",
                    "--evaluations", "1000", "--out", str(out), "--json"], "granforce.pipeline.gates.run_seed")
    assert "interrupted during seed 2; seed 1's run file is written" in line and "--resume" in line
    assert (tmp_path / "g1.h5").exists() and not (tmp_path / "g2.h5").exists()
