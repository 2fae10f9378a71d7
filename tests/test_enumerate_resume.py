"""An interrupted enumeration keeps its solved chunks, and --resume finishes it with the table
an uninterrupted run writes, bit for bit (the yardstick: the uninterrupted run itself)."""
from __future__ import annotations

import json
import re

import h5py
import numpy as np
import pytest

import granforce.design.exhaustive as en
from granforce.dem.scene import lattice_scene
from granforce.io.enumerate_progress import EnumerationProgress, progress_path
from tests.conftest import run_cli

CONFIG = ("scene: {rows: [4, 3, 4]}\nobjectives:\n  - {name: O, kind: force, particles: [1, 4]}\n"
          "  - {name: S, kind: contact, particles: [5], measure: max}\n")
CHUNK = 128


def _tables(path) -> dict:
    out = {}
    with h5py.File(path, "r") as h5:
        h5.visititems(lambda name, obj: out.__setitem__(name, obj[()]) if isinstance(obj, h5py.Dataset) else None)
    return out


def _assert_same(a: dict, b: dict):
    assert sorted(a) == sorted(b)
    for name in a:
        np.testing.assert_array_equal(a[name], b[name], err_msg=name)   # bitwise, NaN included


@pytest.fixture(scope="module")
def small():
    scene = lattice_scene(rows=(4, 3, 4))
    cols = ["contact_max_5"]
    kept = []
    full = en.enumerate_patterns(scene, chunk=CHUNK, columns=cols, keep=lambda start, rows: kept.append((start, rows)))
    return scene, cols, full, kept


def _same_enumeration(a, b):
    np.testing.assert_array_equal(a.forces, b.forces)
    for name in ("converged", "flagged", "multistable"):
        assert (getattr(a, name) == getattr(b, name)).all(), name
    assert sorted(a.extra) == sorted(b.extra)
    for key in a.extra:
        np.testing.assert_array_equal(a.extra[key], b.extra[key], err_msg=key)


def test_resumed_from_kept_chunks_is_the_uninterrupted_table(small, tmp_path):
    scene, cols, full, kept = small
    todo = en.solving_order(scene)[0]
    assert sum(r.count for _, r in kept) == todo.size == full.solved
    # a mirror pair is solved once, so the kept columns hold the mirror particle's too
    assert sorted(kept[0][1].columns) == en.column_sources(cols, scene.rows, True) != cols
    store = EnumerationProgress.start(tmp_path / "e.h5", "config", CHUNK)
    for start, rows in kept[:3]:
        store.keep(0, start, rows)
    done = store.solved(0)
    assert done.count == 3 * CHUNK
    resumed = en.enumerate_patterns(scene, chunk=CHUNK, columns=cols, done=done)
    assert resumed.solved == full.solved
    _same_enumeration(resumed, full)


def test_a_gap_or_a_half_written_chunk_is_not_read(small, tmp_path):
    scene, cols, full, kept = small
    store = EnumerationProgress.start(tmp_path / "e.h5", "config", CHUNK)
    store.keep(0, kept[0][0], kept[0][1])
    store.keep(0, kept[2][0], kept[2][1])                     # chunk 1 missing
    (store.folder / f"case0_{kept[1][0]:012d}.npz.tmp").write_bytes(b"killed mid-write")
    assert store.solved(0).count == CHUNK
    assert store.solved(1) is None


def test_cli_interrupt_keeps_the_chunks_and_resume_finishes_bitwise(tmp_path, capsys, monkeypatch):
    cfg = tmp_path / "small.yaml"
    cfg.write_text(CONFIG)
    monkeypatch.setattr(en, "CHUNK", CHUNK)
    full = tmp_path / "full.h5"
    assert run_cli(["enumerate", str(cfg), "--json", "--out", str(full)]) == 0
    capsys.readouterr()
    assert not progress_path(full).exists()            # gone once the file is written

    real_solve, calls = en.solve, []

    def solve(*args, **kwargs):
        calls.append(1)
        # calls 1-2: the time estimate's; then the chunks. "The user presses Ctrl-C" in the third
        if len(calls) == 5:
            raise KeyboardInterrupt
        return real_solve(*args, **kwargs)

    monkeypatch.setattr(en, "solve", solve)
    out = tmp_path / "e.h5"
    args = ["enumerate", str(cfg), "--json", "--out", str(out)]
    assert run_cli(args) == 130
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1
    m = re.fullmatch(r"granforce: error: interrupted; ([\d,]+) of ([\d,]+) solves are kept in (\S+)\. "
                     r"Continue with: granforce enumerate (.+) --resume", err[0])
    assert m, err
    assert int(m.group(1)) == 2 * CHUNK and m.group(3) == str(progress_path(out))
    assert not out.exists() and len(list(progress_path(out).glob("*.npz"))) == 2
    monkeypatch.setattr(en, "solve", real_solve)

    # a fresh start would throw the kept work away: refused, one line, nothing touched
    assert run_cli(args) == 2
    err = capsys.readouterr().err.strip()
    assert "--resume" in err and str(progress_path(out)) in err and len(err.splitlines()) == 1
    # another config may not continue it
    other = tmp_path / "other.yaml"
    other.write_text(CONFIG.replace("[1, 4]", "[2, 3]"))
    assert run_cli(["enumerate", str(other), "--out", str(out), "--resume"]) == 2
    assert "another config" in capsys.readouterr().err

    assert run_cli(args + ["--resume"]) == 0
    resumed = capsys.readouterr().out
    assert not progress_path(out).exists()
    _assert_same(_tables(out), _tables(full))
    assert '"solved": 1056' in resumed
    # a finished run has nothing to resume
    assert run_cli(args + ["--resume"]) == 2
    assert "already complete" in capsys.readouterr().err


