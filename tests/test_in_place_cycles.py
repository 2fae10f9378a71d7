"""Cycles in place (granforce.design.in_place.cycle_in_place, `granforce switch --cycles K`): A to B
to A, K times, each switch from the end of the one before. Frictionless, with unique states at
both ends, every arrival is the fresh state and every return A's own: the drift is round-off."""
from __future__ import annotations

import json

import numpy as np
import pytest

from granforce.genome import NAMED_GENOMES
from tests.conftest import ROOT, run_cli
from tests.test_in_place import hertz_overlap, one_disk

CASE3 = str(ROOT / "configs" / "case3.yaml")


def test_one_disk_cycled_returns_to_hertz():
    """Stiff to soft to stiff, three times: 6 legs, every end on Hertz's overlap at its k, the
    returns no further from the start's state than the solver's tolerance."""
    from granforce.design.in_place import cycle_in_place

    r = cycle_in_place(one_disk(), "1", "0", 3, steps=4)
    assert r.cycles == 3 and len(r.legs) == 6 and len(r.drift) == 3
    assert [(leg.start, leg.target) for leg in r.legs] == [("1", "0"), ("0", "1")] * 3
    for c, leg in enumerate(r.legs):
        assert leg.same_state and not leg.failed
        assert abs((0.5 - leg.path[-1].state.q[1]) - hertz_overlap(1.0 if c % 2 == 0 else 3.0)) < 1e-12
        if c:   # each leg starts where the one before ended
            assert leg.path[0].state is r.legs[c - 1].path[-1].state
    # A's own state and a return each meet the solver's 1e-12 F_i, at the disk and at the wall
    assert max(r.drift) < 5e-12


def test_paper_scene_cycles_without_drift():
    """C* and C2* on the paper's scene, two cycles of 10 linear steps: every arrival at C2* is its
    fresh state and every return C*'s own, to 1e-9 F_i."""
    import granforce
    from granforce.dem.composed.scene import composed_from_scene
    from granforce.design.in_place import cycle_in_place

    r = cycle_in_place(composed_from_scene(granforce.paper_scene()), NAMED_GENOMES["C*"], NAMED_GENOMES["C2*"], 2,
                       steps=10)
    assert len(r.legs) == 4 and all(not leg.failed for leg in r.legs)
    assert max(r.drift) < 1e-9 and all(leg.max_difference < 1e-9 for leg in r.legs)
    start = r.legs[0].path[0].forces
    for c, leg in enumerate(r.legs):
        want = r.legs[0].forces_fresh if c % 2 == 0 else start
        assert np.max(np.abs(leg.forces_end - want)) < 1e-9


def test_cycles_from_the_command(capsys):
    """`switch --in-place --cycles 2`: 2K end states alternating target and start, the drift per
    return, the first leg as without --cycles; thermal, the way back has its own transient."""
    args = [CASE3, "--from", "C1*m", "--to", "C2*", "--in-place", "--steps", "8", "--json"]
    assert run_cli(["switch", *args]) == 0
    once = json.loads(capsys.readouterr().out)["in_place"]
    assert run_cli(["switch", *args, "--cycles", "2", "--schedule", "thermal"]) == 0
    m = json.loads(capsys.readouterr().out)["in_place"]
    assert [leg["to"] for leg in m["cycles"]] == [NAMED_GENOMES[g] for g in ("C2*", "C1*m", "C2*", "C1*m")]
    assert [leg["leg"] for leg in m["cycles"]] == [1, 2, 3, 4] and len(m["drift"]) == 2
    assert max(m["drift"]) < 1e-9 and all(leg["same_state"] for leg in m["cycles"])
    assert m["drift"] == [m["cycles"][1]["max_difference"], m["cycles"][3]["max_difference"]]
    for leg in m["cycles"]:
        want = once["forces_fresh"] if leg["leg"] % 2 else once["path"][0]["forces"]
        assert np.max(np.abs(np.array(leg["forces_end"]) - want)) < 1e-9
    assert run_cli(["switch", *args, "--cycles", "1"]) == 0
    one = json.loads(capsys.readouterr().out)["in_place"]
    assert {k: v for k, v in one.items() if k not in ("cycles", "drift")} == \
        {k: v for k, v in once.items() if k not in ("cycles", "drift")}
    assert len(one["cycles"]) == 2 and once["cycles"] is None and once["drift"] is None


@pytest.mark.parametrize("cycles", [0, -1])
def test_cycle_in_place_refuses_fewer_than_one(cycles):
    from granforce.design.in_place import cycle_in_place
    from granforce.errors import UserError

    with pytest.raises(UserError, match=f"cycles {cycles}: cycling in place takes at least one cycle"):
        cycle_in_place(one_disk(), "1", "0", cycles)


def test_a_multistable_start_drifts_to_where_the_switch_from_the_target_goes():
    """The multistable pattern of docs/switching.md (its fresh state from the lattice) cycled with
    C*: each return ends on the state that the switch in place from C* reaches, not on the start's
    own, 0.0255 F_i away, and the second return on the same one: the drift does not grow."""
    import granforce
    from granforce.dem.composed.scene import composed_from_scene
    from granforce.design.in_place import contact_difference, cycle_in_place, switch_in_place

    multi, c_star = "00101110001000110000101", NAMED_GENOMES["C*"]
    scene = composed_from_scene(granforce.paper_scene())
    r = cycle_in_place(scene, multi, c_star, 2, steps=20)
    there = switch_in_place(scene, c_star, multi, steps=20)
    assert not there.same_state and abs(there.max_difference - 0.0255) < 5e-4
    for leg in r.legs[1::2]:
        assert contact_difference(leg.path[-1].state, there.path[-1].state) / leg.force_unit < 1e-9
    assert abs(r.drift[0] - there.max_difference) < 1e-9 and abs(r.drift[1] - r.drift[0]) < 1e-9
    assert all(leg.same_state for leg in r.legs[0::2])
