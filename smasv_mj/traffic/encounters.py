"""Random encounter geometries drawn from the Rules, timed to meet the own ship on its route.

Pure maths (numpy, the COLREGs module): no MuJoCo. Used by the training task with traffic
(``env_train_traffic``) and by the COLREG evaluation battery.

How an encounter is drawn (:func:`sample_encounter`):

1. A *meeting point* ``m`` on the own ship's planned route, at along-route distance ``s``; the
   own ship is there at ``t_m = s / U_o`` if it follows the route at its speed.
2. The target's course relative to the own ship's course at ``m`` (``chi = psi_t - psi_o``)
   and its speed, from the kind's ranges (below); the target is placed so that it would be
   at ``m + d n`` at ``t_m`` (``d`` a miss distance below the safe distance, ``n`` normal to
   the relative track), i.e. both ships holding course and speed meet there.
3. The draw is kept only if, replaying both ships straight along their tracks (the own ship
   along the route), the encounter the COLREGs classifier (:mod:`smasv_mj.colregs`) sees when
   the target first comes within radar range is the kind asked for, the target starts on
   water and at least ``min_start_range_m`` from the own ship, and its track stays on water
   for the whole encounter. Otherwise another draw is made.

Kinds, with the own ship's duty (Rules 13-17) and what is drawn (``chi`` in degrees):

* ``head_on`` (give way, Rule 14): ``chi`` = 180 +- 8.
* ``crossing_give_way`` (give way, Rules 15-16): the target comes from the starboard side,
  ``chi`` in [-157, -25].
* ``crossing_stand_on`` (stand on, Rule 17): from the port side, ``chi`` in [25, 157].
* ``overtaking`` (own ship gives way, Rule 13): ``chi`` within +-20, the target at least
  3 kn slower than the own ship.
* ``overtaken`` (stand on, Rule 17): ``chi`` within +-20, the target at least 3 kn faster.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from smasv_mj.colregs import RADAR_RANGE_M, SAFE_DISTANCE_M, Encounter, ShipState
from smasv_mj.colregs import encounter_geometry as _geometry
from smasv_mj.units import deg_to_rad, kn_to_ms, wrap_to_2pi

ENCOUNTER_KINDS = ("head_on", "crossing_give_way", "crossing_stand_on", "overtaking", "overtaken")
"""Every encounter kind :func:`sample_encounter` draws (the values of ``colregs.Encounter``)."""

BEHAVIOURS = ("constant_course", "rule_following", "late_turn")
"""Target behaviours a traffic episode mixes (``smasv_mj.traffic.behaviours``)."""

_COURSE_RANGES_RAD = {
    "head_on": ((deg_to_rad(172.0), deg_to_rad(188.0)),),
    "crossing_give_way": ((deg_to_rad(-157.0), deg_to_rad(-25.0)),),
    "crossing_stand_on": ((deg_to_rad(25.0), deg_to_rad(157.0)),),
    "overtaking": ((deg_to_rad(-20.0), deg_to_rad(20.0)),),
    "overtaken": ((deg_to_rad(-20.0), deg_to_rad(20.0)),),
}
SPEED_MARGIN_MS = kn_to_ms(3.0)
"""Overtaking / overtaken: the slower ship is at least this much slower, m/s."""


class EncounterError(ValueError):
    """No encounter of the asked kind fits this route (after the allowed draws)."""


@dataclass(frozen=True)
class EncounterSpec:
    """One drawn encounter: the target's start and what it was drawn to do."""

    kind: str
    start: ShipState  # the target at t = 0 (NED north/east m, heading rad, speed m/s)
    meet_xy: tuple[float, float]  # world (x east, y north) metres of the meeting point
    meet_time_s: float
    miss_distance_m: float  # signed d of the construction (module docstring)
    behaviour: str  # one of BEHAVIOURS


def _route_point(waypoints: np.ndarray, s: float) -> tuple[np.ndarray, float]:
    """World point at along-route distance ``s`` and the NED course of its leg."""
    seg = np.diff(waypoints, axis=0)
    lengths = np.hypot(seg[:, 0], seg[:, 1])
    cum = np.concatenate([[0.0], np.cumsum(lengths)])
    k = int(np.clip(np.searchsorted(cum, s, side="right") - 1, 0, len(seg) - 1))
    frac = (s - cum[k]) / max(lengths[k], 1e-9)
    point = waypoints[k] + frac * seg[k]
    return point, math.atan2(seg[k][0], seg[k][1]) % (2.0 * math.pi)


def route_length_m(waypoints) -> float:
    """Length of a polyline of world points, m."""
    w = np.asarray(waypoints, dtype=float)
    return float(np.sum(np.hypot(*np.diff(w, axis=0).T)))


def own_state_at(waypoints, speed_ms: float, t_s: float) -> ShipState:
    """The own ship following its route at constant speed: its state at ``t_s``."""
    w = np.asarray(waypoints, dtype=float)
    s = min(speed_ms * t_s, route_length_m(w))
    xy, course = _route_point(w, s)
    return ShipState(north=float(xy[1]), east=float(xy[0]), heading=course, speed=speed_ms)


