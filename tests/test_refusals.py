"""Input that must be refused, in one line that names the file, key or value (issue 22, items 3,
7-9, 12, 13, 20 and 24): strict and finite numbers, UTF-8 text, folders named as folders, and
output paths checked before any work."""
from __future__ import annotations

import pytest

from conftest import ROOT, run_cli
from granforce.config import load_config
from granforce.errors import UserError

FEAS = str(ROOT / "configs/feasibility.yaml")


def config_error(tmp_path, text: str | bytes) -> str:
    path = tmp_path / "c.yaml"
    path.write_bytes(text if isinstance(text, bytes) else text.encode())
    with pytest.raises(UserError) as err:
        load_config(path)
    return str(err.value).removeprefix(f"{path}: ")


@pytest.mark.parametrize("text,message", [
    # numbers are numbers: no booleans or strings where a key takes a number
    ("scene: {k_ratio: true}\n", "key 'scene.k_ratio': expected a number, got true"),
    ("scene: {k_ratio: '3'}\n", "key 'scene.k_ratio': expected a number, got '3'"),
    ("afpo: {population: '4'}\n", "key 'afpo.population': expected a whole number, got '4'"),
    ("afpo: {population: 4.5}\n", "key 'afpo.population': expected a whole number, got 4.5"),
    ("scene: {rows: [5, '4', 5]}\n", "key 'scene.rows.1': expected a whole number, got '4'"),
    ("solver: {probe: 1}\n", "key 'solver.probe': expected true or false, got 1"),
    # no NaN or infinity for any numeric key
    ("scene: {load: .inf}\n", "key 'scene.load': expected a finite number or a mapping with keys start, stop, count, got inf"),
    ("scene: {k_ratio: .nan}\n", "key 'scene.k_ratio': expected a finite number, got nan"),
    ("response: {omega: .inf}\nscene: {lattice: {rows: 6, columns: 6}, boundary: {x: periodic, top: fixed}, "
     "contact: harmonic, compression: 0.1}\n", "key 'response.omega': expected a finite number, got inf"),
    ("constraints: {bounds: [{kind: count, max: .inf}]}\n", "key 'constraints.bounds.0.max': expected a finite number, got inf"),
    ("load_cases: [{name: a, points: {19: [0, .nan]}}]\n", "key 'load_cases.0.points.19.1': expected a finite number, got nan"),
    ("switch: {weights: [.inf, 1]}\n", "key 'switch.weights.0': expected a finite number, got inf"),
    # item 13
    ("scene: {vacancies: [3, 3]}\n", "key 'scene.vacancies': particle 3 is given more than once, got [3, 3]"),
    ("response: {omega: 3}\n", "key 'response': the paper's scene has no drives; response is read with the "
                               "vibration scene only (scene.lattice, see configs/nand.yaml)"),
    ("", "holds no settings (it is empty or only comments); write `scene: {}` to run with every default"),
    ("# only a comment\n\n", "holds no settings (it is empty or only comments); write `scene: {}` to run with every default"),
    # item 20: the project's words, not the validator's
    ("load_cases: [{name: a, points: {19: 5}}]\n", "key 'load_cases.0.points.19': expected two numbers [fx, fy], got 5"),
    ("switch: {weights: [1]}\n", "key 'switch.weights': expected two numbers [w_flips, w_force], got [1]"),
    ("scene: [1]\n", "key 'scene': expected a mapping with keys rows, k_ratio, load, units, polydispersity, seed, "
                     "top_wall_mass, vacancies, lattice, boundary, contact, pair_stiffness, compression, friction, ramp_steps, ramp_solver, ensemble, disks, width, got [1]"),
])
def test_a_bad_value_is_refused_in_the_projects_words(tmp_path, text, message):
    assert config_error(tmp_path, text) == message


def test_an_int_is_a_number_and_an_explicit_default_section_runs(tmp_path):
    path = tmp_path / "c.yaml"
    path.write_text("scene: {load: 1, k_ratio: 3}\nswitch: {weights: [1, 0]}\n"
                    "load_cases: [{name: a, points: {19: [0, -1]}}]\n")
    cfg, _ = load_config(path)
    assert cfg.scene.load == 1.0 and isinstance(cfg.scene.load, float)
    assert cfg.switch.weights == (1.0, 0.0) and cfg.load_cases[0].points[19] == (0.0, -1.0)
    path.write_text("scene: {}\n")
    assert load_config(path)[0].scene.k_ratio == 3.0


