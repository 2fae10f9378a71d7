"""Scenes from a file of disks (scene.disks, docs/scenes.md), `granforce pack` and
`granforce export` (issue 24, "Scenes beyond the lattice").

The numbers come from outside the code under test: the paper's 23-disk lattice is written here
by hand from its geometry (rows 5, 4, 5, 4, 5 of unit disks, rows sqrt(3)/2 apart) and must give
the lattice scene's forces; overlaps are computed here; LAMMPS reads the data file and says how
many atoms and which box; meshio reads the VTK file back, and its forces are the Hertz forces of
the solved state computed here from the positions.
"""
from __future__ import annotations

import json

import numpy as np
import pytest

from tests.conftest import ROOT, run_cli

C_STAR = "00100011001010100110001"
C_STAR_O0 = 0.47534769900388846  # ../shared/reference/paper_optima.csv
PATTERNS = [C_STAR, "11100111000001110010101", "0" * 23, "1" * 23]


def lattice_rows() -> list[tuple[float, float, float]]:
    """The paper's lattice, bottom row first, left to right: (x, y, radius)."""
    out = []
    for j, count in enumerate((5, 4, 5, 4, 5)):
        x0 = 0.5 if count == 5 else 1.0
        out += [(x0 + c, 0.5 + j * np.sqrt(3.0) / 2.0, 0.5) for c in range(count)]
    return out


def write_file(path, rows, width=5.0, extra=None, header="x,y,radius"):
    lines = ([f"# width {width!r}"] if width is not None else []) + [header]
    for a, (x, y, r) in enumerate(rows):
        cells = [repr(float(x)), repr(float(y)), repr(float(r))] + ([repr(float(extra[a]))] if extra is not None else [])
        lines.append(",".join(cells))
    path.write_text("\n".join(lines) + "\n")
    return path


def config(tmp_path, body: str, name="c.yaml"):
    p = tmp_path / name
    p.write_text(body)
    return str(p)


def sim(capsys, cfg, genome):
    capsys.readouterr()
    assert run_cli(["simulate", cfg, "--genome", genome, "--json"]) == 0
    return json.loads(capsys.readouterr().out)


def cli_error(capsys, args) -> str:
    capsys.readouterr()
    assert run_cli(args) == 2
    captured = capsys.readouterr()
    assert captured.out == "" and captured.err.count("\n") == 1, captured.err
    return captured.err.strip().removeprefix("granforce: error: ")


def test_the_papers_lattice_from_a_file_gives_the_lattice_scenes_forces(tmp_path, capsys):
    write_file(tmp_path / "lattice.csv", lattice_rows())
    from_file = config(tmp_path, "scene:\n  disks: lattice.csv\n")
    lattice = config(tmp_path, "scene:\n  rows: [5, 4, 5, 4, 5]\n", "lattice.yaml")
    for g in PATTERNS:
        a, b = sim(capsys, from_file, g), sim(capsys, lattice, g)
        assert a["forces"] == b["forces"] and a["objectives"] == b["objectives"], g
    assert abs(sim(capsys, from_file, "C*")["objectives"]["O0"] - C_STAR_O0) < 2e-8


def test_load_cases_and_objectives_come_from_the_config(tmp_path, capsys):
    write_file(tmp_path / "lattice.csv", lattice_rows())
    tail = ("  load: 0.02\nobjectives:\n  - {name: F24, kind: force, particles: [2, 4]}\n"
            "  - {name: C12, kind: contact, particles: [12], case: pressed}\n"
            "load_cases:\n  - {name: top}\n  - {name: pressed, points: {12: [0.0, -0.005]}}\n")
    a = sim(capsys, config(tmp_path, "scene:\n  disks: lattice.csv\n" + tail), C_STAR)
    b = sim(capsys, config(tmp_path, "scene:\n  rows: [5, 4, 5, 4, 5]\n" + tail, "l.yaml"), C_STAR)
    assert a["objectives"] == b["objectives"] and a["cases"] == b["cases"]


def test_particles_are_numbered_bottom_disks_first_then_in_the_files_order(tmp_path, capsys):
    rows = lattice_rows()
    perm = np.random.default_rng(3).permutation(23)           # file row a holds lattice disk perm[a]
    write_file(tmp_path / "shuffled.csv", [rows[p] for p in perm])
    bottom_first = sorted((a for a in range(23) if perm[a] < 5), key=lambda a: rows[perm[a]][0])
    order = bottom_first + [a for a in range(23) if perm[a] >= 5]   # particle -> file row
    lattice_of_particle = perm[order]
    assert list(lattice_of_particle[:5]) == [0, 1, 2, 3, 4]
    cfg = config(tmp_path, "scene:\n  disks: shuffled.csv\n")
    lattice = config(tmp_path, "scene: {}\n", "l.yaml")
    for g in PATTERNS[:2]:
        bits = "".join(g[p] for p in lattice_of_particle)
        # the same state, its sums in another order: round-off only
        np.testing.assert_allclose(sim(capsys, cfg, bits)["forces"], sim(capsys, lattice, g)["forces"], rtol=0,
                                   atol=1e-12)


