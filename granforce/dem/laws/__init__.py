"""The contact laws of the one physics core, as small inlined Numba functions, and
:class:`Laws`, the choice a scene makes among them.

A scene picks its laws: the normal law (``normal``: ``hertz``, the force paper's, or
``harmonic``, the vibration paper's, or ``linear``, the static gates' of Welch et al.), the rule that gives a pair its stiffness, and the
tangential law (``tangential``: none, or a Coulomb history spring). Every kernel that sums
forces, energies or stiffnesses calls the functions of :mod:`.normal` and :mod:`.tangential`,
so a law is written once. They are inlined at Numba's level, so that a kernel built on one law
compiles to the arithmetic it had when the law was written into it: the same bits, and a
frictionless Hertz kernel carries nothing of the others.
"""
from __future__ import annotations

from dataclasses import dataclass
from typing import TYPE_CHECKING, Optional

if TYPE_CHECKING:   # granforce.dem.laws.friction imports this package's tangential law
    from granforce.dem.laws.friction import Friction

NORMAL_LAWS = ("hertz", "harmonic", "linear")
PAIR_RULES = ("series", "equal_same")


@dataclass(frozen=True)
class Laws:
    """A scene's contact laws. ``tangential`` is the friction's parameters, or None for
    frictionless contacts (a zero mu still runs the history spring: it is a law, not a value)."""

    normal: str = "hertz"
    pair_rule: str = "series"
    tangential: Optional["Friction"] = None

    def __post_init__(self):
        if self.normal not in NORMAL_LAWS:
            raise ValueError(f"normal law {self.normal!r}: choose one of {', '.join(NORMAL_LAWS)}")
        if self.pair_rule not in PAIR_RULES:
            raise ValueError(f"pair stiffness {self.pair_rule!r}: choose one of {', '.join(PAIR_RULES)}")

    @property
    def frictional(self) -> bool:
        return self.tangential is not None

    def with_tangential(self, friction: Optional["Friction"]) -> "Laws":
        return Laws(self.normal, self.pair_rule, friction)