@pytest.mark.parametrize("name", sorted(p.name for p in (ROOT / "configs").glob("*.yaml")))
def test_a_config_changed_in_code_is_stored_as_text_that_parses_back(name):
    # switch --from stores its config so; strict mode refuses the text keys and the response
    # section that a JSON dump would write
    from granforce.config import config_yaml, parse_config

    cfg, _ = load_config(ROOT / "configs" / name)
    objectives = [o.model_copy(update={"start": "0" * 23}) if o.kind == "flips" else o for o in cfg.objectives]
    changed = cfg.model_copy(update={"objectives": objectives})
    assert parse_config(config_yaml(changed)) == changed


@pytest.mark.parametrize("data,why", [
    ("scene: {k_ratio: 3} # caf\xe9\n".encode("latin-1"), "byte 0xe9 at offset 25 is not UTF-8"),
    ("scene: {}\n".encode("utf-16"), "it is UTF-16"),
    ("scene: {}\n".encode("utf-16-le"), "it holds NUL bytes"),
    (b"\x7fELF\x02\x01\x01\x00\x00\x00\xff\xfe", "byte 0xff at offset 10 is not UTF-8"),
    (b"\x7fELF\x02\x01\x01\x00\x00\x00", "it holds NUL bytes"),
])
def test_a_config_that_is_not_utf8_is_one_line(tmp_path, data, why):
    assert config_error(tmp_path, data) == f"not a UTF-8 text file ({why}); a config file must be UTF-8 text"


def test_a_utf8_config_with_a_byte_order_mark_reads(tmp_path):
    path = tmp_path / "c.yaml"
    path.write_bytes("scene: {k_ratio: 2}\n".encode("utf-8-sig"))
    assert load_config(path)[0].scene.k_ratio == 2.0


# --- the command line -------------------------------------------------------------------

NAND = str(ROOT / "configs/nand.yaml")
EXPERIMENTS = ROOT / "tests/data/experiments"
MAT = str(EXPERIMENTS / "particle_stiffness/softparticles.mat")
STIFF = " ".join(["5"] * 30)
FORMATS = ".avif, .eps, .gif, .jpeg, .jpg, .pdf, .png, .ps, .raw, .rgba, .svg, .svgz, .tif, .tiff, .webp"


def cli_error(capsys, args: list[str]) -> str:
    """The one line a refused command prints (exit code 2)."""
    capsys.readouterr()
    assert run_cli(args) == 2
    captured = capsys.readouterr()
    assert captured.out == "" and captured.err.count("\n") == 1, captured.err
    return captured.err.strip().removeprefix("granforce: error: ")


@pytest.fixture(scope="module")
def image(tmp_path_factory):
    path = tmp_path_factory.mktemp("img") / "photo.png"
    assert run_cli(["photo-synth", str(path), "--forces", "1,2", "--json"]) == 0
    return path


@pytest.fixture(scope="module")
def run_file(tmp_path_factory):
    # a long name: a table title that holds it must still come out on one line through a pipe
    path = tmp_path_factory.mktemp("run") / ("a_run_file_with_a_name_longer_than_any_table_it_titles_" * 2 + ".h5")
    assert run_cli(["evolve", str(ROOT / "configs/case3.yaml"), "--population", "6", "--generations", "2",
                    "--out", str(path), "--json"]) == 0
    return path


def plot_commands(image, run_file) -> dict[str, list[str]]:
    return {
        "simulate": ["simulate", FEAS, "--genome", "C*"],
        "sweep": ["simulate", str(ROOT / "configs/sweep.yaml"), "--genome", "C*"],
        "vibrate": ["vibrate", NAND, "--stiffness", STIFF, "--inputs", "30,3"],
        "switch": ["switch", str(ROOT / "configs/case3.yaml")],
        "fit-photo": ["fit-photo", str(image), "--contacts", "245,355", "--surface-row", "10"],
        "bench": ["bench"],
        "fit-law": ["fit-law", MAT],
        "enumerate": ["enumerate", str(ROOT / "configs/enumerate.yaml")],
        "compare": ["compare", "--experiments", str(EXPERIMENTS)],
        "topsis": ["topsis", str(run_file), "--weights", "0.5,0.5"],
        "thermal": ["thermal", FEAS, "--genome", "C*"],
        "fit-thermal": ["fit-thermal", "log.csv"],
        "sensitivity": ["sensitivity", FEAS, "--genome", "C*"],
    }


def test_every_command_with_a_figure_option_is_checked_here():
    import typer

    from granforce.cli.app import app

    commands = typer.main.get_command(app).commands
    # evolve's --plot is a prefix of .png names, and plot writes PNGs only
    with_plot = {name for name, c in commands.items() if any(p.name == "plot" for p in c.params)} - {"evolve"}
    assert with_plot == set(plot_commands(None, None)) - {"sweep"}