def test_a_stiffness_column_is_each_disks_own_soft_modulus(tmp_path, capsys):
    stiff = np.array([int(b) for b in C_STAR])
    write_file(tmp_path / "k.csv", lattice_rows(), extra=np.where(stiff == 1, 3.0, 1.0),
               header="x,y,radius,stiffness")
    cfg = config(tmp_path, "scene:\n  disks: k.csv\n")
    lattice = config(tmp_path, "scene: {}\n", "l.yaml")
    assert sim(capsys, cfg, "0" * 23)["forces"] == sim(capsys, lattice, C_STAR)["forces"]
    # a stiff bit multiplies the disk's own modulus: all soft moduli 3 and no stiff bit is all stiff
    write_file(tmp_path / "k3.csv", lattice_rows(), extra=[3.0] * 23, header="x,y,radius,stiffness")
    all3 = sim(capsys, config(tmp_path, "scene:\n  disks: k3.csv\n", "k3.yaml"), "0" * 23)
    assert all3["forces"] == sim(capsys, lattice, "1" * 23)["forces"]


def test_the_width_key_overrides_the_header_and_a_file_without_either_is_refused(tmp_path, capsys):
    write_file(tmp_path / "nowidth.csv", lattice_rows(), width=None)
    cfg = config(tmp_path, "scene:\n  disks: nowidth.csv\n")
    msg = cli_error(capsys, ["simulate", cfg, "--genome", "C*"])
    assert msg == (f"{cfg}: key 'scene.disks': {tmp_path / 'nowidth.csv'}: states no width (a '# width W' line) "
                   "and scene.width is not set")
    ok = config(tmp_path, "scene:\n  disks: nowidth.csv\n  width: 5\n", "ok.yaml")
    assert abs(sim(capsys, ok, "C*")["objectives"]["O0"] - C_STAR_O0) < 2e-8


@pytest.mark.parametrize("case", ["overlap", "wall", "floor", "number", "column", "short", "radius", "missing",
                                  "header", "nodisk"])
def test_bad_disk_files_are_refused_in_one_line(tmp_path, capsys, case):
    rows = lattice_rows()
    path = tmp_path / "d.csv"
    if case == "overlap":
        rows[1] = (1.3, 0.5, 0.5)     # 0.8 from the first disk: 0.2 D by hand (0.08 D with those above)
        write_file(path, rows)
        want = (f"{path}: lines 3 and 4: the disks at (0.5, 0.5) and (1.3, 0.5) overlap by 0.2 D, more than the "
                "tolerance 0.15 D")
    elif case == "wall":
        rows[4] = (4.7, 0.5, 0.5)
        write_file(path, rows, width=4.9)
        want = (f"{path}: line 7: the disk at x = 4.7, y = 0.5 (radius 0.5) reaches 0.3 D past the right wall "
                "x = 4.9, more than the tolerance 0.15 D")
    elif case == "floor":
        rows[0] = (0.5, 0.3, 0.5)
        write_file(path, rows)
        want = (f"{path}: line 3: the disk at x = 0.5, y = 0.3 (radius 0.5) reaches 0.2 D past the floor y = 0, "
                "more than the tolerance 0.15 D")
    elif case == "number":
        path.write_text("# width 5\nx,y,radius\n0.5,0.5,0.5\n1.5,zero,0.5\n")
        want = f"{path}: line 4: y 'zero' is not a number"
    elif case == "column":
        path.write_text("# width 5\nx,y,r\n0.5,0.5,0.5\n")
        want = f"{path}: line 2: unknown column 'r'; the header names the columns x, y, radius and optionally stiffness"
    elif case == "short":
        path.write_text("# width 5\nx,y,radius\n0.5,0.5\n")
        want = f"{path}: line 3: 2 values, the header names 3 columns"
    elif case == "radius":
        path.write_text("# width 5\nx,y,radius\n0.5,0.5,-0.5\n")
        want = f"{path}: line 3: radius -0.5 must be positive"
    elif case == "missing":
        want = f"{path}: no such disk file"
    elif case == "header":
        path.write_text("# width 5\n# nothing else\n")
        want = f"{path}: holds no header row (x,y,radius[,stiffness]) and no disks"
    else:
        path.write_text("# width 5\nx,y,radius\n0.5,2.5,0.5\n")
        want = f"{path}: no disk touches the floor (y - radius <= 0.01 D); the lowest reaches y = 2"
    cfg = config(tmp_path, "scene:\n  disks: d.csv\n")
    out = tmp_path / "out.vtu"
    assert cli_error(capsys, ["export", cfg, "--genome", "C*", "--vtk", str(out)]) == f"{cfg}: key 'scene.disks': {want}"
    assert not out.exists() and sorted(p.name for p in tmp_path.iterdir()) == sorted(
        ["c.yaml"] + ([] if case == "missing" else ["d.csv"]))


def test_keys_that_belong_to_the_lattice_and_particles_off_the_floor_are_refused(tmp_path, capsys):
    write_file(tmp_path / "lattice.csv", lattice_rows())
    cfg = config(tmp_path, "scene:\n  disks: lattice.csv\n  rows: [5, 4, 5, 4, 5]\n")
    assert cli_error(capsys, ["simulate", cfg, "--genome", "C*"]) == (
        f"{cfg}: key 'scene': scene.disks gives the disks; scene.rows belongs to the lattice scenes (remove it)")
    cfg = config(tmp_path, "scene:\n  width: 5\n", "w.yaml")
    assert cli_error(capsys, ["simulate", cfg, "--genome", "C*"]) == (
        f"{cfg}: key 'scene': width sets the side walls of a scene from a file of disks; it needs scene.disks")
    cfg = config(tmp_path, "scene:\n  disks: lattice.csv\nobjectives:\n  - {name: F, kind: force, particles: [6]}\n",
                 "o.yaml")
    assert cli_error(capsys, ["simulate", cfg, "--genome", "C*"]) == (
        f"{cfg}: key 'objectives.0.particles': particle 6 does not touch the bottom wall (those that do: "
        "[1, 2, 3, 4, 5])")


