"""The HDF5 layout of ``granforce simulate`` (documented in docs/hdf5.md)."""
from __future__ import annotations

import json

import numpy as np

from granforce.dem.geometry.network import WALL_CODES, WALLS
from granforce.dem.solve import OVERLAP_BOUND
from granforce.io.hdf5 import new_file, write_network, write_provenance, write_strings


# What the writer compresses, and how (measured on 8,000 patterns, docs/performance.md): the
# forces are stored plain, since gzip saved 6% of their bytes (contact forces, contact_max and
# contact_sum: 10-27 us a pattern each, more than a fifth of a solve together); the particle
# numbers of the contacts and the flags are small integers, which byte shuffling and gzip at
# level 1 pack 20-40x in about a microsecond a pattern. Chunks of about a megabyte: h5py's
# automatic chunks of a few kilobytes cost a filter call each.
_CHUNK_BYTES = 1 << 20


def _plain(group, name: str, data):
    return group.create_dataset(name, data=data)


def _packed(group, name: str, data):
    """Shuffled and gzipped at level 1, in chunks of about _CHUNK_BYTES."""
    data = np.asarray(data)
    if data.size == 0:
        return group.create_dataset(name, data=data)
    row = max(1, data.nbytes // len(data))
    chunks = (max(1, min(len(data), _CHUNK_BYTES // row)),) + data.shape[1:]
    return group.create_dataset(name, data=data, chunks=chunks, compression="gzip", compression_opts=1, shuffle=True)


def _write_case(group, run, case: int) -> None:
    """A case's contact report: per particle loads, walls, and every contact (docs/hdf5.md)."""
    contacts = run.contacts(case)
    loads = run.case_loads(case)
    _plain(group, "contact_max", loads.contact_max)
    _plain(group, "contact_sum", loads.contact_sum)
    w = _plain(group, "walls", loads.walls)
    w.attrs["walls"] = list(WALLS)
    c = group.create_group("contacts")
    c.create_dataset("offsets", data=contacts.offsets)
    # people's numbering: particles 1..N, walls keep their negative codes
    _packed(c, "i", contacts.i + 1)
    _packed(c, "j", np.where(contacts.j >= 0, contacts.j + 1, contacts.j))
    _plain(c, "force", contacts.force)
    c.attrs["wall_codes"] = json.dumps({str(v): k for k, v in WALL_CODES.items()})
    c.attrs["numbering"] = "particles 1..N; walls -1 left, -2 right, -3 bottom, -4 top"


def _overlaps(group, values) -> None:
    """The largest overlap of each state, with the contact law's range it is held against."""
    ds = _plain(group, "overlap_max", np.asarray(values, dtype=np.float64))
    ds.attrs["bound"] = OVERLAP_BOUND
    ds.attrs["units"] = "D"


def write_simulation(path, run, cfg, config_text: str, cases=("default",)) -> None:
    r = run.result
    with new_file(path) as h5:
        write_provenance(h5, "simulate", config_text, seed=cfg.scene.seed, load=r.load,
                         solver=json.dumps(run.settings.__dict__),
                         main_table="genomes,forces,objectives,converged,stable,multistable,residual,iterations,overlap_max"
                         + (",feasible" if run.constrained else ""))
        _packed(h5, "genomes", r.genomes.astype(np.uint8))
        _plain(h5, "forces", r.forces)
        obj = _plain(h5, "objectives", run.objectives)
        write_strings(h5, "objective_names", [s.name for s in run.specs])
        obj.attrs["names"] = [s.name for s in run.specs]
        h5.create_dataset("converged", data=r.converged)
        h5.create_dataset("stable", data=r.stable)
        h5.create_dataset("multistable", data=r.multistable)
        h5.create_dataset("decided_by_md", data=r.decided_by_md)
        _packed(h5, "other_state_forces", r.alt_forces)   # NaN but for the multistable
        h5.create_dataset("status", data=r.status.astype(np.int8))
        h5.create_dataset("residual", data=r.residual)
        h5.create_dataset("iterations", data=r.iterations)
        h5.create_dataset("rearranged", data=r.rearranged)
        _overlaps(h5, r.overlap_max)
        _write_case(h5, run, 0)
        if run.bounds:
            b = h5.create_dataset("bound_values", data=run.bound_values)
            b.attrs["names"] = [spec.name for spec, _, _ in run.bounds]
            b.attrs["min"] = [lo for _, lo, _ in run.bounds]
            b.attrs["max"] = [hi for _, _, hi in run.bounds]
        if run.fixed:
            h5.attrs["fixed"] = json.dumps({str(p + 1): "stiff" if bit else "soft" for p, bit in sorted(run.fixed.items())})
        if run.constrained:
            h5.create_dataset("feasible", data=run.feasible)
        if len(run.results) > 1:
            h5.create_dataset("all_converged", data=run.converged)
            grp = h5.create_group("cases")
            grp.attrs["names"] = list(cases)
            for c, name in enumerate(cases):
                g = grp.create_group(name)
                rc = run.results[c]
                g.attrs["top_load"] = float(rc.load)
                g.attrs["f_in"] = float(rc.f_in)
                g.create_dataset("points", data=np.asarray(run.scenes[c].points))
                for key in ("forces", "converged", "stable", "multistable", "rearranged", "residual"):
                    g.create_dataset(key, data=getattr(rc, key))
                _overlaps(g, rc.overlap_max)
                _write_case(g, run, c)
        if len(r) == 1:
            n = run.scene.n
            q = r.q[0]
            h5.create_dataset("positions", data=np.stack([q[0:2 * n:2], q[1:2 * n:2]], axis=1))
            h5.create_dataset("radius", data=run.scene.radius)
            h5.attrs["top_wall_y"] = float(q[2 * n])
            net = run.network
            walls = {}
            for code, name in net.WALL_NAMES.items():
                sel = net.j == code
                walls[name] = np.bincount(net.i[sel], weights=net.force[sel], minlength=n)
            g = h5.create_group("wall_forces")
            for name, values in walls.items():
                g.create_dataset(name, data=values)
            write_network(h5.create_group("network"), net)
            h5.create_dataset("rattlers", data=run.rattlers.astype(np.int64))


def write_sweep(path, sweep, cfg, config_text: str) -> None:
    with new_file(path) as h5:
        write_provenance(h5, "simulate-sweep", config_text, seed=cfg.scene.seed, genome=sweep.genome,
                         main_table="loads,forces,converged,residual,network_changed,n_contacts,overlap_max")
        h5.create_dataset("loads", data=sweep.loads)
        h5.create_dataset("forces", data=sweep.forces)
        h5.create_dataset("converged", data=sweep.converged)
        h5.create_dataset("residual", data=sweep.residual)
        h5.create_dataset("network_changed", data=sweep.network_changed)
        h5.create_dataset("n_contacts", data=sweep.n_contacts)
        h5.create_dataset("buckled", data=sweep.buckled)
        if sweep.overlap_max is not None:
            _overlaps(h5, sweep.overlap_max)


def write_ramp(path, ramp, cfg, config_text: str) -> None:
    """A frictional load ramp (docs/hdf5.md, kind ``simulate-ramp``): one row per load step."""
    with new_file(path) as h5:
        fr = ramp.friction
        write_provenance(h5, "simulate-ramp", config_text, seed=cfg.scene.seed, genome=ramp.genome,
                         main_table="loads,forces,converged,residual,rearranged,top,sliding",
                         friction=json.dumps({"mu": fr.mu, "mu_wall": fr.mu_wall, "tangential": fr.tangential,
                                              "kt_ratio": fr.kt_ratio}),
                         ramp_steps=int(cfg.scene.ramp_steps), tol=float(cfg.solver.tol))
        for name in ("loads", "forces", "converged", "status", "residual", "steps", "rearranged", "buckled", "top",
                     "sliding", "q"):
            h5.create_dataset(name, data=getattr(ramp, name))
