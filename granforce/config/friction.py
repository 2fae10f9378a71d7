"""The ``scene.friction`` section of a config (docs/config.md, docs/solver.md "Friction"),
validated into :class:`granforce.dem.laws.friction.Friction`. Its own module, as the thermal
section's, so that config/schema.py need not grow by it."""
from __future__ import annotations

from typing import Literal

from pydantic import BaseModel, ConfigDict, Field

from granforce.dem.laws.friction import Friction

_DEFAULTS = Friction()


class FrictionConfig(BaseModel):
    # the same rules as every other section (config/schema.py): numbers are numbers, no NaN
    model_config = ConfigDict(extra="forbid", frozen=True, strict=True, allow_inf_nan=False)

    mu: float = Field(_DEFAULTS.mu, ge=0)
    mu_wall: float = Field(_DEFAULTS.mu_wall, ge=0)
    tangential: Literal["mindlin", "linear_history"] = _DEFAULTS.tangential
    kt_ratio: float = Field(_DEFAULTS.kt_ratio, gt=0)

    def law(self) -> Friction:
        return Friction(self.mu, self.mu_wall, self.tangential, self.kt_ratio)
