"""The authors' driven-MD protocol, compiled: the reference a user runs to check a design.

Velocity Verlet from the static state at rest, dt = D / 40, unit masses. At step s the three
drives are put at x0 + A_d sin(w s dt), y0 (A_d = A for the source, bit x A for an input)
after the position update; drag -B v acts on every disk through its acceleration, with the
velocity of the step before. x(t) of the output is sampled every step; over the second half
of the run, |rfft| / samples on the axis 2 pi rfftfreq, linearly interpolated at w, gives
gain = |X_out| / (|X_source| + |X_in1| + |X_in2|), the FFTs of the prescribed drive
signals themselves (a resting input adds about zero).
"""
from __future__ import annotations

import numpy as np

from granforce.dem.periodic import kernels as kn
from granforce.dem.jit import kernel
from granforce.dem.periodic.scene import VibScene
from granforce.dem.periodic.static import MAX_PAIRS, StaticState
from granforce.vibration.drives import CASES, Drives

DT_RATIO = 40
STEPS = 10_000


@kernel
def driven_md(q0, n, diameter, lx, ly, k, tenths, rule, drives, amps, omega, drag, dt, steps, outputs, record):
    """record[s, j] = x of outputs[j] after the position update of step s.
    Returns the smallest contact count seen relative to the static state's (opened contacts)."""
    m = 2 * n
    q = q0.copy()
    v = np.zeros(m)
    acc = np.zeros(m)
    f = np.empty(m)
    pairs = np.empty((MAX_PAIRS, 2), dtype=np.int64)
    n_pairs = kn.build_list(q, n, diameter, lx, pairs)
    q_list = q.copy()
    c0 = kn.forces(q, f, n, diameter, lx, ly, k, tenths, rule, pairs, n_pairs)
    c_min = c0
    for s in range(steps):
        for a in range(m):
            q[a] += v[a] * dt + 0.5 * acc[a] * dt * dt
        phase = np.sin(omega * dt * s)
        for d in range(3):
            i = drives[d]
            q[2 * i] = q0[2 * i] + amps[d] * phase
            q[2 * i + 1] = q0[2 * i + 1]
        if kn.list_stale(q, q_list, n, diameter, lx):
            n_pairs = kn.build_list(q, n, diameter, lx, pairs)
            q_list[:] = q
        c = kn.forces(q, f, n, diameter, lx, ly, k, tenths, rule, pairs, n_pairs)
        if c < c_min:
            c_min = c
        for j in range(outputs.shape[0]):
            record[s, j] = q[2 * outputs[j]]
        for a in range(m):
            new = f[a] - drag * v[a]
            v[a] += 0.5 * (acc[a] + new) * dt
            acc[a] = new
    return c0 - c_min


def _spectrum_at(signal: np.ndarray, dt: float, omega: float) -> np.ndarray:
    """|rfft| / samples along the last axis, linearly interpolated at omega (bin 0 left out,
    as the authors do)."""
    size = signal.shape[-1]
    mag = np.abs(np.fft.rfft(signal, axis=-1)) / size
    axis = 2 * np.pi * np.fft.rfftfreq(size, dt)
    hi = int(np.searchsorted(axis, omega, side="right"))
    if hi < 2 or hi >= axis.size:
        raise ValueError(f"omega {omega:g} is outside the resolved band ({axis[1]:.3g}, {axis[-1]:.3g})")
    lo = hi - 1
    t = (omega - axis[lo]) / (axis[hi] - axis[lo])
    return mag[..., lo] + (mag[..., hi] - mag[..., lo]) * t


def md_band(scene: VibScene, steps: int = STEPS) -> tuple[float, float]:
    """The open interval of frequencies the finite run can resolve."""
    dt = scene.diameter / DT_RATIO
    axis = 2 * np.pi * np.fft.rfftfreq(steps - steps // 2, dt)
    return float(axis[1]), float(axis[-1])


def md_gains(scene: VibScene, state: StaticState, tenths: np.ndarray, drives: Drives, omegas, outputs,
             amplitude: float = 1e-3, drag: float = 1.0, steps: int = STEPS, with_opened: bool = False,
             dt: float | None = None):
    """(len(omegas), len(outputs), 4) gains by the authors' protocol; nan for an unconverged
    static state. With ``with_opened``, also the most contacts open at once, per omega and case.
    ``dt``: the time step (default the authors' D / 40), to measure the integrator's error."""
    omegas = np.atleast_1d(np.asarray(omegas, dtype=float))
    outputs = np.atleast_1d(np.asarray(outputs, dtype=np.int64))
    gains = np.full((omegas.size, outputs.size, 4), np.nan)
    opened = np.zeros((omegas.size, 4), dtype=np.int64)
    if not state.converged:
        return (gains, opened) if with_opened else gains
    tenths = np.ascontiguousarray(tenths, dtype=np.int64)
    from granforce.dem.compile_note import note_kernels

    note_kernels("the driven MD kernel", "about 10 s", (driven_md,))
    k = scene.k(tenths)
    dt = scene.diameter / DT_RATIO if dt is None else float(dt)
    half = steps // 2
    idx = drives.indices()
    record = np.empty((steps, outputs.size))
    ramp = np.arange(steps)
    for i, w in enumerate(omegas):
        for c, (a, b) in enumerate(CASES):
            amps = np.array([amplitude, a * amplitude, b * amplitude])
            opened[i, c] = driven_md(state.q, scene.n, scene.diameter, scene.lx, scene.ly, k, tenths,
                                     scene.pair_rule, idx, amps, float(w), float(drag), dt, int(steps), outputs,
                                     record)
            drive_x = amps[:, None] * np.sin(w * dt * ramp[None, half:]) + state.q[2 * idx][:, None]
            x_out = _spectrum_at(record[half:].T, dt, w)
            x_drv = _spectrum_at(drive_x, dt, w)
            gains[i, :, c] = x_out / x_drv.sum()
    return (gains, opened) if with_opened else gains
