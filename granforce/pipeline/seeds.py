"""Several seeds of an AFPO run: one after the other, side by side in local processes, or as
tasks on a Dask cluster (:mod:`granforce.pipeline.remote`). The Python API behind
``granforce evolve --seeds``; the command only validates its options and draws the progress.

Every path writes the same run file for a seed (a seed's run does not depend on where it
runs). The first Ctrl-C or SIGTERM stops each run after the generation in flight, so its file
stays resumable, and starts no seed still queued; a second one interrupts at once.
"""
from __future__ import annotations

import contextlib
import os
import re
import signal
import time
from dataclasses import dataclass, replace
from pathlib import Path
from typing import Callable, Optional, Sequence

from granforce.errors import UserError
from granforce.pipeline.evolve import Progress


@dataclass(frozen=True)
class SeedJob:
    """One seed's run, in a form that pickles to a worker process."""
    config_text: str
    config_name: str
    seed: int
    out: Optional[Path] = None
    population: Optional[int] = None
    generations: Optional[int] = None
    resume: bool = False
    overwrite: bool = False
    threads: Optional[int] = None
    forces: Optional[Path] = None   # an enumerate file whose table answers the evaluations


class SeedsInterrupted(KeyboardInterrupt):
    """Ctrl-C or SIGTERM stopped the seeds; ``not_started`` lists those that never began (their
    run files, if any, are as they were before the command)."""

    def __init__(self, not_started: Sequence[int]):
        super().__init__()
        self.not_started = list(not_started)


def seeds_of(cfg, seed: Optional[int], seeds: Optional[str]) -> list[int]:
    """The seeds of a run: --seed, or --seeds, or the config's afpo.seed."""
    if seed is not None and seeds is not None:
        raise UserError("give --seed or --seeds, not both")
    return parse_seeds(seeds) if seeds is not None else [cfg.afpo.seed if seed is None else seed]


def parse_seeds(text: str) -> list[int]:
    """'1-5', '1,3,7' or '1-3,9' -> a list of distinct seeds in the given order."""
    seeds: list[int] = []
    for part in text.split(","):
        part = part.strip()
        m = re.fullmatch(r"(\d+)(?:-(\d+))?", part)
        if not m:
            raise UserError(f"--seeds {text!r}: expected seeds like 1-5 or 1,3,7 (non-negative integers)")
        lo, hi = int(m.group(1)), int(m.group(2) or m.group(1))
        if hi < lo:
            raise UserError(f"--seeds {text!r}: the range {part} runs backwards")
        if hi - lo > 10_000:
            raise UserError(f"--seeds {text!r}: the range {part} is too long")
        for s in range(lo, hi + 1):
            if s not in seeds:
                seeds.append(s)
    return seeds


def seed_path(out: Optional[Path], seed: int, several: bool) -> Optional[Path]:
    """The run file of ``seed``: ``{seed}`` in ``out`` replaced (required with several seeds)."""
    if out is None:
        return None
    text = str(out)
    if several and "{seed}" not in text:
        raise UserError(f"--out {text}: with several seeds the file name must hold {{seed}}, e.g. runs/case1_{{seed}}.h5")
    return Path(text.replace("{seed}", str(seed)))


# what distributed.Client accepts for a scheduler; a malformed one would raise ValueError there
_ADDRESS = re.compile(r"(?:(?:tcp|tls|ws|wss|ucx)://)?(?:\[[0-9A-Fa-f:.]+\]|[^\s:/\[\]]+):\d{1,5}")


def dask_address(scheduler: Optional[str], cfg, config) -> Optional[str]:
    """The scheduler the seeds go to, or None to run them here (as make_executor decides)."""
    if scheduler is not None:
        where, address = "--scheduler", scheduler
    elif cfg.executor.kind == "dask" or cfg.executor.address:
        where, address = f"{config}: executor.address", cfg.executor.address
    else:
        return None
    if not address or not _ADDRESS.fullmatch(address):
        raise UserError(f"{where} {address!r}: expected a Dask scheduler address like tcp://HOST:PORT")
    return address


