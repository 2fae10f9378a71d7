"""granforce photo-synth and fit-photo through the CLI: PNG/TIFF, 8/16-bit, grey/RGB, a video
written in tmp_path, the HDF5 output, and bad input."""
from __future__ import annotations

import json

import h5py
import numpy as np
import pytest

from conftest import run_cli
from granforce.experiments.photo.images import read_metadata, write_image
from granforce.experiments.photo.model import PhotoParams
from granforce.experiments.photo.synth import SynthSpec, default_contacts, synth_image

FORCES_N = [0.5, 1.0, 2.35, 0.75, 0.4]        # C*-like: F_o,3 / F_i = 0.47 of F_i = 5 N
CONTACTS_GUESS = "82,188,301,408,521"           # the true columns are 80, 190, ..., 520


def _json(capsys, args):
    capsys.readouterr()
    assert run_cli(args) == 0
    return json.loads(capsys.readouterr().out)


def _check_forces(forces, target=FORCES_N):
    forces, target = np.asarray(forces), np.asarray(target)
    assert np.max(np.abs(forces - target)) < 0.01 * target.max()


@pytest.mark.parametrize("name, extra", [
    ("grey8.png", []),
    ("grey16.png", ["--bits", "16"]),
    ("rgb8.png", ["--rgb"]),
    ("rgb16.tif", ["--rgb", "--bits", "16"]),
])
def test_synth_then_fit_recovers_the_forces(tmp_path, capsys, name, extra):
    img = tmp_path / name
    meta = _json(capsys, ["photo-synth", str(img), "--forces", ",".join(map(str, FORCES_N)), "--noise", "0.02",
                          "--seed", "7", "--json", *extra])
    assert meta["f_px"] == pytest.approx([100 * F for F in FORCES_N])
    assert read_metadata(img)["seed"] == 7           # the image carries its own parameters
    out = _json(capsys, ["fit-photo", str(img), "--contacts", CONTACTS_GUESS, "--surface-row", "10",
                         "--input-force", str(sum(FORCES_N)), "--json"])
    _check_forces(out["forces"])
    assert out["success"] and len(out["f"]) == 5 and out["residual_rms"] < 0.03


def test_rgb_uses_the_green_channel(tmp_path, capsys):
    f = np.array(FORCES_N) * 100
    x = default_contacts(5, 600)
    green = synth_image(PhotoParams(f, x, 0.0, 0.8, 0.05), SynthSpec(noise=0.02, seed=1))
    other = synth_image(PhotoParams(f[::-1], x, 0.0, 0.8, 0.05), SynthSpec(noise=0.02, seed=2))  # mirrored forces
    rgb = np.stack([other, green, other], axis=-1)
    path = tmp_path / "mixed.png"
    from PIL import Image

    Image.fromarray(np.round(rgb * 255).astype(np.uint8)).save(path)
    out = _json(capsys, ["fit-photo", str(path), "--contacts", CONTACTS_GUESS, "--surface-row", "10", "--json"])
    _check_forces(np.array(out["fractions"]) * sum(FORCES_N))
    cfg = tmp_path / "red.yaml"
    cfg.write_text("photo:\n  channel: red\n  contacts: [82, 188, 301, 408, 521]\n  surface_row: 10\n")
    out = _json(capsys, ["fit-photo", str(path), "--config", str(cfg), "--json"])
    _check_forces(np.array(out["fractions"]) * sum(FORCES_N), FORCES_N[::-1])


