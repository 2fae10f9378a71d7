"""The ``thermal:`` section of a config (docs/thermal.md), validated into
:class:`granforce.thermal.params.ThermalParams`. Its own module so that config/schema.py, the
schema of every other section, need not grow by it."""
from __future__ import annotations

from typing import Literal, Optional

from pydantic import BaseModel, ConfigDict, Field

from granforce.thermal.params import ThermalParams

_DEFAULTS = ThermalParams()


class ThermalConfig(BaseModel):
    model_config = ConfigDict(extra="forbid", frozen=True)

    ambient_C: float = _DEFAULTS.ambient_C
    melt_C: float = _DEFAULTS.melt_C
    margin_C: float = Field(_DEFAULTS.margin_C, ge=0)
    heater_max_W: float = Field(_DEFAULTS.heater_max_W, gt=0)
    calibration_W: float = Field(_DEFAULTS.calibration_W, gt=0)
    calibration_C: float = _DEFAULTS.calibration_C
    loss_W_per_K: Optional[float] = Field(None, gt=0)
    thickness_mm: float = Field(_DEFAULTS.thickness_mm, gt=0)
    core_diameter_mm: float = Field(_DEFAULTS.core_diameter_mm, gt=0)
    core_thickness_mm: float = Field(_DEFAULTS.core_thickness_mm, gt=0)
    heat_capacity_J_per_K: Optional[float] = Field(None, gt=0)
    latent_J: Optional[float] = Field(None, ge=0)
    shell_conductivity_W_per_mK: float = Field(_DEFAULTS.shell_conductivity_W_per_mK, gt=0)
    conductance: Literal["contact", "constant"] = "contact"
    contact_W_per_K: Optional[float] = Field(None, ge=0)
    contact_scale: float = Field(1.0, ge=0)
    walls: bool = True

    def _values(self, diameter_mm: float) -> dict:
        values = self.model_dump()
        values["diameter_mm"] = float(diameter_mm)
        return values

    def problem(self, diameter_mm: float) -> str | None:
        """What makes these constants unusable with particles of this diameter, or None."""
        try:
            self.params(diameter_mm)
        except ValueError as exc:
            return str(exc)
        return None

    def params(self, diameter_mm: float) -> ThermalParams:
        """The model's constants; the particle diameter is the scene's (scene.units)."""
        return ThermalParams(**self._values(diameter_mm))