@contextlib.contextmanager
def sigterm_as_interrupt():
    """SIGTERM raises KeyboardInterrupt while the seeds run: the cluster and parallel paths
    wait interruptibly, and a terminated run then ends as Ctrl-C ends it."""
    def handler(signum, frame):
        raise KeyboardInterrupt

    try:
        previous = signal.signal(signal.SIGTERM, handler)
    except ValueError:  # not the main thread (e.g. under a test runner's thread)
        previous = None
    try:
        yield
    finally:
        if previous is not None:
            signal.signal(signal.SIGTERM, previous)


@contextlib.contextmanager
def stop_between_generations(stopped: Optional[Callable[[], bool]] = None):
    """The first Ctrl-C or SIGTERM asks the run to stop after the generation in flight: the
    progress callback raises KeyboardInterrupt there, where nothing is half written. (Raised
    straight from the signal handler it can land in a weakref callback, where Python ignores
    it and the run carries on.) A generation still running GRACE seconds later stops at its
    next checkpoint (granforce.search.stop). A second signal interrupts at once. ``stopped``:
    another way to be asked (the parent's Ctrl-C, in a worker), polled a few times a second."""
    from granforce.search.stop import listening

    state = {"asked_at": None, "polled": 0.0}

    def handler(signum, frame):
        if state["asked_at"] is not None:
            raise KeyboardInterrupt
        state["asked_at"] = time.monotonic()

    previous = {}
    for sig in (signal.SIGINT, signal.SIGTERM):
        try:
            previous[sig] = signal.signal(sig, handler)
        except ValueError:  # not the main thread (e.g. under a test runner's thread)
            pass

    def asked_at():
        if stopped is not None and state["asked_at"] is None:
            now = time.monotonic()
            if now - state["polled"] > 0.2:   # a call to the parent's manager: not at every checkpoint
                state["polled"] = now
                if stopped():
                    state["asked_at"] = now
        return state["asked_at"]

    def check():
        state["polled"] = 0.0
        if asked_at() is not None:
            raise KeyboardInterrupt

    try:
        with listening(asked_at):
            yield check
    finally:
        for sig, old in previous.items():
            signal.signal(sig, old)


def run_seed(job: SeedJob, report: Optional[Callable[[Progress], None]] = None,
             stopped: Optional[Callable[[], bool]] = None):
    """One seed's run (also the body of a worker process when seeds run side by side);
    ``stopped``: another way to be asked to stop (the parent's Ctrl-C, in a worker)."""
    from granforce.config import parse_config
    from granforce.pipeline.evolve import evolve

    cfg = parse_config(job.config_text, job.config_name)
    with stop_between_generations(stopped) as stop_if_asked:
        def cb(p):
            if report is not None:
                report(p)
            stop_if_asked()

        return evolve(cfg, job.config_text, job.seed, job.out, population=job.population,
                      generations=job.generations, resume=job.resume, overwrite=job.overwrite,
                      progress=cb, threads=job.threads, forces=job.forces)


def _compile_once(job: SeedJob) -> None:
    """With a cold kernel cache, compile here before the workers start: each would otherwise
    compile the same solver at the same time (a minute of every core's time, once per process)."""
    from granforce.dem.compile_note import solver_needs_compiling

    if job.forces is not None or not solver_needs_compiling():
        return
    import numpy as np

    from granforce.config import parse_config, scene_from_config, solver_settings
    from granforce.dem.solve import solve

    cfg = parse_config(job.config_text, job.config_name)
    if cfg.scene.friction is not None:   # its kernels are not the solver's; they compile on first use
        return
    scene = scene_from_config(cfg)
    solve(scene, np.zeros((1, scene.n), np.uint8), solver_settings(cfg, 1))


def _ignore_sigint() -> None:
    # between two seeds a worker has no handler of its own: Ctrl-C there would kill it and
    # break the pool; the parent decides instead, through the stop event
    signal.signal(signal.SIGINT, signal.SIG_IGN)


