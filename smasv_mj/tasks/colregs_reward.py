"""R_c, the COLREGs term of the reward: what each encounter asks of the own ship, per step.

Pure maths over :mod:`smasv_mj.colregs` (no MuJoCo). The paper's eq. 24 survives only as
"``lambda_c sqrt(...)`` when contrary to the COLREGs, ``lambda_c sqrt(...)`` else" with its
operators lost; its prose asks that a compliant action be rewarded and a non-compliant one
not, the earlier the better. This module is our reading, written so that it rewards what
Rules 13-17 ask and nothing else:

* The term is computed per target ship while the :class:`~smasv_mj.colregs.EncounterTracker`
  holds an encounter with it (from the moment risk of collision appears until past and
  clear), and only before the CPA (TCPA > 0): once past, returning to the route is free.
* ``R_c = lambda_c * colregs_scale * d_nm * s`` with ``d_nm`` the range to the target in
  nautical miles (the paper's factor: an early action earns more) and a compliance signal
  ``s`` in [-1, 1] measured against ``dpsi``, the own ship's heading change to starboard
  since the encounter began:

  - **give way, head-on (Rule 14) and crossing (Rules 15-16)**: ``s = clip(dpsi / 30 deg)``.
    A starboard alteration earns up to +1 once it is a readily apparent 30 deg (Rule 8(b)),
    holding on earns nothing, a port alteration is penalised down to -1.
  - **give way, overtaking (Rule 13)**: either side is allowed; ``s = min(1, DCPA / S1)``:
    keeping clear (DCPA at least the safe distance S1) earns +1.
  - **stand on (Rule 17(a)(i))**, crossing with the target on the port side or being
    overtaken: ``s = 1 - min(|dpsi| / 10 deg, 2)``: +1 for holding course, 0 at a 10 deg
    deviation, -1 from 20 deg.
  - **stand-on vessel that must act (Rule 17(a)(ii), 17(b))**: once the give-way vessel
    plainly fails to act — DCPA still below S1 and the target within 1 nm or 4 min of the
    CPA (the same thresholds the rule-following target ships use) — the own ship takes
    action as a give-way vessel would: crossing ``s = clip(dpsi / 30 deg)`` (Rule 17(c): not
    to port for a vessel on the own port side); overtaken ``s = min(1, DCPA / S1)``. The
    switch is held for the rest of the encounter.
* **Crossing ahead** (Rule 15: the give-way vessel shall avoid crossing ahead of the other
  vessel): when, in a crossing give-way encounter, the own ship passes the target's line of
  course ahead of the target, the term adds ``RewardWeights.cross_ahead`` (negative) once.

The term returned for a step is the one of largest magnitude over the target ships.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

from smasv_mj.colregs import Encounter, ShipState, cpa, distance
from smasv_mj.units import deg_to_rad, nm_to_m, wrap_to_pi

READILY_APPARENT_RAD = deg_to_rad(30.0)
"""Alteration that earns the full give-way signal (Rule 8(b): readily apparent)."""
STAND_ON_TOLERANCE_RAD = deg_to_rad(10.0)
"""Heading deviation at which a stand-on vessel's signal reaches 0."""
STAND_ON_ACT_RANGE_M = nm_to_m(1.0)
"""Rule 17(a)(ii): within this range (or ``STAND_ON_ACT_TCPA_S``) of a give-way vessel that
still has not acted, the stand-on vessel acts."""
STAND_ON_ACT_TCPA_S = 240.0

_GIVE_WAY_TURN = (Encounter.HEAD_ON, Encounter.CROSSING_GIVE_WAY)
_STAND_ON = (Encounter.CROSSING_STAND_ON, Encounter.OVERTAKEN)


@dataclass
class _Held:
    encounter: Encounter
    reference_heading: float
    must_act: bool = False
    side: float | None = None  # side of the target's course line the own ship is on
    crossed_ahead: bool = False


def _side_of_course_line(own: ShipState, target: ShipState) -> tuple[float, float]:
    """Own ship's position relative to the target's course: (ahead m, to starboard m)."""
    dn, de = own.north - target.north, own.east - target.east
    c, s = math.cos(target.heading), math.sin(target.heading)
    return dn * c + de * s, -dn * s + de * c


class ColregsReward:
    """Per-episode state of R_c (one :class:`_Held` per target ship name)."""

    def __init__(self, weights) -> None:
        self.w = weights
        self._held: dict[str, _Held] = {}

    def reset(self) -> None:
        self._held = {}

    def signal(self, name: str, encounter: Encounter, own: ShipState, target: ShipState):
        """``(s, extra)``: the compliance signal in [-1, 1] for this step (None: no term)
        and a one-off addition (the crossing-ahead penalty, else 0)."""
        if encounter is Encounter.NONE:
            self._held.pop(name, None)
            return None, 0.0
        held = self._held.get(name)
        if held is None or held.encounter is not encounter:
            held = _Held(encounter, own.heading)
            self._held[name] = held
        s1 = self.w.safe_distance_m
        dcpa, tcpa = cpa(own, target)
        extra = 0.0
        if encounter is Encounter.CROSSING_GIVE_WAY:
            ahead, stbd = _side_of_course_line(own, target)
            side = math.copysign(1.0, stbd)
            if held.side is not None and side != held.side and ahead > 0.0:
                if not held.crossed_ahead:
                    extra = self.w.cross_ahead
                held.crossed_ahead = True
            held.side = side
        if tcpa <= 0.0:
            return None, extra
        dpsi = wrap_to_pi(own.heading - held.reference_heading)
        if encounter in _STAND_ON and not held.must_act:
            close = distance(own, target) <= STAND_ON_ACT_RANGE_M or tcpa <= STAND_ON_ACT_TCPA_S
            held.must_act = dcpa < s1 and close
        if encounter in _GIVE_WAY_TURN or (
            encounter is Encounter.CROSSING_STAND_ON and held.must_act
        ):
            s = max(-1.0, min(1.0, dpsi / READILY_APPARENT_RAD))
        elif encounter is Encounter.OVERTAKING or held.must_act:
            s = min(1.0, dcpa / s1)
        else:  # stand on: hold course
            s = 1.0 - min(abs(dpsi) / STAND_ON_TOLERANCE_RAD, 2.0)
        return s, extra

    def term(self, name: str, encounter: Encounter, own: ShipState, target: ShipState) -> float:
        """R_c for target ``name`` this step (module docstring)."""
        s, extra = self.signal(name, encounter, own, target)
        if s is None:
            return extra
        d_nm = distance(own, target) / nm_to_m(1.0)
        return self.w.lambda_c * self.w.colregs_scale * d_nm * s + extra