def test_pack_writes_a_jammed_packing_and_the_same_seed_the_same_bytes(tmp_path, capsys):
    a, b, c = tmp_path / "a.csv", tmp_path / "b.csv", tmp_path / "c.csv"
    assert run_cli(["pack", str(a), "--n", "60", "--seed", "4", "--json"]) == 0
    info = json.loads(capsys.readouterr().out)
    assert run_cli(["pack", str(b), "--n", "60", "--seed", "4", "--json"]) == 0
    assert run_cli(["pack", str(c), "--n", "60", "--seed", "5", "--json"]) == 0
    capsys.readouterr()
    assert a.read_bytes() == b.read_bytes() and a.read_bytes() != c.read_bytes()
    assert info["jammed"] and info["residual"] <= 1e-8 and info["min_contacts"] >= 3
    text = a.read_text().splitlines()
    assert text[0] == f"# width {info['width']!r}" and text[3] == "x,y,radius"
    xyz = np.array([[float(v) for v in ln.split(",")] for ln in text[4:]])
    x, y, r = xyz.T
    assert xyz.shape == (60, 3) and sorted(np.round(2 * r, 12)) == sorted([round(2 / 2.4, 12)] * 30
                                                                      + [round(2.8 / 2.4, 12)] * 30)
    # every disk inside the walls and on the floor or on others; overlaps by hand
    assert np.all(x - r > -0.15) and np.all(x + r < info["width"] + 0.15) and np.all(y - r > -0.15)
    gap = np.hypot(x[:, None] - x[None], y[:, None] - y[None]) - r[:, None] - r[None]
    np.fill_diagonal(gap, np.inf)
    assert -0.15 < gap.min() < 0.0
    # the jammed state is an equilibrium of the scene the file makes: all soft, it stays put
    cfg = config(tmp_path, f"scene:\n  disks: a.csv\n  load: {info['load']!r}\nsolver: {{tol: 1.0e-8}}\n")
    out = sim(capsys, cfg, "0" * 60)
    assert out["converged"] and abs(sum(out["forces"]) - 1.0) < 1e-6
    # its bottom disks are the first ones, left to right
    bottom = np.flatnonzero(y - r <= 0.01)
    assert list(bottom) == list(range(len(out["forces"]))) and np.all(np.diff(x[bottom]) > 0)
    assert cli_error(capsys, ["pack", str(a), "--n", "60", "--seed", "4"]) == (
        f"{a}: output file exists; pass --overwrite to replace it")
    assert run_cli(["pack", str(a), "--n", "60", "--seed", "5", "--overwrite", "--json"]) == 0
    assert a.read_bytes() == c.read_bytes()


def test_pack_polydisperse_and_its_bad_options(tmp_path, capsys):
    p = tmp_path / "p.csv"
    assert run_cli(["pack", str(p), "--n", "40", "--seed", "1", "--polydispersity", "0.1", "--width", "6",
                    "--json"]) == 0
    info = json.loads(capsys.readouterr().out)
    assert info["jammed"] and info["width"] == 6.0 and abs(info["load"] - 0.012) < 1e-15
    r = np.array([float(ln.split(",")[2]) for ln in p.read_text().splitlines()[4:]])
    assert r.size == 40 and 0.03 < np.std(2 * r) < 0.2
    assert cli_error(capsys, ["pack", str(tmp_path / "q.csv"), "--n", "40", "--seed", "1", "--width", "1"]) == (
        "--width 1: narrower than the largest disk with room to place it (1.02 x 1.167 D = 1.19 D)")
    assert cli_error(capsys, ["pack", str(tmp_path / "q.csv"), "--n", "40", "--seed", "1",
                              "--polydispersity", "0.3"]).startswith("--polydispersity 0.3: expected")
    assert not (tmp_path / "q.csv").exists()


def hertz_contacts(q, radius, k, width):
    """Every contact of a state by hand: (i, j or wall code, force), F = k_eff sqrt(R_eff) d^1.5
    (k_eff = k_i k_j / (k_i + k_j), R_eff = R_i R_j / (R_i + R_j); a wall: k_i sqrt(R_i))."""
    n = radius.size
    x, y, top = q[0:2 * n:2], q[1:2 * n:2], q[2 * n]
    out = []
    for i in range(n):
        for j in range(i + 1, n):
            d = radius[i] + radius[j] - np.hypot(x[j] - x[i], y[j] - y[i])
            if d > 0:
                ke, re = k[i] * k[j] / (k[i] + k[j]), radius[i] * radius[j] / (radius[i] + radius[j])
                out.append((i, j, ke * np.sqrt(re) * d ** 1.5))
        for code, d in ((-1, radius[i] - x[i]), (-2, x[i] + radius[i] - width), (-3, radius[i] - y[i]),
                        (-4, y[i] + radius[i] - top)):
            if d > 0:
                out.append((i, code, k[i] * np.sqrt(radius[i]) * d ** 1.5))
    return out


