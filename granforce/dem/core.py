"""Which compiled kernels serve a scene: the one core's table of specialisations.

A scene is disks, a :class:`~granforce.dem.geometry.boundary.Boundary` and loads, and it names its
:class:`~granforce.dem.laws.Laws` (``scene.laws``, ``scene.boundary``). The solvers never branch
on a law inside a kernel: a branch per contact would cost the frictionless Hertz scene, the
one every design search runs millions of times, for laws it does not use, and a generic
kernel would sum in another order and move the certified 23-disk values by round-off. Each
combination the core supports is therefore its own kernel module, built from the same law and
geometry functions (inlined, so each module is the arithmetic it always was), and the scene's
laws pick the module here, once, before any kernel runs. Every frictionless combination without
a specialisation is served by the composed kernels (granforce.dem.composed), which do branch per
contact: a scene pays for the generality only where it needs it.
"""
from __future__ import annotations

import importlib

from granforce.dem.geometry.boundary import Boundary
from granforce.dem.laws import Laws

# (normal law, pair rules, friction, boundary x, boundary top) -> the kernels and what drives them
SPECIALISATIONS = (
    ("hertz", ("series",), False, "walls", "free", "granforce.dem.forces",
     "one genome: FIRE, flow, Newton, md (granforce.dem.solve); eight genomes a pass: granforce.dem.relax.lanes"),
    ("hertz", ("series",), True, "walls", "free", "granforce.dem.friction.md",
     "damped md with spins and contact history (granforce.dem.friction.ramp)"),
    ("harmonic", ("series", "equal_same"), False, "periodic", "fixed", "granforce.dem.periodic.kernels",
     "FIRE and Newton (granforce.dem.periodic.static), linear response and driven md (granforce.vibration)"),
)
# every other frictionless combination (any law, rule, x and top, disks of any sizes): kernels
# that branch per contact, which only the scenes without a specialisation pay for
COMPOSED = "granforce.dem.composed.kernels"


def kernel_module_name(laws: Laws, boundary: Boundary) -> str:
    """The module of the kernels for these laws and this boundary; a ValueError that lists the
    supported combinations where the core has none."""
    for normal, rules, frictional, x, top, module, _ in SPECIALISATIONS:
        if (laws.normal, laws.frictional, boundary.x, boundary.top) == (normal, frictional, x, top) \
                and laws.pair_rule in rules:
            return module
    if not laws.frictional:
        return COMPOSED
    have = "; ".join(f"{n} ({'/'.join(r)}){' with friction' if f else ''}, x {x}, top {t}"
                     for n, r, f, x, t, _, _ in SPECIALISATIONS)
    raise ValueError(f"no kernels for {laws.normal} contacts (pair stiffness {laws.pair_rule}"
                     f"{', with friction' if laws.frictional else ''}) with x {boundary.x} and a {boundary.top} top: "
                     f"the core has {have}")


def kernels(scene, friction=None):
    """The kernel module of ``scene`` (with ``friction`` as its tangential law, where given)."""
    laws = scene.laws if friction is None else scene.laws.with_tangential(friction)
    return importlib.import_module(kernel_module_name(laws, scene.boundary))


def require(scene, module: str, friction=None) -> None:
    """Raise ValueError where ``scene`` (with ``friction``) is not served by ``module``: a solver
    built on one specialisation refuses another scene's before its kernels read the wrong arrays."""
    laws = scene.laws if friction is None else scene.laws.with_tangential(friction)
    got = kernel_module_name(laws, scene.boundary)
    if got != module:
        raise ValueError(f"this solver runs {module}; the scene's {laws.normal} contacts, x {scene.boundary.x} and "
                         f"{scene.boundary.top} top need {got}")
