"""Genomes: one character per particle, 1 = stiff, 0 = soft.

Particle p+1 of the paper is character p; index grows left to right, bottom to top.
"""
from __future__ import annotations

from typing import Sequence

import numpy as np

from granforce.errors import UserError


def parse_genome(text: str | Sequence[int] | np.ndarray, n: int | None = None, *, what: str = "genome") -> np.ndarray:
    """Return a genome as a uint8 array of 0/1, checking its length and characters. A string
    may also name one of the paper's packings (C*, C1*, C1*m, C2*: NAMED_GENOMES)."""
    if isinstance(text, str):
        s = text.strip()
        s = NAMED_GENOMES.get(s, s)
        bad = sorted(set(s) - {"0", "1"})
        names = ", ".join(NAMED_GENOMES)
        if bad and ("*" in s or s[:1] in "Cc"):
            raise UserError(f"{what} {_short(s)!r}: not a named packing; the names are {names}")
        if bad:
            raise UserError(f"{what} {_short(s)!r}: only the characters 0 and 1 are allowed, found {''.join(bad)!r} "
                            f"(or a named packing: {names})")
        arr = np.frombuffer(s.encode("ascii"), dtype=np.uint8) - ord("0")
    else:
        arr = np.asarray(text)
        if arr.ndim != 1 or not np.all((arr == 0) | (arr == 1)):
            raise UserError(f"{what} {arr!r}: must be a 1-D sequence of 0/1")
        arr = arr.astype(np.uint8)
    if n is not None and arr.size != n:
        raise UserError(f"{what} {_short(genome_to_str(arr))!r}: has {arr.size} characters, the scene has {n} particles")
    return arr.astype(np.uint8, copy=True)


def _short(s: str, limit: int = 60) -> str:
    """An echo of bad input that stays one readable line."""
    return s if len(s) <= limit else f"{s[:limit]}... ({len(s)} characters)"


def genome_to_str(genome: np.ndarray) -> str:
    return "".join("1" if b else "0" for b in np.asarray(genome).ravel())


def mirror_genome(genome: np.ndarray | str, rows: Sequence[int]) -> np.ndarray | str:
    """Mirror a packing left-right by reversing each row."""
    as_text = isinstance(genome, str)
    g = parse_genome(genome, sum(rows)) if as_text else np.asarray(genome)
    out = np.empty_like(g)
    start = 0
    for r in rows:
        out[..., start:start + r] = g[..., start:start + r][..., ::-1]
        start += r
    return genome_to_str(out) if as_text else out


def mirror_permutation(rows: Sequence[int]) -> np.ndarray:
    """Index map p -> mirror(p) of particle positions."""
    idx = np.arange(sum(rows))
    return mirror_genome(idx, rows)


def flips(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """Number of particles whose modulus differs (Hamming distance along the last axis)."""
    return np.count_nonzero(np.asarray(a) != np.asarray(b), axis=-1)


# Named packings of the paper, in the reference genome convention. Source: ../shared/reference/
# paper_optima.csv (C*, C1*, C2*, the optima of the authors' AFPO runs) and ../shared/reference/
# README.md (C1*m, the mirror image of C1* that the authors' Case III started from).
NAMED_GENOMES: dict[str, str] = {
    "C*": "00100011001010100110001",
    "C1*": "10101100101010011100101",
    "C1*m": "10101100101010111010100",
    "C2*": "01010111110101100101010",
}


def resolve_named(text: str) -> str | None:
    """The bits of a named packing, or None when ``text`` is not a known name."""
    return NAMED_GENOMES.get(text.strip())
