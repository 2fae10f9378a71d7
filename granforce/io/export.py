"""A scene and its solved state for other tools (``granforce export``, docs/scenes.md):

* a LAMMPS data file for ``atom_style sphere`` in 2D (``dimension 2``, ``read_data``): one atom
  per disk at its solved position, its type (AtomTypes: type t of 1..M the soft disks of the
  scene's t-th distinct modulus, M + t the same stiff; the lattice: 1 soft, 2 stiff), its
  diameter, and the density that gives it granforce's mass 1 (read_data takes it per volume, in
  2D too: mass = density 4/3 pi r^3, checked against LAMMPS's rmass), the box the side walls,
  the floor and the top wall's solved height; its header comments state every type's modulus
  and k, the pair coefficients, the walls, the top wall's load and every point load;
* beside it, FILE.data.in: a LAMMPS input that reads the data file and sets the scene's model on
  it: ``pair_style granular`` with a Hertz ``pair_coeff`` for every pair of types (k_eff by the
  series rule), ``fix wall/gran`` per type for the walls (the top one held at its solved
  height), ``fix addforce`` for every point load, then ``run 0``;
* VTK for ParaView: XML PolyData (.vtp, written here: meshio writes no PolyData), or meshio's
  XML unstructured grid (.vtu) or legacy file (.vtk), the same arrays in each: the
  disks as points (a vertex cell each) with ``radius``, ``stiffness`` (k / k_soft), ``force``
  (the sum of the magnitudes of the disk's contact forces / F_i), ``particle`` (1..N) and
  ``load`` (the point load on the disk / F_i, a 3-vector), and every contact as a line with its
  normal ``force`` / F_i: between two disks' centres, or from a disk's centre to its contact
  point on a wall (an extra point with ``particle`` 0 and ``wall`` 1 left, 2 right, 3 bottom, 4
  top).
"""
from __future__ import annotations

import os
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from granforce.dem.disks import format_number
from granforce.errors import UserError

VTK_FORMATS = {".vtp": "vtp", ".vtu": "vtu", ".vtk": "vtk"}


def _atomic(path: Path, write) -> None:
    tmp = path.with_name(path.name + ".partial" + path.suffix)
    try:
        write(tmp)
        os.replace(tmp, path)
    except BaseException:
        tmp.unlink(missing_ok=True)
        raise


def vtk_format(path: Path) -> str:
    """The format of the suffix (vtp, or meshio's vtu and vtk); refuses another."""
    fmt = VTK_FORMATS.get(path.suffix.lower())
    if fmt is None:
        raise UserError(f"{path}: --vtk writes VTK PolyData (.vtp) or an unstructured grid (.vtu, or legacy .vtk); "
                        "name it so")
    return fmt


def lammps_input_path(data: str | Path) -> Path:
    """The LAMMPS input that ``--lammps FILE.data`` writes beside the data file: FILE.data.in."""
    data = Path(data)
    return data.with_name(data.name + ".in")


@dataclass(frozen=True)
class AtomTypes:
    """The LAMMPS atom types of a scene: type t (1..M) the soft disks of the t-th of the scene's
    distinct moduli (ascending; the lattice has one, 1), type M + t the same disks stiff (k_ratio
    times the modulus). Every pattern of the scene has the same types: a pattern is a retyping."""

    moduli: np.ndarray      # (M,) the distinct soft moduli, k / k_soft, ascending
    k_ratio: float

    @classmethod
    def of(cls, scene) -> "AtomTypes":
        modulus = np.ones(scene.n) if scene.modulus is None else np.asarray(scene.modulus, float)
        return cls(np.unique(modulus[np.asarray(scene.active, bool)]), float(scene.k_ratio))

    @property
    def count(self) -> int:
        return 2 * self.moduli.size

    @property
    def k(self) -> np.ndarray:
        """(2M,) each type's k / k_soft: as Scene.stiffness computes it, to the bit."""
        return np.concatenate([1.0 * self.moduli, self.k_ratio * self.moduli])

    def of_disks(self, scene, genome: np.ndarray) -> np.ndarray:
        """(n,) every particle's type (a vacancy's too, unused)."""
        modulus = np.ones(scene.n) if scene.modulus is None else np.asarray(scene.modulus, float)
        index = np.searchsorted(self.moduli, modulus)
        index = np.minimum(index, self.moduli.size - 1)   # a vacancy's modulus may be none of the others
        return 1 + index + self.moduli.size * (np.asarray(genome) != 0)

    def describe(self, t: int) -> str:
        m = self.moduli[(t - 1) % self.moduli.size]
        return (f"type {t}: {'soft' if t <= self.moduli.size else 'stiff'}, modulus {format_number(m)}, "
                f"k {format_number(self.k[t - 1])} k_soft")


