"""The design of a vibration search as a genome row: uint8 (n + 2) = the stiffnesses in integer
tenths (10..100) and the two input particles (0-based). AFPO treats it like any genome (cache,
run file, resume); this class draws and mutates it with the authors' operator, through the
same ``sample`` / ``mutate`` / ``satisfied`` interface as the pattern constraints."""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from granforce.vibration.scene import K_MAX_TENTHS, K_MIN_TENTHS

K_PROBABILITY = 0.75
K_STEP_TENTHS = 1.0   # the normal step's standard deviation, 0.1 in k


@dataclass(frozen=True)
class DesignSpace:
    n: int
    source: int          # 0-based, as the other ports
    output: int          # response.output
    outputs: tuple = ()  # every gate objective's output: no input may sit on one

    empty = False

    @property
    def width(self) -> int:
        return self.n + 2

    def forbidden(self) -> set:
        return {self.source, self.output, *self.outputs}

    def sample(self, rng: np.random.Generator, count: int) -> np.ndarray:
        """k uniform on [1, 10] rounded to 0.1 (the authors' draw), two distinct free inputs."""
        out = np.empty((count, self.width), dtype=np.uint8)
        out[:, :self.n] = np.rint(rng.uniform(1.0, 10.0, size=(count, self.n)) * 10.0).astype(np.uint8)
        allowed = np.array([p for p in range(self.n) if p not in self.forbidden()])
        for r in range(count):
            out[r, self.n:] = rng.choice(allowed, 2, replace=False)
        return out

    def mutate(self, parents: np.ndarray, rate: float, rng: np.random.Generator) -> np.ndarray:
        """The authors' operator (``rate`` is not used): with probability 0.75 one particle's k
        moves by a normal step of sd 0.1, rounded to 0.1 and clipped to [1, 10], redrawn until
        it changes; otherwise one input, either with probability 1/2, moves to a particle that
        is neither input, the source nor an output. Drawn for all children at once."""
        children = parents.copy()
        m, n = children.shape[0], self.n
        on_k = rng.random(m) < K_PROBABILITY
        rows = np.flatnonzero(on_k)
        while rows.size:
            p = rng.integers(0, n, size=rows.size)
            new = np.clip(np.rint(children[rows, p].astype(float) + rng.normal(0.0, K_STEP_TENTHS, rows.size)),
                          K_MIN_TENTHS, K_MAX_TENTHS).astype(np.uint8)
            moved = new != children[rows, p]
            children[rows[moved], p[moved]] = new[moved]
            rows = rows[~moved]
        rows = np.flatnonzero(~on_k)
        if rows.size:
            which = n + (rng.random(rows.size) >= 0.5).astype(np.int64)
            free = np.array([q for q in range(n) if q not in self.forbidden()])
            pick = rng.integers(0, free.size - 2, size=rows.size)
            for r, w, t in zip(rows, which, pick):
                choices = free[(free != children[r, n]) & (free != children[r, n + 1])]
                children[r, w] = choices[t]
        return children

    def satisfied(self, genomes: np.ndarray) -> np.ndarray:
        g = np.atleast_2d(genomes)
        k = g[:, :self.n]
        ok = (k >= K_MIN_TENTHS).all(axis=1) & (k <= K_MAX_TENTHS).all(axis=1)
        a, b = g[:, self.n].astype(int), g[:, self.n + 1].astype(int)
        bad = set(self.forbidden())
        ok &= (a != b) & np.array([x not in bad and y not in bad for x, y in zip(a, b)])
        return ok

    def describe(self, genome: np.ndarray) -> dict:
        return describe_row(genome)


def design_label(design: dict) -> str:
    """A design on one line, as tables and run files write it: its stiffnesses over particles
    1..N, then its inputs (1..N)."""
    return (" ".join(f"{k:g}" for k in design["stiffness"]) + " | inputs "
            + ",".join(str(i) for i in design["inputs"]))


def describe_row(genome: np.ndarray) -> dict:
    """A design row's JSON form: stiffness over particles 1..N and inputs [I1, I2] (1..N)."""
    g = np.asarray(genome)
    n = g.shape[0] - 2
    return {"stiffness": [round(int(v) / 10.0, 1) for v in g[:n]],
            "inputs": [int(g[n]) + 1, int(g[n + 1]) + 1]}