def test_export_vtk_reads_back_with_the_solved_contacts(tmp_path, capsys):
    meshio = pytest.importorskip("meshio")
    from granforce import paper_scene, solve

    write_file(tmp_path / "lattice.csv", lattice_rows())
    cfg = config(tmp_path, "scene:\n  disks: lattice.csv\n")
    vtu = tmp_path / "s.vtu"
    assert run_cli(["export", cfg, "--genome", C_STAR, "--vtk", str(vtu), "--json"]) == 0
    summary = json.loads(capsys.readouterr().out)
    scene = paper_scene()
    res = solve(scene, C_STAR)
    k = np.where(np.array([int(b) for b in C_STAR]) == 1, 3.0, 1.0)
    want = hertz_contacts(res.q[0], scene.radius, k, 5.0)
    walls = sum(1 for _, j, _ in want if j < 0)
    mesh = meshio.read(vtu)
    lines = mesh.cells_dict["line"]
    assert mesh.points.shape == (23 + walls, 3) and lines.shape == (len(want), 2) == (summary["contacts"], 2)
    assert mesh.cells_dict["vertex"].shape == (23, 1)
    force = mesh.cell_data_dict["force"]["line"]
    wall = mesh.point_data["wall"]
    got = {}
    for (a, b), f in zip(lines, force):
        got[(int(a), int(b) if wall[b] == 0 else -int(wall[b]))] = f
    assert set(got) == {(i, j) for i, j, _ in want}
    for i, j, f in want:
        assert abs(got[(i, j)] - f / 0.01) < 1e-9, (i, j)
    np.testing.assert_allclose(mesh.point_data["radius"][:23], 0.5)
    np.testing.assert_array_equal(mesh.point_data["stiffness"][:23], k)
    per_disk = np.zeros(23)
    for i, j, f in want:
        per_disk[i] += f / 0.01
        if j >= 0:
            per_disk[j] += f / 0.01
    np.testing.assert_allclose(mesh.point_data["force"][:23], per_disk, rtol=0, atol=1e-9)
    # the disks sit at the solved positions, each wall point on its wall
    np.testing.assert_allclose(mesh.points[:23, :2], res.q[0][:46].reshape(23, 2), rtol=0, atol=0)
    on = mesh.points[23:]
    code = wall[23:]
    assert np.all(np.where(code == 1, on[:, 0] == 0, True)) and np.all(np.where(code == 3, on[:, 1] == 0, True))


def _harmonic_law(a: int, b: int, r: float, wall, radius, k) -> float:
    """The harmonic law's force of a VTK line of length r: k_ij / (R_i + R_j)^2 d between disks,
    k_i / R_i^2 d at a wall (b a wall point)."""
    if wall[b] == 0:
        s = radius[a] + radius[b]
        return k[a] * k[b] / (k[a] + k[b]) / s ** 2 * (s - r)
    return k[a] / radius[a] ** 2 * (radius[a] - r)


def test_export_vtk_of_a_harmonic_box(tmp_path, capsys):
    """export --vtk of a composed scene (rows 3, 4, 3, harmonic, a lid 0.02 D into the packing):
    every contact line's force is the harmonic law at the overlap the file's own positions give
    (k_ij / (R_i + R_j)^2 d between disks, k_i / R_i^2 d at a wall), in k_soft D (a box has no
    F_i), and every disk is in force balance (the line forces along the lines sum to zero, 1e-12);
    --lammps is refused in one line (its input is the paper scene's model)."""
    meshio = pytest.importorskip("meshio")
    path = config(tmp_path, "scene:\n  rows: [3, 4, 3]\n  contact: harmonic\n"
                            "  boundary: {x: walls, top: fixed, compression: 0.02}\n")
    genome = "0110100110"
    vtu = tmp_path / "box.vtu"
    assert run_cli(["export", path, "--genome", genome, "--vtk", str(vtu), "--json"]) == 0
    summary = json.loads(capsys.readouterr().out)
    assert summary["units"] == "k_soft D" and summary["residual"] < 1e-12
    mesh = meshio.read(vtu)
    pts, lines = mesh.points[:, :2], mesh.cells_dict["line"]
    force, wall = mesh.cell_data_dict["force"]["line"], mesh.point_data["wall"]
    radius, k = mesh.point_data["radius"], mesh.point_data["stiffness"]
    np.testing.assert_array_equal(k[:10], np.where(np.array([int(b) for b in genome]) == 1, 3.0, 1.0))
    net = np.zeros((10, 2))
    for (a, b), f in zip(lines, force):
        gap = pts[b] - pts[a]
        r = float(np.hypot(*gap))
        law = _harmonic_law(a, b, r, wall, radius, k)
        assert abs(f - law) < 1e-12 * max(1.0, law), (a, b)
        net[a] -= f * gap / r
        if wall[b] == 0:
            net[b] += f * gap / r
    assert np.abs(net).max() < 1e-12
    capsys.readouterr()
    assert run_cli(["export", path, "--genome", genome, "--lammps", str(tmp_path / "b.data")]) == 0