def _hertz_law(k: float) -> str:
    # F = k sqrt(R_eff) d^1.5; no contact damping and no tangential force: granforce's frictionless Hertz law
    return f"hertz {format_number(k)} 0 damping velocity tangential linear_nohistory 0 0"


def pair_coefficients(types: AtomTypes) -> list[tuple[int, int, float]]:
    """(I, J, k_eff) for every pair of types I <= J: the series rule k_i k_j / (k_i + k_j) of
    granforce's Hertz law (granforce.dem.laws.normal.series)."""
    k = types.k
    return [(a + 1, b + 1, float(k[a] * k[b] / (k[a] + k[b]))) for a in range(k.size) for b in range(a, k.size)]


def point_loads(scene) -> list[tuple[int, int, float, float]]:
    """(particle 1..N, LAMMPS atom id, fx, fy) of every point load of the scene, in k_soft D^2."""
    atom = np.cumsum(np.asarray(scene.active, bool))   # active particle i is atom atom[i]
    pts = np.asarray(scene.points, float)
    return [(int(i) + 1, int(atom[i]), float(pts[i, 0]), float(pts[i, 1]))
            for i in np.flatnonzero(np.any(pts != 0.0, axis=1))]


def _check_laws(scene) -> None:
    laws = scene.laws
    if laws.normal != "hertz" or laws.pair_rule != "series" or laws.frictional:
        raise UserError("the LAMMPS export writes granforce's frictionless Hertz law with the series pair rule; "
                        f"this scene has {laws.normal} with the {laws.pair_rule} rule")


def _model_comments(scene, top: float, types: AtomTypes) -> list[str]:
    """What the data file's header states of the scene besides its atoms."""
    out = [f"atom {types.describe(t)}" for t in range(1, types.count + 1)]
    out += [f"pair_coeff {i} {j} hertz k_eff {format_number(k)}" for i, j, k in pair_coefficients(types)]
    mass = format_number(scene.mass[2 * scene.n])
    out.append(f"walls: side x = 0 and x = {format_number(scene.width)}, floor y = 0, top y = {format_number(top)} "
               f"(solved) under load {format_number(scene.load)} k_soft D^2 (mass {mass}); a wall's k is the disk's own")
    pts = point_loads(scene)
    out.append(f"point loads (k_soft D^2, y up): {len(pts)}; F_i = {format_number(scene.f_in)}")
    out += [f"point load: particle {p} (atom {a}): fx {format_number(fx)} fy {format_number(fy)}"
            for p, a, fx, fy in pts]
    return out


def lammps_data(scene, q: np.ndarray, genome: np.ndarray, title: str, input_name: str | None = None) -> str:
    """The data file: the title line, the scene's types, pair coefficients, walls and point
    loads as header comments, the counts, the box and one atom per disk."""
    _check_laws(scene)
    n = scene.n
    x, y, top = q[0:2 * n:2], q[1:2 * n:2], float(q[2 * n])
    active = np.flatnonzero(scene.active)
    types = AtomTypes.of(scene)
    kind = types.of_disks(scene, genome)
    head = [f"LAMMPS data file (atom_style sphere, dimension 2): {title}", ""]
    if input_name is not None:
        head.append(f"# {input_name}: the LAMMPS input that reads this file with the pair_coeff, fix wall/gran and "
                    "fix addforce lines below")
    head += [f"# {c}" for c in _model_comments(scene, top, types)]
    return data_file_body(head, types.count, scene.width, top, active, scene.radius, x, y, kind)


def data_file_body(head: list, type_count: int, width: float, top: float, active, radius, x, y, kind) -> str:
    """A 2D atom_style sphere data file: ``head`` (title and comments), the counts, the box up to
    ``top`` and one atom per active disk, of type ``kind[i]`` and unit density (mass 1 in 2D)."""
    lines = head + ["", f"{len(active)} atoms", f"{type_count} atom types", "",
                    f"0.0 {format_number(width)} xlo xhi",
                    f"0.0 {format_number(top)} ylo yhi",
                    "-0.5 0.5 zlo zhi", "",
                    "Atoms # sphere", ""]
    for a, i in enumerate(active, 1):
        r = float(radius[i])
        lines.append(f"{a} {int(kind[i])} {format_number(2 * r)} {format_number(3.0 / (4.0 * np.pi * r ** 3))} "
                     f"{format_number(x[i])} {format_number(y[i])} 0.0")
    return "\n".join(lines) + "\n"


