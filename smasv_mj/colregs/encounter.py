"""Encounter classification (COLREGs Rules 13-15, 17), roles, and persistence.

Notation, for own ship ``o`` and target ``t`` (angles in degrees here for reading; the code
uses radians):

* ``beta_o`` = relative bearing of the target from own ship, clockwise from own bow, [0, 360).
* ``beta_t`` = relative bearing of own ship from the target, clockwise from the target's bow.
* ``dpsi``   = ``wrap(psi_t - psi_o)``; reciprocal courses have ``dpsi = 180``.
* *closing*  = the range is decreasing: ``(p_t - p_o) . (v_t - v_o) < 0`` (equivalently TCPA > 0).

Geometry (:func:`encounter_geometry`), tested in this order:

1. **OVERTAKING** (own ship overtakes, Rule 13(b)): closing and ``112.5 <= beta_t <= 247.5``:
   own ship comes up from more than 22.5 deg abaft the target's beam. The ends are included
   because Rule 13(c) says a vessel in doubt shall assume she is overtaking.
2. **OVERTAKEN** (the target overtakes own ship): closing and ``112.5 < beta_o < 247.5``
   (the target is *more than* 22.5 deg abaft own beam; the ends are not overtaking).
3. **HEAD_ON** (Rule 14): closing, reciprocal or nearly reciprocal courses
   (``|wrap(dpsi - 180)| <= HEAD_ON_COURSE_TOLERANCE`` = 15 deg) and *either* ship sees the
   other within the paper's sector ``[355, 5]``: ``|beta_o| <= 5`` or ``|beta_t| <= 5``.
   The second half is Rule 14(c), "when a vessel is in any doubt as to whether such a
   situation exists she shall assume that it does exist": a target that sees own ship dead
   ahead on a reciprocal course deems the situation head-on and turns to starboard, so own
   ship, seeing it a few degrees off its bow (an own-ship yaw swing moves ``beta_o``, not
   ``beta_t``), is in doubt and assumes the same. The test is therefore symmetric: the pair
   agree on head-on. The 15 deg allow one ship's bearing at the sector edge with the other's
   up to 10 deg off (``beta_t = beta_o - (dpsi - 180)``); a collision course at equal speeds
   from ``beta_o = 5`` needs ``|dpsi - 180| = 10``, so the paper's 355 deg head-on case (ENV7)
   is inside.
4. **CROSSING_GIVE_WAY** (Rule 15, the target is on own starboard side): closing and
   ``0 <= beta_o <= 112.5`` (the paper's 5-112.5 sector, plus targets in the head-on sector
   whose course is not nearly reciprocal and which lie on or to starboard of the bow).
5. **CROSSING_STAND_ON** (Rule 15/17, the target is on own port side): closing and
   ``247.5 <= beta_o < 360``.
6. **NONE** otherwise: opening (TCPA <= 0), or the target abaft own beam without closing.

Gate (:func:`classify_encounter` with ``require_risk=True``, the default): NONE unless
:func:`~smasv_mj.colregs.geometry.collision_risk` holds, i.e. range <= radar range (3.5 nm) and
either range < safe distance (0.5 nm) or DCPA < safe distance with 0 <= TCPA <= horizon (30 min).

Persistence (:class:`EncounterTracker`): an encounter is classified once, when risk first
appears, and held (Rule 13(d): a later change of bearing does not turn an overtaking vessel
into a crossing one, "until she is finally past and clear") until the ships are past and
clear: opening (TCPA <= 0), no risk, and range >= the release range (default: safe distance),
or the target leaves the radar range.
"""

from __future__ import annotations

import enum
import math

from smasv_mj.colregs.geometry import (
    RADAR_RANGE_M,
    RISK_HORIZON_S,
    SAFE_DISTANCE_M,
    ShipState,
    collision_risk,
    cpa,
    distance,
    relative_bearing,
)
from smasv_mj.units import deg_to_rad, wrap_to_pi

HEAD_ON_SECTOR = deg_to_rad(5.0)
"""Half-width of the paper's head-on sector (355 deg - 5 deg) of ``beta_o`` (or ``beta_t``)."""
HEAD_ON_COURSE_TOLERANCE = deg_to_rad(15.0)
"""Largest ``|wrap(dpsi - pi)|`` still "nearly reciprocal" (Rule 14). See the module docstring."""
ABAFT_BEAM = deg_to_rad(112.5)
"""22.5 deg abaft the beam (Rule 13(b)); the overtaking sector is [112.5, 247.5] deg."""


class Encounter(enum.Enum):
    """Encounter type, always seen from own ship."""

    NONE = "none"
    HEAD_ON = "head_on"
    OVERTAKING = "overtaking"
    """Own ship overtakes the target (own ship gives way, Rule 13)."""
    OVERTAKEN = "overtaken"
    """The target overtakes own ship (own ship stands on, Rule 17)."""
    CROSSING_GIVE_WAY = "crossing_give_way"
    CROSSING_STAND_ON = "crossing_stand_on"


class Role(enum.Enum):
    """Own ship's duty in an encounter."""

    NONE = "none"
    GIVE_WAY = "give_way"
    STAND_ON = "stand_on"