@pytest.mark.parametrize("command", ["simulate", "sweep", "vibrate", "switch", "fit-photo", "bench", "fit-law",
                                     "enumerate", "compare", "topsis", "thermal", "fit-thermal", "sensitivity"])
def test_a_figure_format_matplotlib_cannot_write_is_refused_before_any_work(command, image, run_file, tmp_path,
                                                                            capsys, monkeypatch):
    monkeypatch.chdir(tmp_path)
    args = plot_commands(image, run_file)[command]
    assert cli_error(capsys, args + ["--plot", "x.xyz"]) == (
        f"x.xyz: matplotlib cannot write a figure as '.xyz'; name it {FORMATS}")
    assert cli_error(capsys, args + ["--plot", "x"]) == (
        f"x: matplotlib cannot write a figure without a suffix; name it {FORMATS}")
    assert list(tmp_path.iterdir()) == []


def test_one_file_for_two_outputs_is_refused(tmp_path, capsys):
    same = tmp_path / "same.png"
    assert cli_error(capsys, ["simulate", FEAS, "--genome", "C*", "--out", str(same), "--plot", str(same)]) == (
        f"{same}: --plot would write over --out, another output of this command; name another file")
    assert cli_error(capsys, ["vibrate", NAND, "--stiffness", STIFF, "--inputs", "30,3", "--out", str(same),
                              "--plot", str(tmp_path / "." / "same.png")]) == (
        f"{same}: --out would write over --plot, another output of this command; name another file")
    assert list(tmp_path.iterdir()) == []


def test_an_output_never_writes_over_an_input(tmp_path, capsys, image, run_file):
    config = tmp_path / "c.yaml"
    config.write_text((ROOT / "configs/feasibility.yaml").read_text())
    genomes = tmp_path / "g.txt"
    genomes.write_text("C*\n")
    before = config.read_bytes(), genomes.read_bytes(), image.read_bytes(), run_file.read_bytes()
    assert cli_error(capsys, ["simulate", str(config), "--genome", "C*", "--out", str(config), "--overwrite"]) == (
        f"{config}: --out would write over CONFIG, an input of this command; name another file")
    assert cli_error(capsys, ["simulate", str(config), "--genomes", str(genomes), "--out", str(genomes),
                              "--overwrite"]) == (
        f"{genomes}: --out would write over --genomes, an input of this command; name another file")
    assert cli_error(capsys, ["info", str(run_file), "--csv", str(run_file), "--overwrite"]) == (
        f"{run_file}: --csv would write over FILE, an input of this command; name another file")
    assert cli_error(capsys, ["fit-photo", str(image), "--contacts", "245,355", "--surface-row", "10",
                              "--plot", str(image), "--overwrite"]) == (
        f"{image}: --plot would write over IMAGES, an input of this command; name another file")
    assert cli_error(capsys, ["switch", str(ROOT / "configs/case3.yaml"), "--run", str(run_file),
                              "--out", str(run_file), "--overwrite"]) == (
        f"{run_file}: --out would write over --run, an input of this command; name another file")
    assert (config.read_bytes(), genomes.read_bytes(), image.read_bytes(), run_file.read_bytes()) == before


def test_a_folder_is_called_a_folder(tmp_path, capsys):
    d = tmp_path / "d"
    d.mkdir()
    assert cli_error(capsys, ["simulate", str(d), "--genome", "C*"]) == f"{d}: is a folder, not a config file"
    assert cli_error(capsys, ["simulate", FEAS, "--genomes", str(d)]) == f"{d}: is a folder, not a genome file"
    assert cli_error(capsys, ["simulate", FEAS, "--genome", "C*", "--out", str(d)]) == f"{d}: is a folder, not a file"
    assert cli_error(capsys, ["simulate", FEAS, "--genome", "C*", "--out", str(d),
                              "--overwrite"]) == f"{d}: is a folder, not a file"
    for args in (["info", str(d)], ["fit-law", str(d)], ["topsis", str(d), "--weights", "1,1"], ["plot", str(d)],
                 ["switch", str(ROOT / "configs/case3.yaml"), "--run", str(d)]):
        assert cli_error(capsys, args) == f"{d}: is a folder, not a file"
    assert cli_error(capsys, ["vibrate", NAND, "--run", str(d)]) == f"{d}: is a folder, not a run file"
    assert cli_error(capsys, ["fit-photo", str(d), "--contacts", "1", "--surface-row", "2"]) == (
        f"{d}: is a folder, not an image file")
    assert cli_error(capsys, ["enumerate", str(ROOT / "configs/enumerate.yaml"),
                              "--forces", str(d)]) == f"--forces {d}: is a folder, not a file"