def lammps_input(scene, q: np.ndarray, data_name: str, title: str) -> str:
    """The input beside the data file: read_data, and the scene's model on it: pair_style
    granular and a pair_coeff for every pair of types, a fix wall/gran per type for the side
    walls and for the floor and the top wall (held at its solved height), and a fix addforce
    for every point load. Ends with ``run 0``: the forces of the solved state, which balance."""
    _check_laws(scene)
    n = scene.n
    top = float(q[2 * n])
    types = AtomTypes.of(scene)
    w, t = format_number(scene.width), format_number(top)
    c = [f"# LAMMPS input for {data_name}: {title}",
         f"# run it in the folder of {data_name}: lmp -in {Path(data_name).name}.in (or include its lines in your own)",
         "# granforce's units: lengths in D (the mean diameter), stiffness in k_soft, mass 1 per disk, forces in "
         "k_soft D^2",
         "units lj", "dimension 2", "atom_style sphere", "boundary f f p", "comm_modify vel yes",
         f"read_data {data_name}", ""]
    c += [f"# {types.describe(t_)}" for t_ in range(1, types.count + 1)]
    c += ["# Hertz contacts: F = k_eff sqrt(R_eff) d^1.5, k_eff = k_i k_j / (k_i + k_j), frictionless and undamped",
          "pair_style granular"]
    c += [f"pair_coeff {i} {j} {_hertz_law(k)}" for i, j, k in pair_coefficients(types)]
    c += ["neighbor 0.3 bin", "",
          "# walls: F = k_i sqrt(R_i) d^1.5 (the disk's own k); "
          f"side walls x = 0 and x = {w}, floor y = 0, top y = {t}",
          f"# the top wall is held at its solved height; in granforce it is free under load "
          f"{format_number(scene.load)} (mass {format_number(scene.mass[2 * n])}): to free it, carry the plane on a "
          "dummy atom pushed by the load (fix wall/gran/region; docs/scenes.md)"]
    for t_, k in enumerate(types.k, 1):
        law = _hertz_law(k)
        c += [f"group type{t_} type {t_}",
              f"fix side{t_} type{t_} wall/gran granular {law} xplane 0.0 {w}",
              f"fix floortop{t_} type{t_} wall/gran granular {law} yplane 0.0 {t}"]
    pts = point_loads(scene)
    c += ["", f"# point loads (k_soft D^2, y up): {len(pts)}; F_i = top load - sum of fy = {format_number(scene.f_in)}"]
    for p, a, fx, fy in pts:
        c += [f"# particle {p}", f"group point{p} id {a}",
              f"fix load{p} point{p} addforce {format_number(fx)} {format_number(fy)} 0.0"]
    c += ["", "fix flat all enforce2d", "run 0"]
    return "\n".join(c) + "\n"


def write_lammps(path: str | Path, scene, q, genome, title: str) -> Path:
    """The data file and its input (lammps_input_path), both or neither; returns the input's path."""
    path = Path(path)
    companion = lammps_input_path(path)
    return write_pair(path, lammps_data(scene, q, genome, title, companion.name),
                      lammps_input(scene, q, path.name, title))


def write_pair(path: str | Path, data: str, deck: str) -> Path:
    """A data file and its input (lammps_input_path) written both or neither; returns the input's path."""
    path = Path(path)
    companion = lammps_input_path(path)
    texts = [(path, data), (companion, deck)]
    done = []
    try:
        for target, text in texts:
            tmp = target.with_name(target.name + ".partial" + target.suffix)
            done.append(tmp)
            tmp.write_text(text)
        for (target, _), tmp in zip(texts, done):
            os.replace(tmp, target)
    except BaseException:
        for tmp in done:
            tmp.unlink(missing_ok=True)
        raise
    return companion


