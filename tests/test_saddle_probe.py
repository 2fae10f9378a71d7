"""The saddle probe of a frictional ramp (granforce.dem.friction.ramp._on_a_saddle): a mirror-symmetric state
is nudged on a copy and relaxed; it is a saddle if the copy settles more than 1e-4 D away.

The probe relaxes the copy at PROBE_DT_FACTOR md steps first and at md's own step only where the
copy does not come back there. The reference is the probe at md's step alone (the factor set to
1): the ramps must be the same to the bit. The pattern below is a real frictional saddle: at
mu = 0.01 the quasi-static ramp's state at 0.165 is mirror-symmetric and md's probe leaves it by
0.44 D (found by a scan of 7 mirror-symmetric patterns at mu 0.01-0.5, 2026-12-24, in which the
two probes agreed on all 2,353 probed states, md's ramps and the quasi-static ones).
"""
from __future__ import annotations

import functools

import numpy as np
import pytest

import granforce.dem.friction.ramp as ramp_module
from granforce.dem.laws.friction import Friction
from granforce.dem.scene import paper_scene
from granforce.dem.friction.ramp import frictional_ramp

LOADS = np.round(np.arange(1, 41) * 0.005, 10)   # configs/friction_ramp.yaml
C_STAR = "00100011001010100110001"
SADDLE = "11011000001110111111111"               # mirror-symmetric; a saddle at 0.165 under mu = 0.01
FIELDS = ("forces", "q", "steps", "residual", "converged", "buckled", "sliding", "status")


def _ramp(genome: str, mu: float):
    return frictional_ramp(paper_scene(float(LOADS[0])), genome, Friction(mu=mu, mu_wall=mu), LOADS, 1000, 1e-8,
                           solver="quasistatic")


@functools.lru_cache(maxsize=None)
def _reference(genome: str, mu: float):
    saved = ramp_module.PROBE_DT_FACTOR
    ramp_module.PROBE_DT_FACTOR = 1.0
    try:
        return _ramp(genome, mu)
    finally:
        ramp_module.PROBE_DT_FACTOR = saved


def _assert_same(ours, reference):
    for field in FIELDS:
        np.testing.assert_array_equal(getattr(ours, field), getattr(reference, field), err_msg=field)


@pytest.mark.parametrize("genome, mu", [(C_STAR, 0.3), (SADDLE, 0.01)])
def test_the_fast_probe_gives_the_ramp_of_mds_probe(genome, mu):
    _assert_same(_ramp(genome, mu), _reference(genome, mu))


def test_the_probe_finds_the_frictional_saddle():
    ramp = _ramp(SADDLE, 0.01)
    assert np.flatnonzero(ramp.buckled).tolist() == [int(np.flatnonzero(np.isclose(LOADS, 0.165))[0])]
    # nudged off it, the state is no longer mirror-symmetric
    step = int(np.flatnonzero(ramp.buckled)[0])
    scene = paper_scene(float(LOADS[step]))
    assert not ramp_module._mirror_symmetric(scene, ramp.q[step], ramp_module._mirror_of(scene))
    assert ramp_module._mirror_symmetric(scene, ramp.q[step - 1], ramp_module._mirror_of(scene))


def test_a_fast_step_past_verlets_limit_is_caught_by_mds_step(monkeypatch):
    # at 6 md steps the paper's scene is past Verlet's limit (omega dt = 2.0 at 0.2 F_i) and a
    # stable copy can settle far off; that verdict goes to md's step, so nothing changes
    monkeypatch.setattr(ramp_module, "PROBE_DT_FACTOR", 6.0)
    monkeypatch.setattr(ramp_module, "PROBE_FAST_STEPS", 5_000)
    verdicts = []
    probe = ramp_module._probe

    def recorded(scene, k, friction, state, dt, *rest):
        verdicts.append((dt, probe(scene, k, friction, state, dt, *rest)))
        return verdicts[-1][1]

    monkeypatch.setattr(ramp_module, "_probe", recorded)
    _assert_same(_ramp(SADDLE, 0.01), _reference(SADDLE, 0.01))
    md_dt = min(dt for dt, _ in verdicts)
    # md's step was asked more often than there are saddles: the fast step failed on stable states
    assert sum(dt == md_dt and verdict is False for dt, verdict in verdicts) >= 1