def test_export_vtk_of_a_frictional_box_balances_with_its_tangential_forces(tmp_path, capsys):
    """export --vtk of the harmonic box above with friction (mu = 0.3, linear history): the
    relaxed state, every line's normal force the harmonic law at the file's own positions
    (1e-12), every tangential force within the Coulomb bound mu F_n, and every disk in balance
    only with them: F_n along -n and F_t along z x n on a line's first disk (n from it to the
    other end) sum to zero to md's rest (2.4e-8 measured, tol 1e-8 of the force scale), and
    without them the balance is off by the tangential forces' size (4e-3). At mu = mu_wall = 0,
    relaxed to 1e-11, the file is the frictionless export's state: the same lines, forces within
    1e-9 (1.1e-7 at md's default tol 1e-8)."""
    meshio = pytest.importorskip("meshio")
    box = ("scene:\n  rows: [3, 4, 3]\n  contact: harmonic\n  boundary: {x: walls, top: fixed, compression: 0.02}\n")
    genome = "0110100110"

    def exported(name, text):
        vtu = tmp_path / f"{name}.vtu"
        assert run_cli(["export", config(tmp_path, text, name=f"{name}.yaml"), "--genome", genome, "--vtk", str(vtu),
                        "--json"]) == 0
        capsys.readouterr()
        return meshio.read(vtu)

    mesh = exported("rough", box + "  friction: {mu: 0.3, mu_wall: 0.3, tangential: linear_history}\n")
    pts, lines = mesh.points[:, :2], mesh.cells_dict["line"]
    force, tangential = mesh.cell_data_dict["force"]["line"], mesh.cell_data_dict["tangential"]["line"]
    wall, radius, k = mesh.point_data["wall"], mesh.point_data["radius"], mesh.point_data["stiffness"]
    assert np.abs(tangential).max() > 1e-4
    net, normal_only = np.zeros((10, 2)), np.zeros((10, 2))
    for (a, b), f, t in zip(lines, force, tangential):
        gap = pts[b] - pts[a]
        r = float(np.hypot(*gap))
        n = gap / r
        law = _harmonic_law(a, b, r, wall, radius, k)
        assert abs(f - law) < 1e-12 * max(1.0, law), (a, b)
        assert abs(t) <= 0.3 * f * (1 + 1e-9)
        on_a = -f * n + t * np.array([-n[1], n[0]])
        net[a] += on_a
        normal_only[a] -= f * n
        if wall[b] == 0:
            net[b] -= on_a
            normal_only[b] += f * n
    assert np.abs(net).max() < 1e-7 and np.abs(normal_only).max() > 1e-3
    still = exported("still", box + "  friction: {mu: 0.0, mu_wall: 0.0, tangential: linear_history}\n"
                     "solver: {tol: 1.0e-11}\n")
    plain = exported("plain", box)
    np.testing.assert_array_equal(still.cells_dict["line"], plain.cells_dict["line"])
    np.testing.assert_allclose(still.cell_data_dict["force"]["line"], plain.cell_data_dict["force"]["line"],
                               rtol=0, atol=1e-9)
    assert not np.any(still.cell_data_dict["tangential"]["line"])


def test_export_vtp_is_the_same_state_as_the_vtu(tmp_path, capsys):
    """The .vtp (PolyData, granforce's own writer) read with the standard library's XML parser
    holds what meshio reads from the .vtu of the same export, bit for bit."""
    import xml.etree.ElementTree as ET

    meshio = pytest.importorskip("meshio")
    feas = str(ROOT / "configs" / "feasibility.yaml")
    vtu, vtp = tmp_path / "s.vtu", tmp_path / "s.vtp"
    assert run_cli(["export", feas, "--genome", C_STAR, "--vtk", str(vtu)]) == 0
    assert run_cli(["export", feas, "--genome", C_STAR, "--vtk", str(vtp)]) == 0
    capsys.readouterr()
    mesh = meshio.read(vtu)
    root = ET.parse(vtp).getroot()
    assert root.get("type") == "PolyData"
    piece = root.find("PolyData/Piece")

    def array(node, name=None):
        a = node.find("DataArray" if name is None else f"DataArray[@Name='{name}']")
        values = np.array(a.text.split(), dtype=float if a.get("type") == "Float64" else np.int64)
        components = int(a.get("NumberOfComponents", "1"))
        return values if components == 1 or name is None else values.reshape(-1, components)

    points = array(piece.find("Points")).reshape(-1, 3)
    np.testing.assert_array_equal(points, mesh.points)
    for name, values in mesh.point_data.items():
        np.testing.assert_array_equal(array(piece.find("PointData"), name), values)
    verts, lines = mesh.cells_dict["vertex"], mesh.cells_dict["line"]
    assert int(piece.get("NumberOfVerts")) == len(verts) == 23 and int(piece.get("NumberOfLines")) == len(lines)
    np.testing.assert_array_equal(array(piece.find("Verts"), "connectivity"), verts.ravel())
    np.testing.assert_array_equal(array(piece.find("Lines"), "connectivity").reshape(-1, 2), lines)
    np.testing.assert_array_equal(array(piece.find("Lines"), "offsets"), 2 * np.arange(1, len(lines) + 1))
    for name in ("force", "wall"):
        want = np.concatenate([mesh.cell_data_dict[name]["vertex"], mesh.cell_data_dict[name]["line"]])
        np.testing.assert_array_equal(array(piece.find("CellData"), name), want)


def test_export_refuses_an_unknown_vtk_name_an_existing_file_and_no_output(tmp_path, capsys):
    feas = str(ROOT / "configs" / "feasibility.yaml")
    assert cli_error(capsys, ["export", feas, "--genome", "C*", "--vtk", str(tmp_path / "s.vtx")]) == (
        f"{tmp_path / 's.vtx'}: --vtk writes VTK PolyData (.vtp) or an unstructured grid (.vtu, or legacy .vtk); "
        "name it so")
    assert cli_error(capsys, ["export", feas, "--genome", "C*"]) == (
        "give --lammps FILE.data and/or --vtk FILE.vtp: export writes nothing else")
    (tmp_path / "s.data").write_text("x")
    assert cli_error(capsys, ["export", feas, "--genome", "C*", "--lammps", str(tmp_path / "s.data")]) == (
        f"{tmp_path / 's.data'}: output file exists; pass --overwrite to replace it")
    assert cli_error(capsys, ["export", feas, "--genome", "C*", "--lammps", str(tmp_path / "s.data"), "--vtk",
                              str(tmp_path / "s.data"), "--overwrite"]) == (
        f"{tmp_path / 's.data'}: --vtk would write over --lammps, another output of this command; name another file")
    assert sorted(p.name for p in tmp_path.iterdir()) == ["s.data"]


