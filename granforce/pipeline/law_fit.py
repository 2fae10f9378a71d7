"""Drive ``granforce fit-law``: every trial of the Instron files fitted by the Hertz law, in
groups (a file each, or a file's trials split by ranges), with the figure and the summary."""
from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path
from typing import Optional, Sequence

from granforce.experiments.instron.hertz import GroupFit, fit_trial, split_groups
from granforce.experiments.instron.readers import read_trials


def exponent_mean(group: GroupFit) -> float:
    """The group's mean free-fit exponent (a Hertzian contact has 1.5)."""
    return float(sum(t.exponent for t in group.trials) / len(group.trials))


def _trial_json(f) -> dict:
    return {"name": f.name, "k_MPa": f.k_MPa, "k_err_MPa": f.k_err_Pa / 1e6, "r2": f.r2, "rms_N": f.rms_N,
            "exponent": f.exponent, "exponent_err": f.exponent_err, "n_points": f.n_points}


@dataclass(frozen=True, eq=False)
class LawSummary:
    groups: list                  # GroupFit; the first is the reference (soft) one
    radius_mm: float
    window: tuple                 # the force window of the fit (N)
    temperatures: Optional[list]  # each group's (C), where they were given

    def to_json(self) -> dict:
        ref = self.groups[0]
        out = {
            "k_mean_MPa": ref.k_mean_MPa, "k_std_MPa": ref.k_std_MPa, "trials": [_trial_json(t) for t in ref.trials],
            "radius_mm": self.radius_mm, "window_N": list(self.window),
            "groups": [{"name": g.name, "k_mean_MPa": g.k_mean_MPa, "k_std_MPa": g.k_std_MPa,
                        "k_ratio": g.k_mean_MPa / ref.k_mean_MPa, "exponent_mean": exponent_mean(g),
                        "trials": [_trial_json(t) for t in g.trials]} for g in self.groups],
        }
        if len(self.groups) == 2:
            out["k_ratio"] = self.groups[1].k_mean_MPa / ref.k_mean_MPa
        if self.temperatures is not None:
            out["temperatures_C"] = self.temperatures
        return out

    def draw(self, path: Path, melting_C: float) -> None:
        """Force against indentation with the fits; with temperatures, k against them too (Fig. 3B/C)."""
        from granforce.plots.law import law_figure

        temps = self.temperatures
        law_figure(path, self.groups, self.radius_mm, temps, [g.trials for g in self.groups] if temps else None,
                   melting_C)


def fit_law(files: Sequence[Path], radius_mm: float, window: tuple, contact_force: float,
            ranges: Optional[list] = None, temperatures: Optional[list] = None) -> LawSummary:
    """Fit every trial of ``files``: one group a file, or with ``ranges`` (1-based, inclusive) the
    single file's trials split into groups, each labelled with its temperature where given."""
    kw = dict(radius_mm=radius_mm, window=tuple(window), contact_force=contact_force)
    groups: list[GroupFit] = []
    for f in files:
        fits = [fit_trial(t, **kw) for t in read_trials(f)]
        if ranges is None:
            groups.append(GroupFit(f.stem, fits))
            continue
        for (a, b), grp in zip(ranges, split_groups(fits, ranges)):
            label = f"{f.stem} {a}-{b}" + (f" ({temperatures[len(groups)]:g} C)" if temperatures else "")
            groups.append(GroupFit(label, grp))
    return LawSummary(groups, radius_mm, tuple(window), temperatures)
