"""COLREGs geometry: sector boundaries, reciprocal courses, CPA closed forms, risk, persistence."""

from __future__ import annotations

import math

import numpy as np
import pytest

from smasv_mj.colregs import (
    SAFE_DISTANCE_M,
    Encounter,
    EncounterTracker,
    Role,
    ShipState,
    classify_encounter,
    collision_risk,
    cpa,
    encounter_geometry,
    relative_bearing,
    role,
)
from smasv_mj.units import deg_to_rad, nm_to_m

D = deg_to_rad
EPS = 0.1  # deg: "just inside" / "just outside" a boundary


def _own(heading_deg: float = 0.0) -> ShipState:
    # Slow own ship: a target heading straight at it is then on a collision course (DCPA small).
    return ShipState(1000.0, -2000.0, D(heading_deg), 0.5)


def _target_on_bearing(own: ShipState, bearing_deg: float, *, course_rel_deg=None, range_m=1500.0):
    """A target on relative bearing ``bearing_deg``; by default heading straight at own ship."""
    b = own.heading + D(bearing_deg)
    n, e = own.north + range_m * math.cos(b), own.east + range_m * math.sin(b)
    course = b + math.pi if course_rel_deg is None else own.heading + D(course_rel_deg)
    return ShipState(n, e, course, 5.0)


@pytest.mark.parametrize("own_heading", [0.0, 73.0, 301.0])
@pytest.mark.parametrize(
    "bearing, expected",
    [
        (0.0, Encounter.HEAD_ON),
        (60.0, Encounter.CROSSING_GIVE_WAY),
        (112.5 - EPS, Encounter.CROSSING_GIVE_WAY),
        (112.5 + EPS, Encounter.OVERTAKEN),
        (180.0, Encounter.OVERTAKEN),
        (247.5 - EPS, Encounter.OVERTAKEN),
        (247.5 + EPS, Encounter.CROSSING_STAND_ON),
        (300.0, Encounter.CROSSING_STAND_ON),
    ],
)
def test_relative_bearing_sectors_at_each_boundary(own_heading, bearing, expected):
    """Just inside and just outside each sector edge (exact edges are float round-off)."""
    own = _own(own_heading)
    target = _target_on_bearing(own, bearing)
    assert math.isclose(
        math.degrees(relative_bearing(own, target)) % 360, bearing % 360, abs_tol=1e-6
    )
    assert encounter_geometry(own, target) is expected
    # The range gate passes (1500 m, heading straight at own ship: DCPA 0).
    assert classify_encounter(own, target) is expected


@pytest.mark.parametrize("own_heading", [0.0, 73.0, 301.0])
@pytest.mark.parametrize(
    "bearing, expected",
    [
        (5.0 - EPS, Encounter.HEAD_ON),
        (5.0 + EPS, Encounter.CROSSING_GIVE_WAY),
        (355.0 + EPS, Encounter.HEAD_ON),
        (355.0 - EPS, Encounter.CROSSING_STAND_ON),
    ],
)
def test_head_on_sector_edges_on_reciprocal_courses(own_heading, bearing, expected):
    """Exactly reciprocal courses: each ship sees the other on the same bearing, so the paper's
    5 deg edge holds for both and Rule 14(c) adds nothing (DCPA 1500 m sin 5 deg: at risk)."""
    own = _own(own_heading)
    target = _target_on_bearing(own, bearing, course_rel_deg=180.0)
    assert encounter_geometry(own, target) is expected
    assert classify_encounter(own, target) is expected


@pytest.mark.parametrize("own_heading", [0.0, 200.0])
@pytest.mark.parametrize("swing", [-14.0, -11.0, -6.0, 6.0, 11.0, 14.0])
def test_rule_14_c_target_seeing_own_ship_ahead_is_head_on(own_heading, swing):
    """A target on the reciprocal of own ship's course and heading straight at it sees own ship
    dead ahead: head-on for the target. Own ship, its heading swung 6-14 deg off that course,
    sees it outside the 5 deg sector, is in doubt and assumes head-on (Rule 14(c)); a swing
    past the 15 deg course tolerance makes it a crossing on the side the target lies."""
    course = _own(own_heading)
    target = _target_on_bearing(course, 0.0)  # dead ahead on the course, heading at own ship
    own = ShipState(course.north, course.east, course.heading + D(swing), course.speed)
    assert abs(math.degrees(relative_bearing(target, own))) < 1e-6
    assert encounter_geometry(own, target) is Encounter.HEAD_ON
    assert classify_encounter(own, target) is Encounter.HEAD_ON
    wide = ShipState(own.north, own.east, course.heading + D(math.copysign(16.0, swing)), own.speed)
    side = Encounter.CROSSING_STAND_ON if swing > 0 else Encounter.CROSSING_GIVE_WAY
    assert encounter_geometry(wide, target) is side


