"""The contact laws of the one physics core, as small inlined Numba functions.

A scene picks its laws: the normal law (``normal``: ``hertz``, the force paper's, or
``harmonic``, the vibration paper's) and the tangential one (``tangential``: none, or a
Coulomb history spring). Every kernel that sums forces, energies or stiffnesses calls these
functions, so a law is written once. They are inlined at Numba's level, so that a kernel
built on one law compiles to the arithmetic it had when the law was written into it: the
same bits, and a frictionless Hertz kernel carries nothing of the others.
"""
