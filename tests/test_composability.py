"""The composability table of docs/scenes.md, generated: every geometry x boundary x law x
friction on a small scene, given to every command that takes a scene. Each cell runs (exit 0)
or is refused in one line (exit 2); the doc's table must be what the commands do.

    GRANFORCE_WRITE_TABLE=1 pytest tests/test_composability.py   # rewrites the doc's table
"""
from __future__ import annotations

import copy
import itertools
import math
import os
import re

import pytest
import yaml

from tests.conftest import ROOT, run_cli

DOC = ROOT / "docs" / "scenes.md"
BEGIN, END = "<!-- composability table: tests/test_composability.py -->", "<!-- end of the composability table -->"

GEOMETRIES = ("rows", "disks", "lattice")
BOUNDARIES = (("walls", "load"), ("walls", "fixed"), ("periodic", "load"), ("periodic", "fixed"))
LAWS = ("hertz", "harmonic", "linear")
FRICTION = (False, True)
COMMANDS = ("simulate", "evolve", "random-search", "enumerate", "sensitivity", "export", "thermal", "switch",
            "vibrate")
ROWS = (3, 2, 3)
# the lattice geometry's own rows x columns: 2^8 patterns for enumerate (3 x 4 took 2^12, most of
# the table's time: 28 s for its friction row alone)
LATTICE = (2, 4)


def _disk_file(folder) -> str:
    lines = ["# width 3.0", "x,y,radius"]
    for r, count in enumerate(ROWS):
        for c in range(count):
            lines.append(f"{c + 0.5 + (0.5 if count == 2 else 0.0)},{0.5 + r * math.sqrt(3) / 2},0.5")
    (folder / "disks.csv").write_text("\n".join(lines) + "\n")
    return "disks.csv"


def _config(geometry, boundary, law, friction, folder) -> dict:
    x, top = boundary
    scene: dict = {"contact": law, "boundary": {"x": x, "top": top}}
    if geometry == "rows":
        scene["rows"] = list(ROWS)
    elif geometry == "disks":
        scene["disks"] = _disk_file(folder)
    else:
        scene["lattice"] = {"rows": LATTICE[0], "columns": LATTICE[1]}
    vibration = _is_vibration(geometry, boundary, law, friction)
    if vibration:
        scene["compression"] = 0.1
    elif top == "fixed":
        scene["boundary"]["compression"] = 0.02
    cfg: dict = {"scene": scene, "afpo": {"population": 4, "generations": 1, "seed": 1},
                 "switch": {"weights": [0.0, 1.0]}}
    n = LATTICE[0] * LATTICE[1] if geometry == "lattice" else sum(ROWS)
    if vibration:
        cfg["response"] = {"source": 1, "output": LATTICE[0] * LATTICE[1]}
        cfg["objectives"] = [{"name": "g", "kind": "gate", "truth": "NAND", "omega": 10}]
    elif friction:
        # Mindlin is Hertz's tangential law; the linear and harmonic laws take the linear history
        scene["friction"] = {"mu": 0.3} if law == "hertz" else {"mu": 0.3, "tangential": "linear_history"}
        # the paper's scene names its ramp's solver; a composed one is relaxed by its own md
        cfg["solver"] = {"method": "md", "tol": 1e-6} if (x, top, law) == ("walls", "load", "hertz") else {"tol": 1e-6}
        if top == "load":
            scene.update(load={"start": 0.01, "stop": 0.03, "count": 3}, ramp_steps=50)
            cfg["objectives"] = [{"name": "S", "kind": "slope", "particles": [1], "loads": [0.01, 0.03]}]
        else:
            # a box has no ramp to take a slope of: its one relaxation's floor force is the objective
            cfg["objectives"] = [{"name": "F", "kind": "force", "particles": [2]}]
    else:
        cfg["objectives"] = [{"name": "F", "kind": "force", "particles": [2]},
                             {"name": "flips", "kind": "flips", "start": "1" * n}]
    return cfg


def _is_vibration(geometry, boundary, law, friction) -> bool:
    """The vibration lattice's own combination: its row is the vibration scene (scene.compression
    and a gate objective); every other lattice row is the static lattice of equal disks."""
    return geometry == "lattice" and boundary == ("periodic", "fixed") and law == "harmonic" and not friction