def test_lammps_reads_the_data_file(tmp_path, capsys):
    try:
        from tests.lammps_dem import import_lammps

        lammps = import_lammps()
    except ImportError as exc:
        pytest.skip(f"LAMMPS is not importable here ({exc}); pip install 'granforce[lammps]'")
    from granforce import paper_scene, solve

    data = tmp_path / "s.data"
    assert run_cli(["export", str(ROOT / "configs" / "feasibility.yaml"), "--genome", C_STAR, "--lammps", str(data),
                    "--json"]) == 0
    capsys.readouterr()
    lmp = lammps(cmdargs=["-log", "none", "-screen", "none", "-nocite"])
    try:
        lmp.commands_string(f"units lj\ndimension 2\natom_style sphere\nboundary f f p\nread_data {data}")
        q = solve(paper_scene(), C_STAR).q[0]
        assert lmp.get_natoms() == 23
        lo, hi = lmp.extract_box()[:2]
        assert list(lo) == [0.0, 0.0, -0.5] and list(hi) == [5.0, q[46], 0.5]
        ids = np.asarray(lmp.numpy.extract_atom("id"))[:23]
        order = np.argsort(ids)
        x = np.asarray(lmp.numpy.extract_atom("x"))[:23][order]
        np.testing.assert_array_equal(x[:, :2], q[:46].reshape(23, 2))
        np.testing.assert_allclose(np.asarray(lmp.numpy.extract_atom("rmass"))[:23], 1.0, rtol=1e-14)
        np.testing.assert_array_equal(np.asarray(lmp.numpy.extract_atom("radius"))[:23], 0.5)
        types = np.asarray(lmp.numpy.extract_atom("type"))[:23][order]
        assert "".join(str(t - 1) for t in types) == C_STAR
        # LAMMPS's own Hertz law on the file (k_eff = k_i k_j / (k_i + k_j) per type pair) gives
        # the contact forces computed here from the solved positions
        law = "0 damping velocity tangential linear_nohistory 0 0"
        lmp.commands_string(f"pair_style granular\npair_coeff 1 1 hertz 0.5 {law}\npair_coeff 1 2 hertz 0.75 {law}\n"
                            f"pair_coeff 2 2 hertz 1.5 {law}\ncomm_modify vel yes\nneighbor 0.3 bin\n"
                            "compute pl all pair/local dist force\ncompute pp all property/local patom1 patom2\n"
                            "run 0")
        from lammps import LMP_STYLE_LOCAL, LMP_TYPE_ARRAY

        dist_force = np.asarray(lmp.numpy.extract_compute("pl", LMP_STYLE_LOCAL, LMP_TYPE_ARRAY))
        atoms = np.asarray(lmp.numpy.extract_compute("pp", LMP_STYLE_LOCAL, LMP_TYPE_ARRAY)).astype(int) - 1
        k = np.where(np.array([int(b) for b in C_STAR]) == 1, 3.0, 1.0)
        want = {(i, j): f for i, j, f in hertz_contacts(q, paper_scene().radius, k, 5.0) if j >= 0}
        got = {}
        for (i, j), (dist, f) in zip(atoms, dist_force):
            i, j = min(i, j), max(i, j)
            assert dist == pytest.approx(np.hypot(*(q[2 * j:2 * j + 2] - q[2 * i:2 * i + 2])), abs=1e-14)
            if f != 0.0:
                got[(i, j)] = f
        assert set(got) == set(want)
        for key, f in want.items():
            assert got[key] == pytest.approx(f, rel=1e-12), key
    finally:
        lmp.close()


@pytest.fixture(scope="module")
def pack_scene(tmp_path_factory):
    """A 150-disk ``pack`` file (large enough for the sparse default) as a scene at its own load."""
    from tests.conftest import packed_scene

    return packed_scene(tmp_path_factory.mktemp("pack"), 150, 3)


def test_a_pack_files_own_pattern_solves_to_the_files_state(pack_scene):
    """pack jammed the file all soft with FIRE under the same load: its floor forces are an
    equilibrium's, reached by another solver from another start (the default starts from the
    file's state, as md does, and md decides on a file's scene)."""
    from granforce.dem.forces import bottom_forces
    from granforce.dem.solve import SolverSettings, solve

    sc = pack_scene
    assert sc.with_load(2 * sc.load).loaded_start and sc.with_loads(sc.load, {0: (0.0, -1e-3)}).loaded_start
    r = solve(sc, "0" * sc.n, SolverSettings(tol=1e-9))
    assert r.converged[0] and not r.doubt[0] and not r.multistable[0]
    files = np.zeros(sc.n_bottom)
    k = np.ones(sc.n)
    bottom_forces(sc.q0, k, sc.radius, sc.active, sc.bottom.astype(np.int64), files)
    assert np.abs(r.forces[0] - files / sc.f_in).max() < 1e-6
    # the static Newton alone (no md) gets there from the file's state too
    alone = solve(sc, "0" * sc.n, SolverSettings(tol=1e-9, probe=False))
    assert alone.converged[0]
    assert np.abs(alone.forces[0] - files / sc.f_in).max() < 1e-6


