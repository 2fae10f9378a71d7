"""The tangential law of a scene as its config gives it: :class:`Friction` (the law itself,
a Coulomb spring with history, is :mod:`granforce.dem.laws.tangential`)."""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from granforce.dem.laws.tangential import TANGENTIAL_MODELS, coulomb_spring, tangential_stiffness

__all__ = ["Friction", "TANGENTIAL_MODELS", "coulomb_spring", "tangential_stiffness"]


@dataclass(frozen=True)
class Friction:
    """The tangential law of a scene: disk-disk ``mu``, disk-wall ``mu_wall`` (the free top wall
    included), the spring model and its stiffness ratio to the normal law's k_eff."""

    mu: float = 0.3
    mu_wall: float = 0.3
    tangential: str = "mindlin"
    kt_ratio: float = 1.0

    def __post_init__(self):
        for name in ("mu", "mu_wall"):
            value = getattr(self, name)
            if not (np.isfinite(value) and value >= 0):
                raise ValueError(f"friction {name} {value!r} must be a number >= 0")
        if not (np.isfinite(self.kt_ratio) and self.kt_ratio > 0):
            raise ValueError(f"friction kt_ratio {self.kt_ratio!r} must be a number > 0")
        if self.tangential not in TANGENTIAL_MODELS:
            raise ValueError(f"friction tangential {self.tangential!r}: choose one of {', '.join(TANGENTIAL_MODELS)}")

    @property
    def mindlin(self) -> bool:
        return self.tangential == "mindlin"
