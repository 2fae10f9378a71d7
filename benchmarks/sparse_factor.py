"""One factorisation of a packing's Hessian against its size: the band Cholesky in genome order
(granforce.dem.linalg.banded, the 23-disk path's), the numeric refactorisations of granforce.dem.
sparse_ldl's two backends with their orders kept (QDLDL, AMD; CHOLMOD's supernodal Cholesky
through cvxopt, where installed), and scipy's splu (SuperLU, COLAMD).

Usage: python benchmarks/sparse_factor.py [--huge] [--repeat K]

The matrix is the Hessian at the pre-compressed start of a random pattern of the lattices of
benchmarks/scale.py (shifted to be positive definite, as Newton's first steps are), which has
every contact a solved state has. Times are the median of K CPU-time runs of one core: the
machine is shared, so quote the ratios of one run.
"""
from __future__ import annotations

import argparse
import os
import statistics
import sys
import time
from pathlib import Path

os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")   # one core: CHOLMOD's BLAS, before it loads

import numba
import numpy as np
import scipy.sparse as sp
import scipy.sparse.linalg as spla

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))
sys.path.insert(0, str(ROOT / "benchmarks"))

from granforce.dem.geometry.contacts import band_width  # noqa: E402
from granforce.dem.static.large import SparsePacking  # noqa: E402
from granforce.dem.linalg.banded import band_cholesky  # noqa: E402
from granforce.dem.relax.protocol import precompressed  # noqa: E402
from granforce.dem.linalg.sparse_hessian import diagonal, shift_diagonal  # noqa: E402
from granforce.dem.linalg.sparse_ldl import _CHOLMOD, _QDLDL, _cholmod  # noqa: E402
from scale import scene_for  # noqa: E402

SIZES = [(20, 21), (31, 33), (64, 63)]
HUGE = (127, 126)


def _timed(fn, repeat: int) -> float:
    out = []
    for _ in range(repeat):
        t = time.process_time()
        fn()
        out.append(time.process_time() - t)
    return statistics.median(out)


def measure(L: int, R: int, repeat: int) -> dict:
    scene = scene_for(L, R)
    k = scene.stiffness(np.random.default_rng(scene.n).integers(0, 2, scene.n).astype(np.uint8)).astype(float)
    q = precompressed(scene.q0, scene.radius, k, scene.f_in, scene.width, scene.n_bottom, 1.0)
    pk = SparsePacking(scene, k)
    pk.rebuild(q)
    pk.evaluate(q, np.zeros(scene.n_dof))
    data = pk.data.copy()
    shift_diagonal(scene.n_dof, pk.pattern.slot, data, 0.1 * float(diagonal(scene.n_dof, pk.pattern.slot, data).max()))
    upper = pk.pattern.matrix(data)
    full = (upper + upper.T - sp.diags(upper.diagonal())).tocsc()
    row = {"N": scene.n, "dofs": scene.n_dof, "nnz_upper": int(upper.nnz)}
    qd = _QDLDL(pk.pattern)
    qd.factor(data, 0.0, True)           # the symbolic part once, as a Newton run does
    row["qdldl_refactor_s"] = _timed(lambda: qd.factor(data, 0.0, False), repeat)
    row["qdldl_refactor_and_pivots_s"] = _timed(lambda: qd.factor(data, 0.0, True), repeat)
    cvx = _cholmod()
    row["cholmod_refactor_s"] = None
    if cvx is not None:
        cm = _CHOLMOD(pk.pattern, cvx)
        cm.factor(data, 0.0, False)
        row["cholmod_refactor_s"] = _timed(lambda: cm.factor(data, 0.0, False), repeat)
    row["splu_s"] = _timed(lambda: spla.splu(full, permc_spec="COLAMD"), repeat)
    w = band_width(pk.pairs, pk.npairs, q, scene.radius, scene.active)
    row["band_width"] = int(w)
    band = np.zeros((scene.n_dof, w))
    dense_upper = upper.tocsr()
    for r in range(scene.n_dof):
        lo, hi = dense_upper.indptr[r], dense_upper.indptr[r + 1]
        band[r, dense_upper.indices[lo:hi] - r] = dense_upper.data[lo:hi]
    row["band_cholesky_s"] = _timed(lambda: band_cholesky(band.copy(), 0.0, 0.0), repeat)
    row["band_over_qdldl"] = row["band_cholesky_s"] / row["qdldl_refactor_s"]
    return row


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--huge", action="store_true", help="add 15,939 disks")
    ap.add_argument("--repeat", type=int, default=5)
    a = ap.parse_args(argv)
    numba.set_num_threads(1)
    measure(10, 11, 1)     # compile
    print("| N | dofs | nnz (upper) | band width | band Cholesky | QDLDL refactor | QDLDL + pivots "
          "| CHOLMOD refactor | splu | band / QDLDL | QDLDL / CHOLMOD |")
    print("|---|---|---|---|---|---|---|---|---|---|---|")
    for L, R in SIZES + ([HUGE] if a.huge else []):
        r = measure(L, R, a.repeat)
        ms = {key: (f"{r[key] * 1e3:.3g} ms" if r[key] is not None else "not installed")
              for key in ("band_cholesky_s", "qdldl_refactor_s", "qdldl_refactor_and_pivots_s", "cholmod_refactor_s",
                          "splu_s")}
        ratio = f"{r['qdldl_refactor_s'] / r['cholmod_refactor_s']:.1f}x" if r["cholmod_refactor_s"] else "-"
        print(f"| {r['N']:,} | {r['dofs']:,} | {r['nnz_upper']:,} | {r['band_width']} | {ms['band_cholesky_s']} "
              f"| {ms['qdldl_refactor_s']} | {ms['qdldl_refactor_and_pivots_s']} | {ms['cholmod_refactor_s']} "
              f"| {ms['splu_s']} | {r['band_over_qdldl']:.1f}x | {ratio} |", flush=True)


if __name__ == "__main__":
    main()