def _args(command, path, n, folder, friction=False) -> list:
    genome = ("01" * n)[:n]
    # a friction row's config has no flips objective for TOPSIS to pick a target by: it names both
    switch = ["switch", path, "--from", "1" * n, "--to", genome, "--json"] if friction else ["switch", path, "--json"]
    return {"simulate": ["simulate", path, "--genome", genome, "--json"],
            "evolve": ["evolve", path, "--json"],
            "random-search": ["random-search", path, "--n", "2", "--json"],
            "enumerate": ["enumerate", path, "--json"],
            "sensitivity": ["sensitivity", path, "--genome", genome, "--json"],
            "export": ["export", path, "--genome", genome, "--vtk", str(folder / "x.vtp"), "--overwrite", "--json"],
            "thermal": ["thermal", path, "--genome", genome, "--json"],
            "switch": switch,
            "vibrate": ["vibrate", path, "--stiffness", " ".join(["5"] * n), "--inputs", "6,7", "--json"]}[command]


def _reason(err: str, folder) -> str:
    line = err.strip().splitlines()[-1] if err.strip() else ""
    line = line.removeprefix("granforce: error: ")
    line = re.sub(r"\S*c\d+\.yaml:? ?", "", line).replace(str(folder) + "/", "")
    # one reason for every combination the same rule refuses: the row says which combination
    line = re.sub(r"this scene has .*?(: simulate, evolve| \(remove)", r"this scene is another combination (its row)\1", line)
    line = re.sub(r"; missing: [^(]*\(", "; (", line)
    line = re.sub(r"does not serve friction on .*?; simulate", "does not serve friction on this combination (its row); "
                  "simulate", line)
    line = re.sub(r"^(sensitivity|export|thermal) (works|solves) at one load", "this command solves at one load", line)
    return line.strip()


def build_table(folder, capsys) -> str:
    reasons: list[str] = []
    lines = ["| geometry | x | top | law | friction | " + " | ".join(COMMANDS) + " |",
             "|---|---|---|---|---|" + "---|" * len(COMMANDS)]
    count = 0
    for geometry, boundary, law, friction in itertools.product(GEOMETRIES, BOUNDARIES, LAWS, FRICTION):
        count += 1
        cfg = _config(geometry, boundary, law, friction, folder)
        path = folder / f"c{count}.yaml"
        path.write_text(yaml.safe_dump(copy.deepcopy(cfg), sort_keys=False))
        n = LATTICE[0] * LATTICE[1] if geometry == "lattice" else sum(ROWS)
        cells = []
        for command in COMMANDS:
            capsys.readouterr()
            rc = run_cli(_args(command, str(path), n, folder, friction))
            err = capsys.readouterr().err
            if rc == 0:
                cells.append("runs")
                continue
            assert rc == 2 and len(err.strip().splitlines()) == 1, (geometry, boundary, law, friction, command, rc, err)
            why = _reason(err, folder)
            if why not in reasons:
                reasons.append(why)
            cells.append(f"no ({reasons.index(why) + 1})")
        lines.append(f"| {geometry} | {boundary[0]} | {boundary[1]} | {law} | {'mu 0.3' if friction else '-'} | "
                     + " | ".join(cells) + " |")
    lines.append("")
    lines += [f"{i + 1}. {r}" for i, r in enumerate(reasons)]
    return "\n".join(lines)


def test_the_doc_table_is_what_the_commands_do(tmp_path, capsys):
    table = build_table(tmp_path, capsys)
    text = DOC.read_text()
    block = f"{BEGIN}\n{table}\n{END}"
    if os.environ.get("GRANFORCE_WRITE_TABLE"):
        start, end = text.index(BEGIN), text.index(END) + len(END)
        DOC.write_text(text[:start] + block + text[end:])
        pytest.skip("wrote the table to docs/scenes.md")
    assert BEGIN in text and END in text, "docs/scenes.md has no composability table"
    have = text[text.index(BEGIN):text.index(END) + len(END)]
    assert have == block, "docs/scenes.md's composability table differs from the commands; rerun with " \
                          "GRANFORCE_WRITE_TABLE=1 and read the change"