_ROLES = {
    Encounter.NONE: Role.NONE,
    Encounter.HEAD_ON: Role.GIVE_WAY,  # Rule 14: each vessel alters course to starboard.
    Encounter.OVERTAKING: Role.GIVE_WAY,  # Rule 13: keep out of the way of the overtaken.
    Encounter.OVERTAKEN: Role.STAND_ON,  # Rule 17.
    Encounter.CROSSING_GIVE_WAY: Role.GIVE_WAY,  # Rules 15, 16.
    Encounter.CROSSING_STAND_ON: Role.STAND_ON,  # Rule 17.
}


def role(encounter: Encounter) -> Role:
    """Own ship's role: give way in head-on, overtaking and crossing give-way; else stand on."""
    return _ROLES[encounter]


def is_closing(own: ShipState, target: ShipState) -> bool:
    """Whether the range is decreasing now (TCPA > 0)."""
    _, tcpa = cpa(own, target)
    return tcpa > 0.0


def encounter_geometry(
    own: ShipState,
    target: ShipState,
    *,
    head_on_course_tolerance: float = HEAD_ON_COURSE_TOLERANCE,
) -> Encounter:
    """Encounter type from geometry alone (no range or risk gate); see the module docstring."""
    if not is_closing(own, target):
        return Encounter.NONE
    beta_o = relative_bearing(own, target)
    beta_t = relative_bearing(target, own)
    if ABAFT_BEAM <= beta_t <= 2.0 * math.pi - ABAFT_BEAM:
        return Encounter.OVERTAKING
    if ABAFT_BEAM < beta_o < 2.0 * math.pi - ABAFT_BEAM:
        return Encounter.OVERTAKEN
    dpsi = wrap_to_pi(target.heading - own.heading)
    if abs(wrap_to_pi(dpsi - math.pi)) <= head_on_course_tolerance and (
        abs(wrap_to_pi(beta_o)) <= HEAD_ON_SECTOR or abs(wrap_to_pi(beta_t)) <= HEAD_ON_SECTOR
    ):  # Rule 14(c): either ship seeing the other ahead puts own ship in doubt
        return Encounter.HEAD_ON
    if beta_o <= ABAFT_BEAM:
        return Encounter.CROSSING_GIVE_WAY
    return Encounter.CROSSING_STAND_ON


def classify_encounter(
    own: ShipState,
    target: ShipState,
    *,
    require_risk: bool = True,
    safe_distance_m: float = SAFE_DISTANCE_M,
    horizon_s: float = RISK_HORIZON_S,
    max_range_m: float | None = RADAR_RANGE_M,
    head_on_course_tolerance: float = HEAD_ON_COURSE_TOLERANCE,
) -> Encounter:
    """Classify the encounter seen from own ship now.

    Args:
        own, target: the two ships.
        require_risk: if true (default), return NONE unless risk of collision exists (range
            within ``max_range_m`` and DCPA below ``safe_distance_m`` within ``horizon_s``).
        safe_distance_m, horizon_s, max_range_m: the risk gate (see
            :func:`~smasv_mj.colregs.geometry.collision_risk`).
        head_on_course_tolerance: the "nearly reciprocal" tolerance, rad.
    """
    if require_risk and not collision_risk(
        own, target, safe_distance_m=safe_distance_m, horizon_s=horizon_s, max_range_m=max_range_m
    ):
        return Encounter.NONE
    return encounter_geometry(own, target, head_on_course_tolerance=head_on_course_tolerance)


class EncounterTracker:
    """Holds one own-ship/target encounter from the moment risk appears until past and clear.

    Use one tracker per target. ``update`` returns the held encounter.
    """

    def __init__(
        self,
        *,
        safe_distance_m: float = SAFE_DISTANCE_M,
        horizon_s: float = RISK_HORIZON_S,
        max_range_m: float | None = RADAR_RANGE_M,
        release_range_m: float | None = None,
        head_on_course_tolerance: float = HEAD_ON_COURSE_TOLERANCE,
    ) -> None:
        self.safe_distance_m = safe_distance_m
        self.horizon_s = horizon_s
        self.max_range_m = max_range_m
        self.release_range_m = safe_distance_m if release_range_m is None else release_range_m
        self.head_on_course_tolerance = head_on_course_tolerance
        self.reset()

    def reset(self) -> None:
        """Forget the held encounter."""
        self.encounter = Encounter.NONE
        self.started_s: float | None = None
        self.range_at_start_m: float | None = None

    def _risk(self, own: ShipState, target: ShipState) -> bool:
        return collision_risk(
            own,
            target,
            safe_distance_m=self.safe_distance_m,
            horizon_s=self.horizon_s,
            max_range_m=self.max_range_m,
        )

    def update(self, own: ShipState, target: ShipState, t_s: float | None = None) -> Encounter:
        """Advance the tracker with the current states and return the held encounter."""
        if self.encounter is not Encounter.NONE:
            rng = distance(own, target)
            _, tcpa = cpa(own, target)
            out_of_range = self.max_range_m is not None and rng > self.max_range_m
            past_and_clear = (
                tcpa <= 0.0 and rng >= self.release_range_m and not self._risk(own, target)
            )
            if not (out_of_range or past_and_clear):
                return self.encounter
            self.reset()
        if self._risk(own, target):
            enc = encounter_geometry(
                own, target, head_on_course_tolerance=self.head_on_course_tolerance
            )
            if enc is not Encounter.NONE:
                self.encounter = enc
                self.started_s = t_s
                self.range_at_start_m = distance(own, target)
        return self.encounter
