"""Ctrl-C in ``granforce pack`` (issue "A new user's week", item 6): Python sees an interrupt only
between two calls into a compiled kernel, so pack runs FIRE in calls of bounded work
(granforce.dem.pack.relax, CHUNK_WORK disk-steps) and stops at the next seam, writing nothing,
with the one line and exit code 130 the other commands give. The seams do not change a bit of
the result: FIRE in calls of 1 to 100 steps is the solver's FIRE in one call."""
from __future__ import annotations

import signal
import subprocess
import sys
import time

import numpy as np
import pytest

from conftest import ROOT, run_cli

import granforce.dem.pack as pack_module
from granforce.dem.solve import SolverSettings, solve


def _jamming(scene) -> bool:
    return not scene.has_points   # the settling's scene carries a weight on every disk


def test_fire_in_short_calls_is_the_solvers_fire_to_the_bit(scene):
    """relax() against solve(method="fire") on the paper's lattice: state, status (the stability
    test included), residual and steps, whatever the length of the calls."""
    ref = solve(scene, np.zeros((1, scene.n), np.uint8), SolverSettings(method="fire", tol=1e-10, probe=False))
    assert ref.converged[0]
    for chunk in (1, 7, 100, None):
        r = pack_module.relax(scene, 1e-10, chunk=chunk)
        assert np.array_equal(r.q, ref.q[0]), chunk
        assert (r.status, r.residual, r.iterations) == (int(ref.status[0]), float(ref.residual[0]),
                                                        int(ref.iterations[0])), chunk


def test_a_pack_in_short_calls_is_the_same_file(tmp_path, monkeypatch, capsys):
    a, b = tmp_path / "a.csv", tmp_path / "b.csv"
    assert run_cli(["pack", str(a), "--n", "60", "--seed", "4", "--json"]) == 0
    monkeypatch.setattr(pack_module, "CHUNK_WORK", 60 * 3)   # calls of 3 steps: about a thousand seams
    assert run_cli(["pack", str(b), "--n", "60", "--seed", "4", "--json"]) == 0
    capsys.readouterr()
    assert a.read_bytes() == b.read_bytes()


@pytest.mark.parametrize("existing", [False, True])
def test_ctrl_c_while_jamming_stops_at_the_next_seam_and_writes_nothing(tmp_path, monkeypatch, capsys, existing):
    """Ctrl-C seen as the second call of the jamming returns (where Python sees a SIGINT that
    came while the kernel ran): no later call is made, and the file is not created (or, with
    --overwrite, is left as it was)."""
    monkeypatch.setattr(pack_module, "CHUNK_WORK", 60 * 20)   # calls of 20 steps: the jamming takes ~50
    real, calls = pack_module.fire_chunk, []

    def chunk(scene, k, run, tol_abs, budget):
        done = real(scene, k, run, tol_abs, budget)
        if _jamming(scene):
            calls.append(budget)
            if len(calls) == 2:
                raise KeyboardInterrupt
        return done

    monkeypatch.setattr(pack_module, "fire_chunk", chunk)
    out = tmp_path / "p.csv"
    args = ["pack", str(out), "--n", "60", "--seed", "4"]
    if existing:
        out.write_text("an earlier file\n")
        args.append("--overwrite")
    code = run_cli(args)
    err = capsys.readouterr().err.strip().splitlines()
    assert code == 130
    assert calls == [20, 20]
    kept = f"{out} is as it was" if existing else f"{out} not created"
    assert err == [f"granforce: error: interrupted while jamming under the top load (FIRE); nothing was written ({kept})"]
    assert (out.read_text() == "an earlier file\n") if existing else not out.exists()
    assert not out.with_name(out.name + ".partial").exists()


_MARKED = """
import sys
import granforce.dem.pack as P
from granforce.cli.app import main

real = P.fire_chunk

def chunk(scene, k, run, tol_abs, budget):
    if not scene.has_points:
        sys.stderr.write("jamming call\\n")
        sys.stderr.flush()
    return real(scene, k, run, tol_abs, budget)

P.fire_chunk = chunk
main(sys.argv[1:])
"""


def test_ctrl_c_stops_a_thousand_disk_pack_within_a_second_or_two(tmp_path):
    """`python -m granforce pack` in a process of its own, SIGINT once its jamming is under way
    (a marker line the test's wrapper prints before each call into FIRE): it exits with 130 and
    the one line within a few seconds, though its jamming has about 50,000 steps to go."""
    out = tmp_path / "p.csv"
    proc = subprocess.Popen([sys.executable, "-c", _MARKED, "pack", str(out), "--n", "1000", "--seed", "2"],
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True, cwd=ROOT)
    try:
        seen = 0
        for line in proc.stderr:   # (a cold kernel cache compiles first: no limit on this wait)
            seen += line == "jamming call\n"
            if seen == 2:
                break
        assert seen == 2, "the pack ended before its jamming"
        t0 = time.monotonic()
        proc.send_signal(signal.SIGINT)
        rest = proc.stderr.read()
        proc.wait(timeout=30)
        seconds = time.monotonic() - t0
    finally:
        proc.kill()
        proc.wait()
    assert proc.returncode == 130, rest
    lines = rest.splitlines()
    assert lines.count("jamming call") <= 1   # no call into FIRE after the one in flight
    assert lines[-1] == (f"granforce: error: interrupted while jamming under the top load (FIRE); nothing was written "
                         f"({out} not created)")
    assert seconds < 5.0, seconds   # a call is 2,000 steps at 1,000 disks, about 0.2 s
    assert not out.exists()