def vtk_mesh(scene, q: np.ndarray, k: np.ndarray, contacts, loads):
    """The meshio Mesh of one solved state: ``contacts`` (granforce.dem.geometry.network.Contacts) and
    ``loads`` (Loads) of that one state."""
    import meshio

    n = scene.n
    x, y, top = q[0:2 * n:2], q[1:2 * n:2], float(q[2 * n])
    i, j, f = contacts.i, contacts.j, contacts.force
    disk = j >= 0
    w = np.flatnonzero(~disk)
    code = -j[w]                      # 1 left, 2 right, 3 bottom, 4 top
    wx = np.select([code == 1, code == 2], [0.0, scene.width], x[i[w]])
    wy = np.select([code == 3, code == 4], [0.0, top], y[i[w]])
    points = np.zeros((n + w.size, 3))
    points[:n, 0], points[:n, 1] = x, y
    points[n:, 0], points[n:, 1] = wx, wy
    ends = np.where(disk, j, 0)
    ends[w] = n + np.arange(w.size)
    lines = np.stack([i, ends], axis=1).astype(np.int64)
    verts = np.flatnonzero(scene.active)[:, None].astype(np.int64)
    wall = np.zeros(n + w.size, np.int64)
    wall[n:] = code
    particle = np.zeros(n + w.size, np.int64)
    particle[:n] = np.arange(1, n + 1)
    pad = np.zeros(w.size)
    point_data = {
        "radius": np.concatenate([scene.radius, pad]),
        "stiffness": np.concatenate([np.asarray(k, float), pad]),
        "force": np.concatenate([loads.contact_sum[0], pad]),
        "particle": particle, "wall": wall,
        "load": np.concatenate([np.column_stack([scene.points / scene.f_in, np.zeros(n)]), np.zeros((w.size, 3))]),
    }
    cell_data = {"force": [loads.contact_sum[0][verts[:, 0]], f.astype(float)],
                 "wall": [np.zeros(verts.shape[0], np.int64), np.where(disk, 0, -j).astype(np.int64)]}
    tangential = getattr(contacts, "tangential", None)
    if tangential is not None:
        # a frictional state: each contact's spring force along its tangent (signed, z x n)
        cell_data["tangential"] = [np.zeros(verts.shape[0]), np.asarray(tangential, float)]
    return meshio.Mesh(points, [("vertex", verts), ("line", lines)], point_data=point_data, cell_data=cell_data)


def _data_array(parent, values: np.ndarray, name: str | None = None, components: int = 1):
    import xml.etree.ElementTree as ET

    values = np.asarray(values)
    kind = "Float64" if values.dtype.kind == "f" else "Int64"
    attrs = {"type": kind, "format": "ascii"}
    if name is not None:
        attrs["Name"] = name
    if components > 1:
        attrs["NumberOfComponents"] = str(components)
    node = ET.SubElement(parent, "DataArray", attrs)
    node.text = " ".join(format_number(v) if kind == "Float64" else str(int(v)) for v in values.reshape(-1))


def polydata(mesh) -> str:
    """VTK's XML PolyData of the mesh of ``vtk_mesh``: its points, the vertex cells as Verts and
    the lines as Lines (VTK orders a PolyData's cells verts then lines, as the mesh's blocks are),
    point data as it is and each cell array the blocks' arrays end to end. ASCII, every float to
    the bit (repr)."""
    import xml.etree.ElementTree as ET

    verts, lines = mesh.cells_dict["vertex"], mesh.cells_dict["line"]
    root = ET.Element("VTKFile", {"type": "PolyData", "version": "0.1", "byte_order": "LittleEndian"})
    piece = ET.SubElement(ET.SubElement(root, "PolyData"), "Piece", {
        "NumberOfPoints": str(len(mesh.points)), "NumberOfVerts": str(len(verts)), "NumberOfLines": str(len(lines)),
        "NumberOfStrips": "0", "NumberOfPolys": "0"})
    point_data = ET.SubElement(piece, "PointData")
    for name, values in mesh.point_data.items():
        values = np.asarray(values)
        _data_array(point_data, values, name, 1 if values.ndim == 1 else values.shape[1])
    cell_data = ET.SubElement(piece, "CellData")
    for name, blocks in mesh.cell_data.items():
        _data_array(cell_data, np.concatenate([np.asarray(b) for b in blocks]), name)
    _data_array(ET.SubElement(piece, "Points"), np.asarray(mesh.points, float), components=3)
    for tag, cells in (("Verts", verts), ("Lines", lines)):
        node = ET.SubElement(piece, tag)
        _data_array(node, np.asarray(cells, np.int64), "connectivity")
        _data_array(node, np.arange(1, len(cells) + 1, dtype=np.int64) * cells.shape[1], "offsets")
    ET.indent(root)
    return '<?xml version="1.0"?>\n' + ET.tostring(root, encoding="unicode") + "\n"


def write_vtk(path: str | Path, scene, q, k, contacts, loads) -> None:
    path = Path(path)
    fmt = vtk_format(path)
    mesh = vtk_mesh(scene, q, k, contacts, loads)
    if fmt == "vtp":
        text = polydata(mesh)
        _atomic(path, lambda p: p.write_text(text))
    else:
        _atomic(path, lambda p: mesh.write(p, file_format=fmt))
