"""The heat model's plan for Case III's largest switch, C1*m -> C2* (19 particles change):
its schedule, time, energy, holding powers and the hottest particle meant to stay stiff, at
the default constants (docs/thermal.md). Prints JSON.

    python benchmarks/thermal_switch.py [START] [TARGET]     (default C1*m C2*)
"""
from __future__ import annotations

import json
import sys

import granforce
from granforce.genome import resolve_named
from granforce.design.switching import switching_plan
from granforce.thermal import ThermalParams


def main(start: str = "C1*m", target: str = "C2*") -> dict:
    a, b = resolve_named(start) or start, resolve_named(target) or target
    plan = switching_plan(granforce.paper_scene(), a, b, thermal=ThermalParams())
    h = plan.heat_plan
    return {"from": start, "to": target, "heat": plan.heat, "cool": plan.cool, "feasible": h.feasible,
            "schedule": h.schedule.describe() if h.feasible else None, "duration_s": h.duration_s,
            "molten_s": h.molten_s, "solidified_s": h.solidified_s, "energy_J": h.energy_J,
            "holding_W_before": h.hold_start.power_W, "holding_W_after": h.hold_target.power_W,
            "hottest_stiff_C": max(h.peak_stiff_C.values(), default=None), "schedules_tried": h.tried,
            "balance_error": None if h.transient is None else h.transient.balance_error}


if __name__ == "__main__":
    print(json.dumps(main(*sys.argv[1:]), indent=1))
