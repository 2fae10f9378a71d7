"""How every DEM kernel is compiled.

Numba's default error model checks each float division for a zero divisor so that it can raise
ZeroDivisionError like Python. That check is a branch per division, and it keeps LLVM from
vectorising any loop with a division in it; the force kernel spends about 15% of its time on
it. With numpy's error model a division by zero gives inf or nan, as IEEE arithmetic does, and
every other result is bit for bit the same. No kernel here divides by a quantity that can be
zero in a valid scene, and a non-finite residual is already a status of its own (NON_FINITE).
"""
from __future__ import annotations

from numba import njit

kernel = njit(cache=True, error_model="numpy")

# inlined into its caller at Numba's level, so that a constant argument (a loop bound) is a
# compile-time constant there
inlined_kernel = njit(cache=True, error_model="numpy", inline="always")

# releases the GIL, so that threads can run it side by side (granforce.dem.relax.batch)
nogil_kernel = njit(cache=True, nogil=True, error_model="numpy")
