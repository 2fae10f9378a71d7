"""A scene and its solved state for other tools (``granforce export``, docs/scenes.md):

* a LAMMPS data file for ``atom_style sphere`` in 2D (``dimension 2``, ``read_data``): one atom
  per disk at its solved position, type 1 soft and 2 stiff, its diameter, and the density that
  gives it granforce's mass 1 (read_data takes it per volume, in 2D too: mass = density 4/3 pi
  r^3, checked against LAMMPS's rmass), the box the side walls, the floor and the top wall's
  solved height;
* VTK for ParaView, written by meshio as an XML unstructured grid (.vtu, or legacy .vtk): the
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

VTK_FORMATS = {".vtu": "vtu", ".vtk": "vtk"}


def _atomic(path: Path, write) -> None:
    tmp = path.with_name(path.name + ".partial" + path.suffix)
    try:
        write(tmp)
        os.replace(tmp, path)
    except BaseException:
        tmp.unlink(missing_ok=True)
        raise


def vtk_format(path: Path) -> str:
    """meshio's format name for the suffix; refuses one it does not write."""
    fmt = VTK_FORMATS.get(path.suffix.lower())
    if fmt is None:
        raise UserError(f"{path}: --vtk writes a VTK unstructured grid, which ParaView opens as it does PolyData; "
                        "name it .vtu (XML) or .vtk (legacy)")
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
    """The meshio Mesh of one solved state: ``contacts`` (granforce.dem.network.Contacts) and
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


def write_vtk(path: str | Path, scene, q, k, contacts, loads) -> None:
    path = Path(path)
    fmt = vtk_format(path)
    mesh = vtk_mesh(scene, q, k, contacts, loads)
    _atomic(path, lambda p: mesh.write(p, file_format=fmt))