def _classified_kind(waypoints, own_speed, target: ShipState, t_end_s: float, radar_m: float):
    """The encounter geometry when the target first comes within radar range (or None)."""
    for t in np.arange(0.0, t_end_s + 1e-9, 10.0):
        own = own_state_at(waypoints, own_speed, float(t))
        tgt = target.advanced(float(t))
        if math.hypot(tgt.north - own.north, tgt.east - own.east) <= radar_m:
            enc = _geometry(own, tgt)
            return None if enc is Encounter.NONE else enc.value
    return None


def sample_encounter(
    random: np.random.RandomState,
    kind: str,
    own_waypoints,
    own_speed_ms: float,
    *,
    navigable=None,
    meet_fraction: tuple[float, float] = (0.35, 0.75),
    meet_s_m: float | None = None,
    speed_range_ms: tuple[float, float] = (kn_to_ms(5.0), kn_to_ms(20.0)),
    miss_distance_max_m: float = 0.4 * SAFE_DISTANCE_M,
    min_start_range_m: float = 1.2 * SAFE_DISTANCE_M,
    radar_range_m: float = RADAR_RANGE_M,
    behaviour_weights: tuple[float, float, float] = (0.45, 0.4, 0.15),
    max_tries: int = 200,
) -> EncounterSpec:
    """Draw one target ship meeting the own ship on its route in an encounter of ``kind``.

    Args:
        random: the episode's RandomState (all draws come from it).
        kind: one of :data:`ENCOUNTER_KINDS`.
        own_waypoints: (n, 2) world metres (x east, y north), the own ship's planned route.
        own_speed_ms: the own ship's commanded speed.
        navigable: ``f(x, y) -> bool`` (world metres), e.g. ``chart.navigable_xy``; None = all
            water.
        meet_fraction: where on the route the meeting point may lie (fractions of its length).
        meet_s_m: a fixed along-route distance of the meeting point instead (multi-ship
            encounters meet close together).
        speed_range_ms: the target's speed range (5-20 kn); narrowed by the kind.
        miss_distance_max_m: largest |d| of the construction: the encounter always carries
            risk of collision (d below the safe distance).
        min_start_range_m: the target starts at least this far from the own ship.
        radar_range_m: classification range (the paper's 3.5 nm radar).
        behaviour_weights: probabilities of :data:`BEHAVIOURS`.
        max_tries: draws before :class:`EncounterError`.
    """
    if kind not in ENCOUNTER_KINDS:
        raise ValueError(f"unknown encounter kind {kind!r}; kinds: {', '.join(ENCOUNTER_KINDS)}")
    w = np.asarray(own_waypoints, dtype=float).reshape(-1, 2)
    total = route_length_m(w)
    if total <= 0.0 or own_speed_ms <= 0.0:
        raise EncounterError("the own ship needs a route of positive length and a speed")
    lo_v, hi_v = speed_range_ms
    if kind == "overtaking":
        hi_v = min(hi_v, own_speed_ms - SPEED_MARGIN_MS)
    elif kind == "overtaken":
        lo_v = max(lo_v, own_speed_ms + SPEED_MARGIN_MS)
    if not 0.0 < lo_v <= hi_v:
        raise EncounterError(
            f"no target speed in {speed_range_ms} m/s allows {kind} at own speed {own_speed_ms}"
        )
    weights = np.asarray(behaviour_weights, dtype=float)
    weights = weights / weights.sum()
    (c_lo, c_hi) = _COURSE_RANGES_RAD[kind][0]
    for _ in range(max_tries):
        s = meet_s_m if meet_s_m is not None else random.uniform(*meet_fraction) * total
        s = float(np.clip(s, 0.0, total))
        meet, own_course = _route_point(w, s)
        t_m = s / own_speed_ms
        chi = random.uniform(c_lo, c_hi)
        v_t = random.uniform(lo_v, hi_v)
        d = random.uniform(-miss_distance_max_m, miss_distance_max_m)
        behaviour = BEHAVIOURS[int(random.choice(len(BEHAVIOURS), p=weights))]
        psi_t = wrap_to_2pi(own_course + chi)
        # Relative track at the meeting: v_rel = v_t - v_o (NED); offset d normal to it.
        vn = v_t * math.cos(psi_t) - own_speed_ms * math.cos(own_course)
        ve = v_t * math.sin(psi_t) - own_speed_ms * math.sin(own_course)
        vrel = math.hypot(vn, ve)
        if vrel < 0.5:
            continue
        nn, ne = -ve / vrel, vn / vrel
        meet_n, meet_e = float(meet[1]) + d * nn, float(meet[0]) + d * ne
        start = ShipState(
            north=meet_n - v_t * math.cos(psi_t) * t_m,
            east=meet_e - v_t * math.sin(psi_t) * t_m,
            heading=psi_t,
            speed=v_t,
        )
        own0 = own_state_at(w, own_speed_ms, 0.0)
        if math.hypot(start.north - own0.north, start.east - own0.east) < min_start_range_m:
            continue
        if navigable is not None:
            track = [start.advanced(t) for t in np.linspace(0.0, 2.0 * t_m, 24)]
            if not all(navigable(p.east, p.north) for p in track):
                continue
        if _classified_kind(w, own_speed_ms, start, t_m, radar_range_m) != kind:
            continue
        return EncounterSpec(
            kind=kind,
            start=start,
            meet_xy=(meet_e, meet_n),
            meet_time_s=t_m,
            miss_distance_m=d,
            behaviour=behaviour,
        )
    raise EncounterError(
        f"no {kind} encounter fits this route ({total:.0f} m) in {max_tries} draws"
    )