def test_head_on_is_agreed_by_both_ships():
    """Whatever the geometry, own ship reads head-on exactly when the target, applying the same
    test, does (both closing): the two ships never disagree on Rule 14."""
    rng = np.random.default_rng(5)
    agreed = disputed = 0
    for _ in range(4000):
        own = ShipState(0.0, 0.0, rng.uniform(0, 2 * math.pi), rng.uniform(2.0, 10.0))
        b = own.heading + D(rng.uniform(-25.0, 25.0))
        r = rng.uniform(500.0, 5000.0)
        heading = b + math.pi + D(rng.uniform(-25.0, 25.0))
        target = ShipState(r * math.cos(b), r * math.sin(b), heading, rng.uniform(2.0, 10.0))
        a = encounter_geometry(own, target) is Encounter.HEAD_ON
        t = encounter_geometry(target, own) is Encounter.HEAD_ON
        agreed += a and t
        disputed += a != t
    assert disputed == 0
    assert agreed > 400  # the draw does cover head-on meetings


@pytest.mark.parametrize("own_heading", [0.0, 200.0])
@pytest.mark.parametrize(
    "aspect, expected",
    [
        (112.5 - EPS, Encounter.CROSSING_GIVE_WAY),
        (112.5 + EPS, Encounter.OVERTAKING),
        (180.0, Encounter.OVERTAKING),
        (247.5 - EPS, Encounter.OVERTAKING),
        (247.5 + EPS, Encounter.CROSSING_GIVE_WAY),
    ],
)
def test_overtaking_is_judged_from_abaft_the_targets_beam(own_heading, aspect, expected):
    """Own ship overtakes when *it* lies more than 22.5 deg abaft the target's beam (Rule 13)."""
    own = ShipState(0.0, 0.0, D(own_heading), 8.0)
    ahead = own.advanced(1200.0 / 8.0)  # 1200 m dead ahead: beta_o = 0
    # The target's heading puts own ship (astern of it in true terms) on relative bearing aspect.
    heading = own.heading + math.pi - D(aspect)
    target = ShipState(ahead.north, ahead.east, heading, 2.0)
    assert math.isclose(math.degrees(relative_bearing(target, own)) % 360, aspect, abs_tol=1e-6)
    assert encounter_geometry(own, target) is expected


@pytest.mark.parametrize(
    "bearing, course_dev, expected",
    [
        (2.0, 15.0 - EPS, Encounter.HEAD_ON),
        (2.0, -(15.0 - EPS), Encounter.HEAD_ON),
        (2.0, 15.0 + EPS, Encounter.CROSSING_GIVE_WAY),
        (2.0, -(15.0 + EPS), Encounter.CROSSING_GIVE_WAY),
        (358.0, 15.0 + EPS, Encounter.CROSSING_STAND_ON),
        (358.0, -(15.0 + EPS), Encounter.CROSSING_STAND_ON),
        (0.0, 0.0, Encounter.HEAD_ON),
        (0.0, 90.0, Encounter.CROSSING_GIVE_WAY),
    ],
)
def test_head_on_needs_reciprocal_or_nearly_reciprocal_courses(bearing, course_dev, expected):
    own = _own(40.0)
    target = _target_on_bearing(own, bearing, course_rel_deg=180.0 + course_dev)
    assert encounter_geometry(own, target) is expected


def test_opening_ships_are_no_encounter():
    own = ShipState(0.0, 0.0, 0.0, 6.0)
    target = _target_on_bearing(own, 0.0, course_rel_deg=0.0)  # ahead, same course
    target = ShipState(target.north, target.east, target.heading, 9.0)  # faster: opening
    assert encounter_geometry(own, target) is Encounter.NONE
    behind = _target_on_bearing(own, 180.0, course_rel_deg=0.0)  # astern and slower: opening
    assert encounter_geometry(own, behind) is Encounter.NONE


def test_range_and_risk_gate():
    own = ShipState(0.0, 0.0, 0.0, 6.0)
    far = ShipState(nm_to_m(3.6), 0.0, math.pi, 6.0)
    near = ShipState(nm_to_m(3.4), 0.0, math.pi, 6.0)
    assert encounter_geometry(own, far) is Encounter.HEAD_ON
    assert classify_encounter(own, far) is Encounter.NONE  # beyond the 3.5 nm radar
    assert classify_encounter(own, far, max_range_m=None) is Encounter.HEAD_ON
    assert classify_encounter(own, near) is Encounter.HEAD_ON
    # Crossing from starboard with DCPA = 990 m, just beyond the 926 m safe distance.
    passing = ShipState(4400.0, 3000.0, -math.pi / 2, 6.0)
    assert cpa(own, passing)[0] == pytest.approx(700.0 * math.sqrt(2.0))
    assert classify_encounter(own, passing) is Encounter.NONE
    assert classify_encounter(own, passing, require_risk=False) is Encounter.CROSSING_GIVE_WAY
    closer = ShipState(4300.0, 3000.0, -math.pi / 2, 6.0)  # DCPA 919 m
    assert classify_encounter(own, closer) is Encounter.CROSSING_GIVE_WAY


