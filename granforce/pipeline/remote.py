"""Seeds of ``granforce evolve`` as Dask tasks: one task runs one seed's whole AFPO run on a
worker and writes that seed's run file, the file the local ``--seeds`` path would write.

A seed's run is deterministic (one numpy Generator from the seed; a genome's solve does not
depend on where it runs), and the run file commits a generation only after flushing it. So a
task that Dask re-runs after its worker died may continue the partial file its earlier attempt
left, or start it over when that file is unreadable, and still write the bits of an
uninterrupted run: no seed is lost, none is written twice.
"""
from __future__ import annotations

import uuid
from dataclasses import dataclass
from pathlib import Path
from typing import Callable, Optional, Sequence

from granforce.errors import UserError
from granforce.pipeline.evolve import EvolveSummary


@dataclass
class SeedRun:
    summary: EvolveSummary
    worker: str                          # address of the worker that finished the run
    recovered_after: Optional[int] = None  # a retry continued its predecessor's file after this generation
    restarted: bool = False              # a retry found its predecessor's file unreadable and started over

    def to_json(self) -> dict:
        out = self.summary.to_json()
        out["worker"] = self.worker
        if self.recovered_after is not None:
            out["recovered_after_generation"] = self.recovered_after
        if self.restarted:
            out["restarted"] = True
        return out


def _complete_generations(path, config_text: str, seed: int, population, generations) -> Optional[int]:
    """The last generation an earlier attempt committed to ``path``, or None when that file
    holds nothing to continue (killed before its first generation, or in mid-flush)."""
    from granforce.io.run_h5 import check_resumable

    try:
        attrs = check_resumable(path, "evolve", config_text, seed, population, generations)
    except UserError:
        return None
    done = int(attrs["generations_complete"])
    return done - 1 if done > 0 else None


class _Cancelled(Exception):
    """The client let go of the task (Ctrl-C, closed client): stop after this generation."""


def _current_worker():
    try:
        from distributed import get_worker

        return get_worker()
    except (ImportError, ValueError):   # called outside a Dask worker (tests, the Python API)
        return None


def _cancel_check(worker) -> Optional[Callable]:
    """A progress callback that stops the run once the scheduler has released its task: a
    running Python thread cannot be killed, and without this a cancelled seed would run to
    the end unseen. The run file is then left 'interrupted' and resumable."""
    if worker is None:
        return None
    try:
        key = worker.get_current_task()
    except Exception:   # noqa: BLE001 - no key, no check; the run simply goes to its end
        return None

    def check(_progress) -> None:
        ts = worker.state.tasks.get(key)
        if ts is None or ts.state in ("cancelled", "released", "forgotten"):
            raise _Cancelled(f"task {key} was cancelled")

    return check


def evolve_seed(config_text: str, seed: int, out_path, population: Optional[int] = None,
                generations: Optional[int] = None, resume: bool = False, overwrite: bool = False,
                threads: Optional[int] = None, config_name: str = "<config>"):
    """One seed's AFPO run: the body of a Dask task (top level, so it pickles by reference).

    ``out_path`` must be absolute and on a file system the workers share. Whoever submits the
    task has already refused or removed a file in the way (:func:`run_seeds` does), so a file
    found here without ``resume`` is the partial file of an earlier attempt whose worker died:
    it is continued when it is a readable prefix of this run, and replaced otherwise.

    Returns a :class:`SeedRun`, or a :class:`UserError` (returned, not raised, so that Dask
    does not retry a mistake that would only repeat).
    """
    from granforce.config import parse_config
    from granforce.pipeline.evolve import evolve

    worker = _current_worker()
    recovered_after = None
    restarted = False
    try:
        cfg = parse_config(config_text, config_name)
        leftover = not resume and out_path is not None and Path(out_path).exists()
        if leftover:
            recovered_after = _complete_generations(out_path, config_text, seed, population, generations)
            restarted = recovered_after is None

        def run(resume, overwrite):
            return evolve(cfg, config_text, seed, out_path, population=population, generations=generations,
                          resume=resume, overwrite=overwrite, progress=_cancel_check(worker), threads=threads)

        if recovered_after is None:
            summary = run(resume, overwrite or leftover)
        else:
            try:
                summary = run(True, False)
                # the user asked for a fresh run; that it took two attempts is reported apart
                summary.resumed_from_generation = None
                summary.evaluations_after_resume = None
            except (OSError, KeyError, ValueError, RuntimeError):
                # readable attributes over datasets damaged by a kill in mid-flush
                recovered_after, restarted = None, True
                summary = run(False, True)
    except UserError as exc:
        return exc
    return SeedRun(summary, worker.address if worker is not None else "local", recovered_after, restarted)


def run_seeds(client, config_text: str, seeds: Sequence[int], paths: Sequence, population: Optional[int] = None,
              generations: Optional[int] = None, resume: bool = False, overwrite: bool = False,
              threads: Optional[int] = None, retries: int = 3, config_name: str = "<config>",
              on_done: Optional[Callable[[SeedRun], None]] = None) -> list[SeedRun]:
    """Run every seed as one task on the cluster of ``client``; results in the order of ``seeds``.

    ``paths`` (one per seed, or None for no run file) are resolved here, as the workers run in
    other directories. With ``overwrite`` the old files go before any task starts, so that a
    task meeting a file knows it is its own earlier attempt's. ``on_done`` is called as each
    seed finishes. A worker that dies has its task re-run elsewhere by the scheduler (up to
    ``distributed.scheduler.allowed-failures`` times); ``retries`` re-runs a task that raised.
    """
    from distributed import KilledWorker, as_completed

    paths = [None if p is None else Path(p).resolve() for p in paths]
    if overwrite:
        for p in paths:
            if p is not None:
                p.unlink(missing_ok=True)
    token = uuid.uuid4().hex[:8]
    n = len(seeds)
    futures = client.map(
        evolve_seed, [config_text] * n, list(seeds), [None if p is None else str(p) for p in paths],
        population=population, generations=generations, resume=resume, overwrite=False, threads=threads,
        config_name=config_name, key=[f"granforce-evolve-seed{s}-{token}" for s in seeds], pure=False,
        retries=retries)
    index = {f.key: i for i, f in enumerate(futures)}
    results: list = [None] * n
    try:
        for fut in as_completed(futures):
            i = index[fut.key]
            try:
                r = fut.result()
            except KilledWorker:
                kept = (f"{paths[i]} keeps its complete generations: rerun with --resume" if paths[i] is not None
                        else "it had no run file")
                raise UserError(f"seed {seeds[i]}: the workers running it died too often "
                                f"(distributed.scheduler.allowed-failures); {kept}") from None
            if isinstance(r, UserError):
                raise r
            results[i] = r
            if on_done is not None:
                on_done(r)
    except BaseException:
        client.cancel(futures)
        raise
    return results
