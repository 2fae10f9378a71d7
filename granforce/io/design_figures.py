"""Figures of docs/design.md: the shield's force networks (the paper's Fig. 1B-C) and the
exact front of shield against power with the AFPO fronts over it."""
from __future__ import annotations

import numpy as np

from granforce.io.figures import _plt, _save, network_pair_figure


def shield_network_figure(path, sim, names, summary) -> None:
    """The certified optimum beside the all-soft packing, on one colour scale of the load each
    particle carries, particle 12 ringed."""
    from granforce.dem.contacts import contact_network

    scene = sim.scene
    states, titles = [], []
    loads = sim.case_loads(0)
    for name in ("optimum", "all-soft"):
        r = names.index(name)
        q = sim.result.q[r]
        g = sim.result.genomes[r]
        net = contact_network(q, scene.stiffness(g), scene.radius, scene.active, scene.width)
        states.append((q, g, net, loads.contact_sum[r]))
        value = summary["packings"][name][summary["objective"]]
        titles.append(f"{name}: largest force on 12 = {value:.4f} $F_i$")
    network_pair_figure(path, scene, states, titles, ringed=(11,),
                        suptitle="particle 12 shielded (left) and loaded (right); disk colour: load it carries")


def shield_front_figure(path, power: dict) -> None:
    """S12 against the number of soft particles: the exact front and each seed's archive front."""
    plt = _plt()
    fig, ax = plt.subplots(figsize=(6, 4.2))
    exact = power["exact"]
    ax.step([p["objectives"]["soft"] for p in exact], [p["objectives"]["S12"] for p in exact], where="post",
            color="black", lw=2, label=f"exact ({len(exact)} points)")
    for s, marker in zip(power.get("seeds", []), "osd^v"):
        ax.plot([p["objectives"]["soft"] for p in s["front"]], [p["objectives"]["S12"] for p in s["front"]],
                marker=marker, ls="none", ms=5, alpha=0.8,
                label=f"AFPO seed {s['seed']} (hypervolume {s['ratio']:.4f} of exact)")
    ax.set_xlabel("soft particles (power drawn)")
    ax.set_ylabel("largest contact force on particle 12 / $F_i$")
    ax.legend(fontsize=8)
    ax.set_title("shield against power (configs/shield_power.yaml)", fontsize=9)
    _save(fig, path)
