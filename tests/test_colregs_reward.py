"""R_c, our reading of the COLREGs term: it pays for what Rules 13-17 ask, per encounter."""

from __future__ import annotations

import math

import pytest

from smasv_mj.colregs import Encounter, ShipState
from smasv_mj.tasks.colregs_reward import ColregsReward
from smasv_mj.tasks.reward import RewardWeights
from smasv_mj.units import deg_to_rad, kn_to_ms, nm_to_m

W = RewardWeights()
U = kn_to_ms(12.0)


def _own(heading_deg=0.0, north=0.0, east=0.0):
    return ShipState(north, east, deg_to_rad(heading_deg), U)


def _term(kind, own_states, target_states):
    r = ColregsReward(W)
    out = []
    for own, tgt in zip(own_states, target_states, strict=True):
        out.append(r.term("ts", kind, own, tgt))
    return out


HEAD_ON_TARGET = ShipState(nm_to_m(2.0), 0.0, math.pi, U)
CROSSING_FROM_STARBOARD = ShipState(nm_to_m(1.5), nm_to_m(1.5), deg_to_rad(270.0), U)


@pytest.mark.parametrize("kind", [Encounter.HEAD_ON, Encounter.CROSSING_GIVE_WAY])
def test_give_way_pays_a_starboard_alteration_and_charges_a_port_one(kind):
    target = HEAD_ON_TARGET if kind is Encounter.HEAD_ON else CROSSING_FROM_STARBOARD
    hold, stbd, port = (
        _term(kind, [_own(0.0), _own(h)], [target, target])[-1] for h in (0.0, 30.0, -30.0)
    )
    assert hold == pytest.approx(0.0, abs=1e-9)
    assert stbd > 0.0 > port
    assert stbd == pytest.approx(-port)
    # the paper's factor: the same alteration earns more when taken earlier (farther)
    near = ShipState(nm_to_m(1.0), 0.0, math.pi, U)
    stbd_near = _term(kind, [_own(0.0), _own(30.0)], [near, near])[-1]
    if kind is Encounter.HEAD_ON:
        assert stbd_near < stbd


def test_stand_on_pays_for_holding_course_until_the_give_way_vessel_fails():
    far = ShipState(nm_to_m(2.5), nm_to_m(-2.5), deg_to_rad(90.0), U)  # from port, 2.5 nm out
    hold = _term(Encounter.CROSSING_STAND_ON, [_own(0.0)] * 2, [far] * 2)[-1]
    turn = _term(Encounter.CROSSING_STAND_ON, [_own(0.0), _own(25.0)], [far] * 2)[-1]
    assert hold > 0.0 > turn
    # Rule 17(a)(ii)/(b): 0.8 nm away on a collision course, the stand-on vessel acts (starboard)
    close = ShipState(nm_to_m(0.56), nm_to_m(-0.56), deg_to_rad(90.0), U)
    acted = _term(Encounter.CROSSING_STAND_ON, [_own(0.0), _own(30.0)], [close] * 2)[-1]
    held = _term(Encounter.CROSSING_STAND_ON, [_own(0.0), _own(0.0)], [close] * 2)[-1]
    assert acted > 0.0 and acted > held


def test_crossing_ahead_of_the_stand_on_vessel_is_penalised_once():
    # Target crossing from starboard heading west along north = 1000 m; own ship passes its
    # course line ahead of it (to the west of the target).
    target = ShipState(1000.0, 800.0, deg_to_rad(270.0), U)
    r = ColregsReward(W)
    t1 = r.term("ts", Encounter.CROSSING_GIVE_WAY, ShipState(900.0, 0.0, 0.0, U), target)
    t2 = r.term("ts", Encounter.CROSSING_GIVE_WAY, ShipState(1100.0, 0.0, 0.0, U), target)
    t3 = r.term("ts", Encounter.CROSSING_GIVE_WAY, ShipState(1200.0, 0.0, 0.0, U), target)
    assert t2 <= W.cross_ahead + abs(t1) + 1e-9  # the penalty lands on the crossing step
    assert t3 > W.cross_ahead  # and only once
    # passing astern of it (east of the target) is not crossing ahead
    r = ColregsReward(W)
    r.term("ts", Encounter.CROSSING_GIVE_WAY, ShipState(900.0, 1500.0, 0.0, U), target)
    astern = r.term("ts", Encounter.CROSSING_GIVE_WAY, ShipState(1100.0, 1500.0, 0.0, U), target)
    assert astern > W.cross_ahead


def test_no_encounter_no_term_and_past_cpa_no_term():
    r = ColregsReward(W)
    assert r.term("ts", Encounter.NONE, _own(), HEAD_ON_TARGET) == 0.0
    past = ShipState(-nm_to_m(1.0), 100.0, math.pi, U)  # astern and opening
    assert r.term("ts", Encounter.HEAD_ON, _own(30.0), past) == 0.0


def test_weights_are_validated():
    with pytest.raises(ValueError, match="colregs_scale"):
        RewardWeights(colregs_scale=-1.0)
    with pytest.raises(ValueError, match="cross_ahead"):
        RewardWeights(cross_ahead=5.0)