def test_text_inputs_that_are_not_utf8_are_one_line(tmp_path, capsys):
    genomes = tmp_path / "g.txt"
    genomes.write_bytes("genome,note\nC*,caf\xe9\n".encode("latin-1"))
    assert cli_error(capsys, ["simulate", FEAS, "--genomes", str(genomes)]) == (
        f"{genomes}: not a UTF-8 text file (byte 0xe9 at offset 18 is not UTF-8); a genome file must be UTF-8 text")
    instron = tmp_path / "t.csv"
    instron.write_bytes("Time (s),Displacement (mm),Force (N)\n".encode("utf-16"))
    assert cli_error(capsys, ["fit-law", str(instron)]) == (
        f"{instron}: not a UTF-8 text file (it is UTF-16); a CSV file must be UTF-8 text")


@pytest.mark.parametrize("args,message", [
    (["evolve", FEAS, "--seed", "-1"], "--seed -1: expected a whole number >= 0"),
    (["random-search", FEAS, "--n", "0"], "--n 0: expected a whole number >= 1"),
    (["random-search", FEAS, "--n", "1.5"], "--n 1.5: expected a whole number"),
    (["simulate", FEAS, "--genome", "C*", "--threads", "0"], "--threads 0: expected a whole number >= 1"),
    (["vibrate", NAND, "--omega", "x"], "--omega x: expected a number"),
    # no NaN or infinity for a number option, whichever command
    (["vibrate", NAND, "--stiffness", STIFF, "--inputs", "30,3", "--omega", "inf"], "--omega inf: expected a finite number"),
    (["vibrate", NAND, "--stiffness", STIFF, "--inputs", "30,3", "--amplitude", "nan"],
     "--amplitude nan: expected a finite number"),
    (["enumerate", str(ROOT / "configs/enumerate.yaml"), "--max-minutes", "nan"], "--max-minutes nan: expected a finite number"),
    (["compare", "--threshold", "-inf"], "--threshold -inf: expected a finite number"),
    (["fit-law", MAT, "--radius", "nan"], "--radius nan: expected a finite number"),
    (["photo-synth", "x.png", "--forces", "1", "--fps", "inf"], "--fps inf: expected a finite number"),
    (["photo-synth", "x.png", "--forces", "1,nan"], "--forces '1,nan': expected finite numbers"),
    (["vibrate", NAND, "--stiffness", STIFF, "--inputs", "30,3", "--omegas", "1:inf"],
     "--omegas '1:inf': expected finite numbers"),
    (["vibrate", NAND, "--stiffness", " ".join(["5"] * 29 + ["nan"]), "--inputs", "30,3"],
     f"--stiffness '{' '.join(['5'] * 29 + ['nan'])}': expected 30 finite numbers"),
])
def test_option_values_are_refused_in_the_projects_words(args, message, capsys):
    assert cli_error(capsys, args) == message


def test_help_and_titles_come_out_whole_through_a_pipe(run_file, capsys):
    import subprocess
    import sys

    from granforce.cli.app import COMMAND_MODULES

    p = subprocess.run([sys.executable, "-c", "from granforce.cli.app import main; main()", "--help"],
                       capture_output=True, text=True, cwd=ROOT)
    assert p.returncode == 0 and "..." not in p.stdout.split("Commands:")[1]
    commands = [ln.split()[0] for ln in p.stdout.split("Commands:")[1].splitlines() if ln.strip()]
    assert set(commands) >= {m.replace("_", "-") for m in COMMAND_MODULES}
    assert any(ln.split()[1:] == ["Evaluate", "N", "uniformly", "random", "soft/stiff", "patterns", "(the",
                                  "paper's", "baseline", "in", "figures", "4C,", "5C", "and", "5G)."]
               for ln in p.stdout.splitlines() if ln.strip().startswith("random-search"))
    capsys.readouterr()
    assert run_cli(["topsis", str(run_file), "--weights", "0.5,0.5"]) == 0
    title = f"TOPSIS, archive front of {run_file.name}: W = [0.5, 0.5], vector normalisation"
    assert title in capsys.readouterr().out.splitlines()
    assert run_cli(["info", str(run_file)]) == 0
    assert str(run_file) in capsys.readouterr().out.splitlines()