def test_video_frames_warm_start_and_go_to_hdf5(tmp_path, capsys):
    pytest.importorskip("imageio_ffmpeg")
    video = tmp_path / "ramp.mp4"
    assert run_cli(["photo-synth", str(video), "--forces", ",".join(map(str, FORCES_N)), "--noise", "0.02",
                    "--frames", "3"]) == 0
    out_h5, plot = tmp_path / "fit.h5", tmp_path / "fit.png"
    cfg = tmp_path / "photo.yaml"
    cfg.write_text("photo:\n  contacts: [82, 188, 301, 408, 521]\n  surface_row: 10\n")
    res = _json(capsys, ["fit-photo", str(video), "--config", str(cfg), "--json", "--out", str(out_h5),
                         "--plot", str(plot)])
    assert res["n_frames"] == 3 and res["warm"] == [False, True, True]
    fractions = np.array(res["fractions"])
    for k in range(3):   # a ramp: every frame has the same fractions, f grows linearly
        _check_forces(fractions[k] * sum(FORCES_N))
        np.testing.assert_allclose(res["f"][k], np.array(FORCES_N) * 100 * (k + 1) / 3, atol=0.01 * 235)
    assert res["forces"] == [None] * 3          # no --input-force: fractions only
    with h5py.File(out_h5) as h5:
        assert h5.attrs["kind"] == "fit-photo"
        assert "surface_row: 10" in h5.attrs["config_yaml"]
        np.testing.assert_allclose(h5["fractions"][()], fractions)
        assert h5["frame"][()].tolist() == [0, 1, 2]
        assert np.all(np.isnan(h5["forces_N"][()]))
    assert plot.stat().st_size > 10_000


def _fails(capsys, args, *words):
    capsys.readouterr()
    assert run_cli(args) == 2
    err = capsys.readouterr().err.strip()
    assert len(err.splitlines()) == 1 and "Traceback" not in err
    for w in words:
        assert w in err, (w, err)


def test_bad_input_is_one_line_and_leaves_no_file(tmp_path, capsys):
    img = tmp_path / "a.png"
    write_image(img, synth_image(PhotoParams([50.0], [100.0], 0.0, 0.8, 0.05), SynthSpec(shape=(60, 200))))
    fit = ["fit-photo", str(img), "--surface-row", "10"]
    _fails(capsys, fit, "--contacts")
    _fails(capsys, fit + ["--contacts", "1,x"], "--contacts", "'1,x'")
    _fails(capsys, fit + ["--contacts", "100,100"], "share a column")
    _fails(capsys, fit + ["--contacts", "500"], "inside the image")
    _fails(capsys, ["fit-photo", str(img), "--contacts", "100"], "--surface-row")
    _fails(capsys, ["fit-photo", str(tmp_path / "none.png"), "--contacts", "100", "--surface-row", "5"], "none.png")
    _fails(capsys, ["fit-photo", str(tmp_path / "a.jpg2"), "--contacts", "100", "--surface-row", "5"], ".jpg2")
    _fails(capsys, fit + ["--contacts", "100", "--input-force", "-1"], "--input-force")
    bad = tmp_path / "bad.yaml"
    bad.write_text("photo:\n  contact: [1]\n")
    _fails(capsys, fit + ["--config", str(bad)], "bad.yaml", "photo.contact")
    out = tmp_path / "exists.h5"
    out.write_text("keep")
    _fails(capsys, fit + ["--contacts", "100", "--out", str(out)], "exists.h5", "--overwrite")
    assert out.read_text() == "keep"
    _fails(capsys, ["photo-synth", str(tmp_path / "s.png"), "--forces", "1,-2"], "--forces")
    _fails(capsys, ["photo-synth", str(tmp_path / "s.png"), "--forces", "1", "--frames", "3"], "s.png", "--frames")
    _fails(capsys, ["photo-synth", str(tmp_path / "s.png"), "--forces", "1,2", "--angles", "10"], "--angles")
    _fails(capsys, ["photo-synth", str(tmp_path / "s.png"), "--forces", "1", "--bits", "12"], "--bits")
    _fails(capsys, ["photo-synth", str(tmp_path / "s.png"), "--forces", "1", "--contacts", "900"], "inside the image")
    _fails(capsys, ["photo-synth", str(img), "--forces", "1"], "a.png", "--overwrite")
    assert sorted(p.name for p in tmp_path.iterdir()) == ["a.png", "bad.yaml", "exists.h5"]