def test_cpa_closed_forms():
    own = ShipState(0.0, 0.0, 0.0, 5.0)
    # Head-on, 1000 m apart, 10 m/s closing: CPA in 100 s at zero distance.
    dcpa, tcpa = cpa(own, ShipState(1000.0, 0.0, math.pi, 5.0))
    assert math.isclose(tcpa, 100.0) and dcpa == pytest.approx(0.0, abs=1e-9)
    # Perpendicular crossing: p = (0, 1000), v = (-5, -5) -> t = 100 s, d = 500 sqrt 2.
    dcpa, tcpa = cpa(own, ShipState(0.0, 1000.0, -math.pi / 2, 5.0))
    assert math.isclose(tcpa, 100.0) and math.isclose(dcpa, 500.0 * math.sqrt(2.0))
    # Same velocity on parallel tracks: the range never changes.
    dcpa, tcpa = cpa(own, ShipState(300.0, 400.0, 0.0, 5.0))
    assert tcpa == 0.0 and math.isclose(dcpa, 500.0)
    # Past CPA: negative TCPA.
    dcpa, tcpa = cpa(own, ShipState(-1000.0, 0.0, math.pi, 5.0))
    assert math.isclose(tcpa, -100.0) and dcpa == pytest.approx(0.0, abs=1e-9)


def test_cpa_matches_brute_force_minimum_of_range():
    rng = np.random.default_rng(7)
    t = np.linspace(-4000.0, 4000.0, 400_001)
    for _ in range(30):
        a = ShipState(*rng.uniform(-5000, 5000, 2), rng.uniform(0, 2 * np.pi), rng.uniform(0, 9))
        b = ShipState(*rng.uniform(-5000, 5000, 2), rng.uniform(0, 2 * np.pi), rng.uniform(0, 9))
        (van, vae), (vbn, vbe) = a.velocity(), b.velocity()
        dn = (b.north - a.north) + (vbn - van) * t
        de = (b.east - a.east) + (vbe - vae) * t
        r = np.hypot(dn, de)
        k = int(np.argmin(r))
        dcpa, tcpa = cpa(a, b)
        if 0 < k < len(t) - 1:  # minimum inside the sampled window
            assert dcpa == pytest.approx(r[k], abs=1e-3 + 1e-6 * r[k])
            assert tcpa == pytest.approx(t[k], abs=0.05)


def test_collision_risk_threshold_and_horizon():
    own = ShipState(0.0, 0.0, 0.0, 6.0)
    inside = ShipState(nm_to_m(3.0), SAFE_DISTANCE_M - 1.0, math.pi, 6.0)
    outside = ShipState(nm_to_m(3.0), SAFE_DISTANCE_M + 1.0, math.pi, 6.0)
    assert collision_risk(own, inside) and not collision_risk(own, outside)
    # TCPA = 3 nm / 12 m/s = 463 s: outside a 400 s horizon.
    assert not collision_risk(own, inside, horizon_s=400.0)
    # Already inside the safe distance and opening: still a risk.
    assert collision_risk(own, ShipState(-200.0, 0.0, math.pi, 6.0))


def test_roles():
    assert role(Encounter.HEAD_ON) is Role.GIVE_WAY
    assert role(Encounter.OVERTAKING) is Role.GIVE_WAY
    assert role(Encounter.CROSSING_GIVE_WAY) is Role.GIVE_WAY
    assert role(Encounter.OVERTAKEN) is Role.STAND_ON
    assert role(Encounter.CROSSING_STAND_ON) is Role.STAND_ON
    assert role(Encounter.NONE) is Role.NONE


def test_tracker_holds_overtaking_until_past_and_clear():
    """Rule 13(d): the bearing change while passing abeam does not make it a crossing."""
    own0 = ShipState(0.0, 0.0, 0.0, 8.0)
    tgt0 = ShipState(600.0, 150.0, 0.0, 4.0)
    tracker = EncounterTracker()
    seen = {}
    for t in np.arange(0.0, 500.0, 1.0):
        own, tgt = own0.advanced(t), tgt0.advanced(t)
        seen[t] = (tracker.update(own, tgt, t), encounter_geometry(own, tgt))
    assert seen[0.0] == (Encounter.OVERTAKING, Encounter.OVERTAKING)
    assert tracker.started_s is None or tracker.encounter is Encounter.NONE
    # Nearly abeam (CPA at t = 150 s): geometry alone calls it crossing, the tracker holds.
    assert seen[140.0][1] is Encounter.CROSSING_GIVE_WAY
    assert seen[140.0][0] is Encounter.OVERTAKING
    # 1000 m ahead and opening: released.
    assert seen[400.0][0] is Encounter.NONE