def _run_queued(job: SeedJob, queue, stop):
    if stop.is_set():
        return None   # queued when Ctrl-C came: never started
    return run_seed(job, queue.put, stop.is_set)


def _run_processes(jobs: Sequence[SeedJob], processes: int, on_progress):
    import multiprocessing as mp
    import threading
    from concurrent.futures import ProcessPoolExecutor

    ctx = mp.get_context("spawn")
    with ctx.Manager() as manager:
        queue = manager.Queue()

        def listen():
            while True:
                p = queue.get()
                if p is None:
                    return
                if on_progress is not None:
                    on_progress(p)

        th = threading.Thread(target=listen, daemon=True)
        th.start()
        stop = manager.Event()
        pool = ProcessPoolExecutor(max_workers=processes, mp_context=ctx, initializer=_ignore_sigint)
        try:
            # the pool hands a worker its next seed before the one in flight ends, so
            # cancelling the futures alone would still start a queued seed after Ctrl-C
            futures = [pool.submit(_run_queued, j, queue, stop) for j in jobs]
            try:
                results = [f.result() for f in futures]
            except KeyboardInterrupt:
                stop.set()
                pool.shutdown(wait=True, cancel_futures=True)
                raise SeedsInterrupted([j.seed for j, f in zip(jobs, futures) if _never_ran(f)]) from None
        finally:
            pool.shutdown(wait=True, cancel_futures=True)
            queue.put(None)
            th.join(timeout=5)
    return results


def _never_ran(future) -> bool:
    if future.cancelled():
        return True
    return future.done() and future.exception() is None and future.result() is None


def _run_one_by_one(jobs: Sequence[SeedJob], on_progress) -> list:
    results = []
    for k, job in enumerate(jobs):
        try:
            results.append(run_seed(job, on_progress))
        except KeyboardInterrupt:
            raise SeedsInterrupted([j.seed for j in jobs[k + 1:]]) from None
    return results


def _run_dask(address: str, jobs: Sequence[SeedJob], on_done):
    from granforce.pipeline.remote import run_seeds
    from granforce.design.executor import make_executor

    a = jobs[0]
    executor = make_executor("dask", address)
    try:
        runs = run_seeds(executor.client, a.config_text, [j.seed for j in jobs], [j.out for j in jobs],
                         population=a.population, generations=a.generations, resume=a.resume,
                         overwrite=a.overwrite, threads=a.threads, retries=executor.retries,
                         config_name=a.config_name, on_done=on_done)
    finally:
        executor.close()
    for r, j in zip(runs, jobs):
        r.summary.path = j.out   # as the user wrote it, not the resolved path the worker used
    return runs


def evolve_seeds(jobs: Sequence[SeedJob], processes: int = 1, scheduler: Optional[str] = None,
                 on_progress: Optional[Callable[[Progress], None]] = None,
                 on_done: Optional[Callable] = None) -> list:
    """Run every job; results in the order of ``jobs``.

    Here, each result is an :class:`~granforce.pipeline.evolve.EvolveSummary`; with ``processes`` > 1
    the seeds run side by side in spawned processes, each with its share of the cores unless
    the jobs name ``threads``. With a Dask ``scheduler`` each result is a
    :class:`~granforce.pipeline.remote.SeedRun` (the summary and the worker that ran it), and
    ``on_done`` is called as each seed finishes; ``on_progress`` receives every generation's
    :class:`~granforce.pipeline.evolve.Progress` (its ``seed`` says which run) on the local paths.
    """
    jobs = list(jobs)
    if not jobs:
        return []
    with sigterm_as_interrupt():
        if scheduler is not None:
            return _run_dask(scheduler, jobs, on_done)
        if processes > 1 and len(jobs) > 1:
            _compile_once(jobs[0])
            share = max(1, (os.cpu_count() or 1) // min(processes, len(jobs)))
            jobs = [j if j.threads is not None else replace(j, threads=share) for j in jobs]
            return _run_processes(jobs, processes, on_progress)
        return _run_one_by_one(jobs, on_progress)
