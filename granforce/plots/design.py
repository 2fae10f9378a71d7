"""Figures of docs/design.md: the shield's force networks (the paper's Fig. 1B-C) and the
exact front of shield against power with the AFPO fronts over it."""
from __future__ import annotations

from granforce.plots.base import pyplot, save_figure
from granforce.plots.packing import network_pair_figure


def shield_network_figure(path, sim, names, summary) -> None:
    """The certified optimum beside the all-soft packing, on one colour scale of the load each
    particle carries, particle 12 ringed."""
    from granforce.dem.geometry.contacts import contact_network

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
        label = name if name != "optimum" or summary.get("certified") else "best found (AFPO)"
        titles.append(f"{label}: largest force on 12 = {value:.4f} $F_i$")
    network_pair_figure(path, scene, states, titles, ringed=(11,),
                        suptitle="particle 12 shielded (left) and loaded (right); disk colour: load it carries")


def shield_front_figure(path, power: dict) -> None:
    """S12 against the number of soft particles: the exact front and each seed's archive front."""
    plt = pyplot()
    fig, ax = plt.subplots(figsize=(6, 4.2))
    exact = power.get("exact")
    if exact:
        ax.step([p["objectives"]["soft"] for p in exact], [p["objectives"]["S12"] for p in exact], where="post",
                color="black", lw=2, label=f"exact ({len(exact)} points)")
    for s, marker, size in zip(power.get("seeds", []), "osd^v", (9, 6, 3, 3, 3)):
        hv = f"{s['ratio']:.4f} of exact" if s.get("ratio") is not None else f"{s['hypervolume']:.4f}"
        ax.plot([p["objectives"]["soft"] for p in s["front"]], [p["objectives"]["S12"] for p in s["front"]],
                marker=marker, ls="none", ms=size, mfc="none", label=f"AFPO seed {s['seed']} (hypervolume {hv})")
    ax.set_xlabel("soft particles (power drawn)")
    ax.set_ylabel("largest contact force on particle 12 / $F_i$")
    ax.legend(fontsize=8)
    ax.set_title("shield against power (configs/shield_power.yaml)", fontsize=9)
    save_figure(fig, path)


def router_front_figure(path, front: list, names: tuple, balanced: dict | None = None) -> None:
    """The router's exact front: the bottom force under 5 with the press on 19 against the one
    under 1 with the press on 23, the most even design marked."""
    plt = pyplot()
    fig, ax = plt.subplots(figsize=(5.2, 4.4))
    pts = sorted((p["objectives"][names[0]], p["objectives"][names[1]]) for p in front)
    ax.plot([a for a, _ in pts], [b for _, b in pts], "o-", color="black", ms=4, lw=1,
            label=f"exact front ({len(pts)} points)")
    if balanced:
        ax.plot([balanced["objectives"][names[0]]], [balanced["objectives"][names[1]]], "s", ms=10, mfc="none",
                color="tab:red", label="most even: " + balanced["genome"])
    ax.set_xlabel("$F_5 / F_i$, press on 19 (left case)")
    ax.set_ylabel("$F_1 / F_i$, press on 23 (right case)")
    ax.legend(fontsize=7)
    ax.set_title("force router (configs/router.yaml): both cases from one packing", fontsize=9)
    save_figure(fig, path)


def router_network_figure(path, sim, genome: str) -> None:
    """One packing under each press: the chain from the pressed corner crosses to the far side."""
    from granforce.dem.geometry.contacts import contact_network

    states, titles = [], []
    for case, (pressed, target) in enumerate(((19, 5), (23, 1))):
        scene, r = sim.scenes[case], sim.results[case]
        net = contact_network(r.q[0], scene.stiffness(r.genomes[0]), scene.radius, scene.active, scene.width)
        states.append((r.q[0], r.genomes[0], net, sim.case_loads(case).contact_sum[0]))
        titles.append(f"press on {pressed}: $F_{{{target}}} / F_i$ = {r.forces[0, target - 1]:.4f}")
    network_pair_figure(path, sim.scenes[0], states, titles, ringed=(18, 22, 0, 4),
                        suptitle=f"router {genome}: each press sent to the far bottom corner (ringed: pressed and target)")
