"""The friction ramp's progress (issue "A new user's week", items 7 and 10): ``granforce simulate``
on a friction scene shows the bar the other commands show (rich, redrawn in place on a
terminal; through a pipe its last state once, on a line of its own), an interrupt's message
on a line of its own, and the note that the quasi-static ramp's kernels are being compiled
on a cold cache."""
from __future__ import annotations

import os
import re
import signal
import subprocess
import sys
import time

import pytest

from conftest import ROOT, run_cli

C_STAR = "00100011001010100110001"


def _config(tmp_path, count: int = 4, ramp_steps: int = 1000, solver: str = "md"):
    path = tmp_path / f"ramp_{solver}_{count}_{ramp_steps}.yaml"
    path.write_text("scene:\n"
                    f"  load: {{start: 0.005, stop: {0.005 * count!r}, count: {count}}}\n"
                    f"  ramp_steps: {ramp_steps}\n"
                    f"  ramp_solver: {solver}\n"
                    "  friction: {mu: 0.3, mu_wall: 0.3, tangential: mindlin, kt_ratio: 1.0}\n"
                    "solver: {method: md, tol: 1.0e-8}\n")
    return path


def _progress_lines(err: str) -> list[str]:
    return [ln for ln in err.splitlines() if "load steps" in ln and not ln.startswith("granforce: error: ")]


def test_through_a_pipe_the_ramp_writes_clean_lines(tmp_path, capsys):
    code = run_cli(["simulate", str(_config(tmp_path)), "--genome", C_STAR])
    err = capsys.readouterr().err
    assert code == 0, err
    assert "\r" not in err and "\x1b" not in err
    lines = _progress_lines(err)
    assert len(lines) <= 4   # one line an update at most (rich writes its last state once)
    assert all(ln.count("load steps") == 1 and ln.startswith("ramp ") for ln in lines), lines
    assert lines == [] or re.fullmatch(r"ramp \S* 4/4 load steps \d+:\d\d:\d\d", lines[-1]), lines


def test_an_interrupted_ramp_says_so_on_a_line_of_its_own(tmp_path, capsys, monkeypatch):
    import granforce.dem.friction.ramp as ramp

    real, calls = ramp.bottom_forces, []

    def bottom_forces(*args, **kwargs):   # once a converged step: Ctrl-C during the third
        calls.append(1)
        if len(calls) == 3:
            raise KeyboardInterrupt
        return real(*args, **kwargs)

    monkeypatch.setattr(ramp, "bottom_forces", bottom_forces)
    out = tmp_path / "r.h5"
    code = run_cli(["simulate", str(_config(tmp_path)), "--genome", C_STAR, "--out", str(out)])
    err = capsys.readouterr().err.splitlines()
    assert code == 130
    assert err[-1] == f"granforce: error: interrupted during the ramp, after 2 of 4 load steps; nothing was written to {out}"
    assert all(ln.count("load steps") <= 1 for ln in err)
    progress = _progress_lines("\n".join(err))
    assert len(progress) <= 1 and (progress == [] or " 2/4 load steps" in progress[0]), err
    assert not out.exists()


def test_json_output_has_no_progress(tmp_path, capsys):
    assert run_cli(["simulate", str(_config(tmp_path)), "--genome", C_STAR, "--json"]) == 0
    assert _progress_lines(capsys.readouterr().err) == []


@pytest.mark.skipif(not hasattr(os, "openpty"), reason="needs a pseudo-terminal")
def test_on_a_terminal_the_bar_is_redrawn_and_an_interrupt_starts_a_line(tmp_path):
    """In a pseudo-terminal: the bar redrawn in place (carriage return, erase line), and after
    Ctrl-C the error on a line of its own."""
    master, slave = os.openpty()
    proc = subprocess.Popen([sys.executable, "-m", "granforce", "simulate", str(_config(tmp_path, 400, 20000)),
                             "--genome", C_STAR], stdin=slave, stdout=subprocess.DEVNULL, stderr=slave, cwd=ROOT)
    os.close(slave)
    text, sent = b"", None
    try:
        while True:
            try:
                chunk = os.read(master, 65536)
            except OSError:   # EIO: the terminal's other end closed
                break
            if not chunk:
                break
            text += chunk
            if sent is None and re.search(rb" [1-9]\d*/400 load steps", text):
                proc.send_signal(signal.SIGINT)
                sent = time.monotonic()
        proc.wait(timeout=60)
    finally:
        proc.kill()
        proc.wait()
        os.close(master)
    assert sent is not None, text[-2000:]
    assert proc.returncode == 130
    out = text.decode("utf-8", "replace")
    assert "\r\x1b[2Kramp " in out   # redrawn in place
    head, sep, tail = out.rpartition("granforce: error: ")
    assert sep and re.fullmatch(r"interrupted during the ramp, after \d+ of 400 load steps; nothing was written\s*",
                                tail), tail
    line_start = head[head.rfind("\n") + 1:]
    assert re.sub(r"\x1b\[[0-9;?]*[A-Za-z]", "", line_start) == "", repr(line_start)   # only escapes before it


def test_a_cold_quasi_static_ramp_says_it_compiles(tmp_path, capsys, monkeypatch):
    import granforce.dem.compile_note as compile_note

    monkeypatch.setattr(compile_note, "needs_compiling", lambda kernel: True)   # as on a cold cache
    monkeypatch.setattr(compile_note, "_said_kernels", set())
    assert run_cli(["simulate", str(_config(tmp_path)), "--genome", C_STAR, "--json"]) == 0
    assert not any("quasi-static" in ln for ln in capsys.readouterr().err.splitlines())   # md's ramp: none
    for _ in range(2):   # said once a process
        assert run_cli(["simulate", str(_config(tmp_path, solver="quasistatic")), "--genome", C_STAR]) == 0
        err = capsys.readouterr().err.splitlines()
        notes = [ln for ln in err if "quasi-static" in ln]
        assert notes == ([f"granforce: compiling the quasi-static ramp's kernels once, about 10 s "
                          f"(kept in {os.environ['NUMBA_CACHE_DIR']})"] if _ == 0 else []), err


def test_a_cold_md_ramp_says_it_compiles(tmp_path, capsys, monkeypatch):
    import granforce.dem.compile_note as compile_note

    monkeypatch.setattr(compile_note, "needs_compiling", lambda kernel: True)   # as on a cold cache
    monkeypatch.setattr(compile_note, "_said_kernels", set())
    for first in (True, False):   # said once a process
        assert run_cli(["simulate", str(_config(tmp_path)), "--genome", C_STAR, "--json"]) == 0
        notes = [ln for ln in capsys.readouterr().err.splitlines() if "frictional md" in ln]
        assert notes == ([f"granforce: compiling the frictional md kernels once, about 10 s "
                          f"(kept in {os.environ['NUMBA_CACHE_DIR']})"] if first else []), notes
