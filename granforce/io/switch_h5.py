"""The HDF5 layout of ``granforce switch --out`` (documented in docs/hdf5.md): the plan, the
TOPSIS ranking, and the fronts it was drawn from in the run-file layout, so that the file can
be given to ``topsis`` and ``switch --run`` again."""
from __future__ import annotations

import json

import numpy as np

from granforce.genome import parse_genome
from granforce.io.hdf5 import new_file, write_provenance, write_strings
from granforce.io.run_h5 import FRONT_GROUPS

FRESH_SEARCH = "none: a fresh search in this command (budget in population, generations)"


def write_switch(path, payload: dict, ranking, fronts: dict, config_text: str, seed) -> None:
    """``payload``: the plan as ``switch --json`` prints it; ``ranking``: the
    :class:`granforce.search.topsis.FrontRanking`; ``fronts``: ``{"archive"|"final": front}``."""
    with new_file(path) as h5:
        budget = {k: int(payload[k]) for k in ("population", "generations") if payload.get(k) is not None}
        write_provenance(h5, "switch", config_text, seed, source_run=payload["run"] or FRESH_SEARCH,
                         **budget)
        g = h5.create_group("plan")
        for key in ("from", "to", "objective", "normalize"):
            g.attrs[key] = payload[key]
        for key in ("score", "value_before", "value_after"):
            g.attrs[key] = float(payload[key])
        # the heat model's answer (docs/thermal.md); NaN where no schedule makes the switch
        for key in ("energy_J", "duration_s", "molten_s", "solidified_s", "holding_W_before", "holding_W_after"):
            g.attrs[key] = np.nan if payload[key] is None else float(payload[key])
        g.attrs["thermal_feasible"] = bool(payload["thermal_feasible"])
        g.attrs["thermal_reason"] = payload["thermal_reason"]
        g.attrs["schedule"] = json.dumps(payload["schedule"])
        g.attrs["peak_stiff_C"] = json.dumps(payload["peak_stiff_C"])
        g.attrs["weights"] = np.asarray(payload["weights"], float)
        g.create_dataset("heat", data=np.asarray(payload["heat"], np.int64))
        g.create_dataset("cool", data=np.asarray(payload["cool"], np.int64))
        g.create_dataset("forces_before", data=np.asarray(payload["forces_before"]))
        g.create_dataset("forces_after", data=np.asarray(payload["forces_after"]))
        r = h5.create_group("ranking")
        order = ranking.result.order
        write_strings(r, "genomes", [ranking.genomes[i] for i in order])
        r.create_dataset("flips", data=ranking.flips[order])
        r.create_dataset("value", data=ranking.values[order])
        r.create_dataset("score", data=ranking.result.scores[order])
        for which, front in fronts.items():
            f = h5.create_group(FRONT_GROUPS[which])
            f.create_dataset("genomes", data=np.stack([parse_genome(x) for x in front.genomes]))
            f.create_dataset("flips", data=np.asarray(front.flips, np.int64))
            f.create_dataset("value", data=np.asarray(front.values, float))
            f.attrs["force_objective"] = front.force_objective
            f.attrs["flips_objective"] = front.flips_objective
            f.attrs["start"] = front.start