def test_on_a_pack_file_the_default_is_mds_state(pack_scene):
    """md (``method: md``, the protocol alone) from the file's state against the default, on
    patterns a few flips and half the disks away from the file's own."""
    from granforce.dem.solve import SolverSettings, solve

    sc = pack_scene
    rng = np.random.default_rng(5)
    genomes = np.zeros((3, sc.n), np.uint8)
    genomes[0, rng.choice(sc.n, 3, replace=False)] = 1
    genomes[1, rng.choice(sc.n, 15, replace=False)] = 1
    genomes[2, rng.choice(sc.n, sc.n // 2, replace=False)] = 1
    default = solve(sc, genomes, SolverSettings(tol=1e-9))
    md = solve(sc, genomes, SolverSettings(method="md", tol=1e-9))
    assert default.converged.all() and md.converged.all()
    assert np.abs(default.forces - md.forces).max() < 1e-6


# --- export of a disk file with its own moduli and a load case with a point load (issue "A new
# user's week", item 5). The moduli 1, 1.7, 2.5 go round the disks; particle 12 is pressed. Every
# number checked below is the disk file's, the config's or computed here from them.
MODULI = (1.0, 1.7, 2.5)
PRESS = {12: (0.001, -0.005)}     # particle -> (fx, fy), k_soft D^2
TOP_LOAD = 0.01


def data_atoms(path) -> dict[int, int]:
    """atom id -> type, read from a data file's Atoms section (atom_style sphere)."""
    lines = path.read_text().splitlines()
    start = next(a for a, ln in enumerate(lines) if ln.split("#")[0].strip() == "Atoms") + 2
    n = int(next(ln.split()[0] for ln in lines if ln.strip().endswith(" atoms")))
    return {int(ln.split()[0]): int(ln.split()[1]) for ln in lines[start:start + n]}


def header_comments(path) -> list[str]:
    """The data file's comment lines before its counts."""
    out = []
    for ln in path.read_text().splitlines()[1:]:
        if ln.strip().endswith(" atoms"):
            break
        if ln.startswith("#"):
            out.append(ln[1:].strip())
    return out


@pytest.fixture(scope="module")
def moduli_export(tmp_path_factory):
    folder = tmp_path_factory.mktemp("moduli")
    modulus = [MODULI[a % 3] for a in range(23)]
    write_file(folder / "k.csv", lattice_rows(), extra=modulus, header="x,y,radius,stiffness")
    points = ", ".join(f"{p}: [{fx!r}, {fy!r}]" for p, (fx, fy) in PRESS.items())
    cfg = config(folder, f"scene:\n  disks: k.csv\n  load: {TOP_LOAD!r}\nload_cases:\n  - {{name: top}}\n"
                         f"  - {{name: pressed, points: {{{points}}}}}\n")
    data, vtu = folder / "s.data", folder / "s.vtu"
    assert run_cli(["export", cfg, "--genome", C_STAR, "--case", "pressed", "--lammps", str(data), "--vtk",
                    str(vtu)]) == 0
    return {"folder": folder, "data": data, "input": folder / "s.data.in", "vtu": vtu, "modulus": np.array(modulus),
            "stiff": np.array([int(b) for b in C_STAR]), "cfg": cfg}


def test_export_lammps_types_are_the_disk_files_moduli_soft_and_stiff(moduli_export):
    ex = moduli_export
    types = data_atoms(ex["data"])
    assert sorted(types) == list(range(1, 24))      # the lattice file: file row k is particle k is atom k
    # one type for each (modulus, bit) of the file and the pattern, and one (modulus, bit) for each type
    pairs = {(float(ex["modulus"][a - 1]), int(ex["stiff"][a - 1])) for a in types}
    by_type = {}
    for a, t in types.items():
        by_type.setdefault(t, set()).add((float(ex["modulus"][a - 1]), int(ex["stiff"][a - 1])))
    assert all(len(v) == 1 for v in by_type.values()) and len(by_type) == len(pairs) == 6
    counts = ex["data"].read_text().splitlines()
    assert "6 atom types" in counts    # soft and stiff of each of the 3 moduli
    # each type's k as the docs define it: the disk's modulus, times k_ratio 3 where the bit is stiff
    k_of = {t: m * (3.0 if bit else 1.0) for t, ((m, bit),) in by_type.items()}
    notes = header_comments(ex["data"])
    for t, k in k_of.items():
        (m, bit), = by_type[t]
        assert f"atom type {t}: {'stiff' if bit else 'soft'}, modulus {m!r}, k {k!r} k_soft" in notes
    # the pair coefficients: k_i k_j / (k_i + k_j) for every pair of types, in the header and in the input
    want = {(i, j): k_of[i] * k_of[j] / (k_of[i] + k_of[j]) for i in k_of for j in k_of if i <= j}
    got_header = {(int(w[1]), int(w[2])): float(w[5]) for w in (c.split() for c in notes if c.startswith("pair_coeff"))}
    law = "0 damping velocity tangential linear_nohistory 0 0"
    inp = ex["input"].read_text().splitlines()
    got_input = {}
    for ln in inp:
        w = ln.split()
        if w and w[0] == "pair_coeff":
            assert w[3] == "hertz" and " ".join(w[5:]) == law, ln
            got_input[(int(w[1]), int(w[2]))] = float(w[4])
    assert set(got_header) == set(got_input) == set(want) and len(want) == 21
    for key, k in want.items():
        assert got_header[key] == pytest.approx(k, rel=1e-15) and got_input[key] == got_header[key], key
    # the walls: every type's own k on the side walls and on the floor and top wall
    top = float(next(ln.split()[1] for ln in counts if ln.endswith("ylo yhi")))
    for t, k in k_of.items():
        assert f"group type{t} type {t}" in inp
        assert f"fix side{t} type{t} wall/gran granular hertz {k!r} {law} xplane 0.0 5.0" in inp
        assert f"fix floortop{t} type{t} wall/gran granular hertz {k!r} {law} yplane 0.0 {top!r}" in inp
    assert "read_data s.data" in inp and inp[-1] == "run 0"


def test_export_writes_the_configs_point_loads(moduli_export):
    ex = moduli_export
    notes = header_comments(ex["data"])
    (p, (fx, fy)), = PRESS.items()
    f_in = TOP_LOAD - fy
    assert f"point load: particle {p} (atom {p}): fx {fx!r} fy {fy!r}" in notes
    assert f"point loads (k_soft D^2, y up): 1; F_i = {f_in!r}" in notes
    first = ex["data"].read_text().splitlines()[0]
    assert f"--case pressed; load case pressed: top wall load {TOP_LOAD!r}, 1 point load" in first
    inp = ex["input"].read_text().splitlines()
    forces = [ln.split() for ln in inp if " addforce " in ln]
    assert forces == [["fix", f"load{p}", f"point{p}", "addforce", repr(fx), repr(fy), "0.0"]]
    assert f"group point{p} id {p}" in inp
    # the VTK's load array: the point load / F_i on its disk, nothing elsewhere
    meshio = pytest.importorskip("meshio")
    load = meshio.read(ex["vtu"]).point_data["load"]
    want = np.zeros_like(load)
    want[p - 1] = (fx / f_in, fy / f_in, 0.0)
    np.testing.assert_array_equal(load, want)


def test_export_of_the_lattice_keeps_its_two_types_and_no_point_loads(tmp_path, capsys):
    data = tmp_path / "s.data"
    assert run_cli(["export", str(ROOT / "configs" / "feasibility.yaml"), "--genome", "0" * 23, "--lammps",
                    str(data), "--json"]) == 0
    summary = json.loads(capsys.readouterr().out)
    assert summary["lammps_input"] == str(tmp_path / "s.data.in") and summary["case"] == "default"
    assert set(data_atoms(data).values()) == {1} and "2 atom types" in data.read_text().splitlines()
    notes = header_comments(data)
    assert "atom type 1: soft, modulus 1.0, k 1.0 k_soft" in notes
    assert "atom type 2: stiff, modulus 1.0, k 3.0 k_soft" in notes
    assert "point loads (k_soft D^2, y up): 0; F_i = 0.01" in notes
    assert " addforce " not in (tmp_path / "s.data.in").read_text()


def test_export_refuses_an_existing_lammps_input_and_an_unknown_case(tmp_path, capsys):
    feas = str(ROOT / "configs" / "feasibility.yaml")
    (tmp_path / "s.data.in").write_text("x")
    assert cli_error(capsys, ["export", feas, "--genome", "C*", "--lammps", str(tmp_path / "s.data"), "--vtk",
                              str(tmp_path / "s.vtp")]) == (
        f"{tmp_path / 's.data.in'}: output file exists; pass --overwrite to replace it")
    assert cli_error(capsys, ["export", feas, "--genome", "C*", "--case", "nope", "--lammps",
                              str(tmp_path / "t.data")]) == (
        f"--case nope: {feas} has no such load case (its cases: default)")
    assert sorted(p.name for p in tmp_path.iterdir()) == ["s.data.in"]


def test_lammps_runs_the_exported_input_to_the_solved_equilibrium(moduli_export, monkeypatch):
    """LAMMPS reads the data file through the input beside it: 6 atom types, the data file's
    types, and after ``run 0`` every disk's force (contacts, walls, the point load) balances to
    the solve's residual; without the point-load fix the pressed disk is off by exactly the press."""
    try:
        from tests.lammps_dem import import_lammps

        lammps = import_lammps()
    except ImportError as exc:
        pytest.skip(f"LAMMPS is not importable here ({exc}); pip install 'granforce[lammps]'")
    ex = moduli_export
    monkeypatch.chdir(ex["folder"])
    lmp = lammps(cmdargs=["-log", "none", "-screen", "none", "-nocite"])
    try:
        lmp.file(ex["input"].name)
        assert lmp.extract_global("ntypes") == 6 and lmp.get_natoms() == 23
        ids = np.asarray(lmp.numpy.extract_atom("id"))[:23]
        types = np.asarray(lmp.numpy.extract_atom("type"))[:23]
        assert dict(zip(ids.tolist(), types.tolist())) == data_atoms(ex["data"])
        (p, (fx, fy)), = PRESS.items()
        f_in = TOP_LOAD - fy

        def forces():
            f = np.asarray(lmp.numpy.extract_atom("f"))[:23]
            out = np.zeros((23, 2))
            out[ids - 1] = f[:, :2]
            return out

        f = forces()
        assert np.abs(f).max() < 1e-9 * f_in, np.abs(f).max() / f_in
        lmp.command(f"unfix load{p}")
        lmp.command("run 0")
        f = forces()
        np.testing.assert_allclose(f[p - 1], [-fx, -fy], rtol=0, atol=1e-9 * f_in)
        assert np.abs(np.delete(f, p - 1, axis=0)).max() < 1e-9 * f_in
    finally:
        lmp.close()