def test_resume_needs_an_out_file(tmp_path, capsys):
    cfg = tmp_path / "small.yaml"
    cfg.write_text(CONFIG)
    assert run_cli(["enumerate", str(cfg), "--resume"]) == 2
    assert "--resume needs --out" in capsys.readouterr().err
    assert run_cli(["enumerate", str(cfg), "--out", str(tmp_path / "e.h5"), "--resume"]) == 2
    err = capsys.readouterr().err
    assert "no interrupted enumeration" in err and not (tmp_path / "e.h5").exists()


def test_stopped_before_a_chunk_is_solved_leaves_nothing(tmp_path, capsys, monkeypatch):
    cfg = tmp_path / "small.yaml"
    cfg.write_text(CONFIG)
    monkeypatch.setattr(en, "CHUNK", CHUNK)
    real_solve, calls = en.solve, []

    def solve(*args, **kwargs):
        calls.append(1)
        if len(calls) == 3:          # the first chunk, after the time estimate's two solves
            raise KeyboardInterrupt
        return real_solve(*args, **kwargs)

    monkeypatch.setattr(en, "solve", solve)
    out = tmp_path / "e.h5"
    assert run_cli(["enumerate", str(cfg), "--out", str(out)]) == 130
    err = capsys.readouterr().err.strip().splitlines()
    assert err[-1] == "granforce: error: interrupted after 0 of 1,056 solves; nothing was kept (no chunk was complete)"
    assert not out.exists() and not progress_path(out).exists()


def test_info_reads_an_enumerate_file(tmp_path, capsys):
    """An enumerate file's array attribute (its lattice rows) once made `info` fail with a traceback."""
    cfg = tmp_path / "small.yaml"
    cfg.write_text(CONFIG)
    out = tmp_path / "e.h5"
    assert run_cli(["enumerate", str(cfg), "--json", "--out", str(out)]) == 0
    capsys.readouterr()
    assert run_cli(["info", str(out), "--json"]) == 0
    summary = json.loads(capsys.readouterr().out)
    assert summary["attrs"]["rows"] == [4, 3, 4] and summary["attrs"]["solved"] == 1056
    assert summary["datasets"]["forces"] == [2048, 4]
    assert run_cli(["info", str(out)]) == 0
    assert "[4, 3, 4]" in capsys.readouterr().out


def test_two_load_cases_resume_case_by_case(tmp_path, capsys, monkeypatch):
    """Two load cases that are not mirror images: each keeps its own chunks, and an interrupt
    in the second resumes there (the yardstick: the uninterrupted run)."""
    cfg = tmp_path / "two.yaml"
    cfg.write_text("scene: {rows: [4, 3, 4], load: 0.01}\n"
                   "load_cases:\n  - {name: a, top: 0.01, points: {8: [0, -0.01]}}\n"
                   "  - {name: b, top: 0.01, points: {9: [0, -0.01]}}\n"
                   "objectives:\n  - {name: A, kind: force, particles: [2], case: a}\n"
                   "  - {name: B, kind: force, particles: [3], case: b}\n")
    monkeypatch.setattr(en, "CHUNK", 512)
    full = tmp_path / "full.h5"
    assert run_cli(["enumerate", str(cfg), "--json", "--out", str(full)]) == 0
    whole = capsys.readouterr().out
    real_solve, calls = en.solve, []

    def solve(*args, **kwargs):
        calls.append(1)
        if len(calls) == 2 + 4 + 2:   # the estimate's two, case a's four chunks, then case b's second
            raise KeyboardInterrupt
        return real_solve(*args, **kwargs)

    monkeypatch.setattr(en, "solve", solve)
    out = tmp_path / "e.h5"
    assert run_cli(["enumerate", str(cfg), "--json", "--out", str(out)]) == 130
    capsys.readouterr()
    names = sorted(p.name for p in progress_path(out).glob("*.npz"))
    assert [n[:5] for n in names] == ["case0"] * 4 + ["case1"]
    monkeypatch.setattr(en, "solve", real_solve)
    assert run_cli(["enumerate", str(cfg), "--json", "--out", str(out), "--resume"]) == 0
    resumed = capsys.readouterr().out
    _assert_same(_tables(out), _tables(full))
    def without_time(text):
        return {k: v for k, v in json.loads(text).items() if k != "seconds"}

    assert without_time(resumed) == without_time(whole)
