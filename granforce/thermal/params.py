"""The constants of the lumped thermal model, with where each default comes from.

One node per particle: its Field's metal core (isothermal: its conductivity, about 20 W/(m K),
is a hundred times the silicone's) and its Dragon Skin shell share one temperature. The core
melts on a plateau at ``melt_C``; heat leaves each particle to the air and the substrate through
one conductance (calibrated, below), to its neighbours and to the walls through the silicone at
each contact. docs/thermal.md lists every key; ``fit-thermal`` replaces the defaults from logs.
"""
from __future__ import annotations

import math
from dataclasses import dataclass

# Field's metal: 51% In, 32.5% Bi, 16.5% Sn by mass (its eutectic). Density, specific heat and
# latent heat by the rule of mixtures over the pure metals' values of the CRC Handbook
# ("Thermal and physical properties of pure metals": In 7.31 g/cm3, 0.233 J/(g K), 28.6 J/g;
# Bi 9.79, 0.122, 54.1; Sn 7.287, 0.227, 59.2). A eutectic's latent heat lies somewhat below
# its rule of mixtures, so LATENT is an upper estimate; fit-thermal measures it.
_FIELDS = {"In": (0.51, 7.31, 0.233, 28.6), "Bi": (0.325, 9.79, 0.122, 54.1), "Sn": (0.165, 7.287, 0.227, 59.2)}
CORE_DENSITY = 1e3 / sum(w / rho for w, rho, _, _ in _FIELDS.values())    # kg/m3, 7,960
CORE_SPECIFIC_HEAT = 1e3 * sum(w * c for w, _, c, _ in _FIELDS.values())  # J/(kg K), 196
CORE_LATENT = 1e3 * sum(w * h for w, _, _, h in _FIELDS.values())         # J/kg, 41,900
# Dragon Skin 10: specific gravity 1.07 (Smooth-On's technical bulletin); specific heat and
# conductivity of unfilled addition-cure silicone rubber, 1.2-1.5 J/(g K) and 0.15-0.25 W/(m K)
# in suppliers' tables (Smooth-On publishes neither), the middle taken
SHELL_DENSITY = 1070.0
SHELL_SPECIFIC_HEAT = 1300.0
SHELL_CONDUCTIVITY = 0.2


