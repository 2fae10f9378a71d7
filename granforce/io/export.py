"""A scene and its solved state for other tools (``granforce export``, docs/scenes.md):

* a LAMMPS data file for ``atom_style sphere`` in 2D (``dimension 2``, ``read_data``): one atom
  per disk at its solved position, type 1 soft and 2 stiff, its diameter, and the density that
  gives it granforce's mass 1 (read_data takes it per volume, in 2D too: mass = density 4/3 pi
  r^3, checked against LAMMPS's rmass), the box the side walls, the floor and the top wall's
  solved height;
* VTK for ParaView: XML PolyData (.vtp, written here: meshio writes no PolyData), or meshio's
  XML unstructured grid (.vtu) or legacy file (.vtk), the same arrays in each: the
  disks as points (a vertex cell each) with ``radius``, ``stiffness`` (k / k_soft), ``force``
  (the sum of the magnitudes of the disk's contact forces / F_i) and ``particle`` (1..N), and
  every contact as a line with its normal ``force`` / F_i: between two disks' centres, or from
  a disk's centre to its contact point on a wall (an extra point with ``particle`` 0 and
  ``wall`` 1 left, 2 right, 3 bottom, 4 top).
"""
from __future__ import annotations

import os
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


def lammps_data(scene, q: np.ndarray, k: np.ndarray, genome: np.ndarray, title: str) -> str:
    n = scene.n
    x, y, top = q[0:2 * n:2], q[1:2 * n:2], float(q[2 * n])
    active = np.flatnonzero(scene.active)
    lines = [f"LAMMPS data file (atom_style sphere, dimension 2): {title}", "",
             f"{active.size} atoms", "2 atom types", "",
             f"0.0 {format_number(scene.width)} xlo xhi",
             f"0.0 {format_number(top)} ylo yhi",
             "-0.5 0.5 zlo zhi", "",
             "Atoms # sphere", ""]
    for a, i in enumerate(active, 1):
        r = float(scene.radius[i])
        lines.append(f"{a} {1 + int(genome[i] != 0)} {format_number(2 * r)} {format_number(3.0 / (4.0 * np.pi * r ** 3))} "
                     f"{format_number(x[i])} {format_number(y[i])} 0.0")
    return "\n".join(lines) + "\n"


def write_lammps(path: str | Path, scene, q, k, genome, title: str) -> None:
    text = lammps_data(scene, q, k, genome, title)
    _atomic(Path(path), lambda p: p.write_text(text))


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
    }
    cell_data = {"force": [loads.contact_sum[0][verts[:, 0]], f.astype(float)],
                 "wall": [np.zeros(verts.shape[0], np.int64), np.where(disk, 0, -j).astype(np.int64)]}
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
        _data_array(point_data, values, name)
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
