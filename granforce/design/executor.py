"""Where batches of solves run: in-process numba threads (the default) or a Dask cluster.

Every genome's solve is independent of the others in its batch, so how genomes are split
into tasks never changes a result: a Dask run is bit for bit the local run.
"""
from __future__ import annotations

from dataclasses import dataclass, field
from typing import Callable, Sequence

import numpy as np

from granforce.dem.scene import Scene
from granforce.dem.solve import SolverSettings, SolveResult, solve

# a solve costs ~0.1-0.3 ms; 4096 of them keep a task near a second, so the ~10 ms a Dask
# task costs stays around 1% (measured by benchmarks/dask_overhead.py)
DASK_CHUNK = 4096


def _concat(parts: Sequence[SolveResult], scene: Scene) -> SolveResult:
    fields = {name: np.concatenate([getattr(p, name) for p in parts]) for name in (
        "genomes", "q", "forces", "alt_forces", "status", "residual", "iterations", "stable", "multistable",
        "doubt", "decided_by_md", "rearranged", "overlap_max")}
    # the parts' own F_i: a composed scene in a fixed box has none, and its forces are in the law's units
    return SolveResult(load=parts[0].load, f_in=parts[0].f_in, **fields)


# a local batch is solved in chunks of this many genomes (about a second on two cores), so that
# Ctrl-C, which Python only sees between two calls into the compiled solver, stops a long batch
# within a chunk, and progress can be shown; the chunks' results are the batch's, bit for bit
LOCAL_CHUNK = 16384


class LocalExecutor:
    kind = "local"

    def solve(self, scene: Scene, genomes: np.ndarray, settings: SolverSettings,
              progress: Callable[[int, int], None] | None = None) -> SolveResult:
        n, chunk = len(genomes), LOCAL_CHUNK
        if n <= chunk:
            result = solve(scene, genomes, settings)
            if progress:
                progress(n, n)
            return result
        parts = []
        for lo in range(0, n, chunk):
            parts.append(solve(scene, genomes[lo:lo + chunk], settings))
            if progress:
                progress(min(n, lo + chunk), n)
        return _concat(parts, scene)

    def map(self, fn: Callable, items: Sequence, **kwargs) -> list:
        return [fn(item, **kwargs) for item in items]

    def close(self) -> None:
        pass


def _solve_task(genomes: np.ndarray, scene: Scene, settings: SolverSettings) -> SolveResult:
    return solve(scene, genomes, settings)


@dataclass
class DaskExecutor:
    """Genome batches as Dask tasks on the cluster at ``address`` (tcp://HOST:PORT)."""

    address: str
    chunk: int = DASK_CHUNK
    retries: int = 3
    _client: object = field(default=None, repr=False)
    kind: str = "dask"

    def __post_init__(self):
        from granforce.errors import UserError

        try:
            from distributed import Client
        except ImportError:
            raise UserError("the Dask executor needs the dask extra: pip install -e '.[dask]'") from None
        if "://" not in self.address or not self.address.split("://", 1)[1]:
            raise UserError(f"Dask scheduler address {self.address!r}: expected tcp://HOST:PORT")
        try:
            self._client = Client(self.address, timeout=10)
        except (OSError, ValueError, TypeError) as exc:
            raise UserError(f"cannot reach the Dask scheduler at {self.address}: {exc}") from None

    @property
    def client(self):
        return self._client

    def solve(self, scene: Scene, genomes: np.ndarray, settings: SolverSettings,
              progress: Callable[[int, int], None] | None = None) -> SolveResult:
        from distributed import as_completed

        chunks = [genomes[i:i + self.chunk] for i in range(0, len(genomes), self.chunk)] or [genomes]
        # the scene and settings (a few kB) travel inside every task rather than as scattered
        # data, which a dying worker could take with it
        futures = self._client.map(_solve_task, chunks, scene=scene, settings=settings, pure=False,
                                   retries=self.retries)
        order = {f.key: i for i, f in enumerate(futures)}
        parts: list = [None] * len(futures)
        done = 0
        for fut in as_completed(futures):
            parts[order[fut.key]] = fut.result()
            done += len(chunks[order[fut.key]])
            if progress:
                progress(done, len(genomes))
        return _concat(parts, scene)

    def map(self, fn: Callable, items: Sequence, **kwargs) -> list:
        futures = self._client.map(fn, list(items), pure=False, retries=self.retries, **kwargs)
        return self._client.gather(futures)

    def workers_used(self) -> set[str]:
        """Addresses of workers that ran our solve tasks (from the scheduler's task log)."""
        def collect(dask_scheduler):
            out = set()
            for ts in dask_scheduler.tasks.values():
                if ts.key and "_solve_task" in str(ts.key) and ts.who_has:
                    out |= {ws.address for ws in ts.who_has}
            return out

        return self._client.run_on_scheduler(collect)

    def close(self) -> None:
        if self._client is not None:
            self._client.close()


def make_executor(kind: str = "local", address: str | None = None):
    from granforce.errors import UserError

    if kind == "local" and not address:
        return LocalExecutor()
    if not address:
        raise UserError("executor kind 'dask' needs an address (tcp://HOST:PORT): --scheduler or executor.address")
    return DaskExecutor(address)