@dataclass(frozen=True)
class ThermalParams:
    """Every constant of the model (temperatures in C, powers in W, lengths in mm)."""

    ambient_C: float = 22.0
    melt_C: float = 62.0              # the paper: Field's metal melts at 62 C
    margin_C: float = 2.0             # soft: at or above melt + margin; stiff: at or below melt - margin
    heater_max_W: float = 5.0         # the most one heater gives (an assumption: the paper names 3.5 W in use)
    # the calibration of the loss to the surroundings: an isolated particle heated at
    # calibration_W settles at calibration_C, just above the melting point (the paper: about
    # 3.5 W melts a particle)
    calibration_W: float = 3.5
    calibration_C: float = 65.0
    loss_W_per_K: float | None = None          # replaces the calibration where given
    diameter_mm: float = 12.0                  # the paper: D = 12 mm
    thickness_mm: float = 6.0                  # the paper: 6 mm thick
    core_diameter_mm: float = 8.0              # not in the paper: a 2 mm shell
    core_thickness_mm: float = 4.0             # not in the paper: 1 mm of shell above and below
    heat_capacity_J_per_K: float | None = None  # replaces the materials' value where given
    latent_J: float | None = None               # replaces the materials' value where given
    shell_conductivity_W_per_mK: float = SHELL_CONDUCTIVITY
    conductance: str = "contact"               # "contact": scales with each contact's width; "constant"
    contact_W_per_K: float | None = None       # the conductance of every contact with conductance: constant
    contact_scale: float = 1.0                 # a factor on every contact's conductance (fit-thermal fits it)
    walls: bool = True                         # particles lose heat into the walls they touch

    def __post_init__(self):
        problems = self.problems()
        if problems:
            raise ValueError(problems[0])

    def problems(self) -> list[str]:
        """What makes these constants unusable, in the words of the config's keys."""
        out = self.model_problems()
        if not out and self.heater_max_W < self.hold_need_W:
            out.append(f"heater_max_W {self.heater_max_W:g} is below the {self.hold_need_W:.3g} W that any soft "
                       f"particle needs (loss {self.loss:.4g} W/K x {self.soft_rise_K:g} K): no pattern with a soft "
                       "particle could be held")
        return out

    def model_problems(self) -> list[str]:
        """What makes a transient of these constants meaningless: every problem but the heater
        check, which concerns holding patterns, not running given heater settings."""
        out = []
        positive = ("heater_max_W", "calibration_W", "diameter_mm", "thickness_mm", "core_diameter_mm",
                    "core_thickness_mm", "shell_conductivity_W_per_mK")
        for key in positive:
            if not getattr(self, key) > 0:
                out.append(f"{key} must be > 0, got {getattr(self, key):g}")
        for key in ("loss_W_per_K", "heat_capacity_J_per_K"):
            v = getattr(self, key)
            if v is not None and not v > 0:
                out.append(f"{key} must be > 0, got {v:g}")
        for key in ("latent_J", "contact_W_per_K", "contact_scale"):
            v = getattr(self, key)
            if v is not None and not v >= 0:
                out.append(f"{key} must be >= 0, got {v:g}")
        if not self.margin_C >= 0:
            out.append(f"margin_C must be >= 0, got {self.margin_C:g}")
        if not self.margin_C < self.melt_C - self.ambient_C:
            out.append(f"margin_C {self.margin_C:g} must be below melt_C - ambient_C = "
                       f"{self.melt_C - self.ambient_C:g} (a stiff particle at ambient would count as melting)")
        if self.loss_W_per_K is None and not self.calibration_C > self.melt_C:
            out.append(f"calibration_C {self.calibration_C:g} must be above melt_C {self.melt_C:g} "
                       "(the calibrating particle melts)")
        if self.core_diameter_mm >= self.diameter_mm:
            out.append(f"core_diameter_mm {self.core_diameter_mm:g} must be below diameter_mm {self.diameter_mm:g}")
        if self.core_thickness_mm > self.thickness_mm:
            out.append(f"core_thickness_mm {self.core_thickness_mm:g} must be at most thickness_mm "
                       f"{self.thickness_mm:g}")
        if self.conductance not in ("contact", "constant"):
            out.append(f"conductance must be contact or constant, got {self.conductance!r}")
        if self.conductance == "constant" and self.contact_W_per_K is None:
            out.append("conductance: constant needs contact_W_per_K")
        return out

    # ---- derived quantities (SI) -----------------------------------------------------------

    @property
    def core_mass_kg(self) -> float:
        r = self.core_diameter_mm * 0.5e-3
        return CORE_DENSITY * math.pi * r * r * self.core_thickness_mm * 1e-3

    @property
    def shell_mass_kg(self) -> float:
        r = self.diameter_mm * 0.5e-3
        volume = math.pi * r * r * self.thickness_mm * 1e-3 - self.core_mass_kg / CORE_DENSITY
        return SHELL_DENSITY * volume

    @property
    def capacity(self) -> float:
        """J/K of one particle, core and shell (the same in either phase of the core)."""
        if self.heat_capacity_J_per_K is not None:
            return float(self.heat_capacity_J_per_K)
        return self.core_mass_kg * CORE_SPECIFIC_HEAT + self.shell_mass_kg * SHELL_SPECIFIC_HEAT

    @property
    def latent(self) -> float:
        """J to melt one core."""
        if self.latent_J is not None:
            return float(self.latent_J)
        return self.core_mass_kg * CORE_LATENT

    @property
    def loss(self) -> float:
        """W/K from a particle to the air and the substrate (at ambient)."""
        if self.loss_W_per_K is not None:
            return float(self.loss_W_per_K)
        return self.calibration_W / (self.calibration_C - self.ambient_C)

    @property
    def shell_mm(self) -> float:
        """The silicone between a core and the particle's rim."""
        return 0.5 * (self.diameter_mm - self.core_diameter_mm)

    @property
    def soft_rise_K(self) -> float:
        """How far above ambient a soft particle must be held."""
        return self.melt_C + self.margin_C - self.ambient_C

    @property
    def stiff_rise_K(self) -> float:
        """How far above ambient a stiff particle may go."""
        return self.melt_C - self.margin_C - self.ambient_C

    @property
    def hold_need_W(self) -> float:
        """The least a soft particle's share of the holding power can be: whatever its
        neighbours do, it loses loss x soft_rise_K to the surroundings."""
        return self.loss * self.soft_rise_K

    def contact_conductance(self, half_width_mm):
        """W/K through a contact of half-width a between two particles: the silicone of both
        shells in series, a slab of area 2a x thickness and length 2 x shell; ``constant``:
        contact_W_per_K whatever the width. Either times contact_scale (fit-thermal's)."""
        if self.conductance == "constant":
            return self.contact_scale * self.contact_W_per_K + 0.0 * half_width_mm
        area = 2.0 * half_width_mm * self.thickness_mm * 1e-6
        return self.contact_scale * self.shell_conductivity_W_per_mK * area / (2.0 * self.shell_mm * 1e-3)

    def wall_conductance(self, half_width_mm):
        """W/K from a particle into a wall it touches (the wall at ambient): one shell, so
        twice a particle contact of the same width."""
        if not self.walls:
            return 0.0 * half_width_mm
        return 2.0 * self.contact_conductance(half_width_mm)
