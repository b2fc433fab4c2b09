"""Target-ship behaviours: each gives a rudder command (rad, positive to starboard) per step.

Interface (``docs/interfaces.md``)::

    behaviour.rudder_command(t_s, me: ShipState, others: Sequence[ShipState]) -> delta_rad
    behaviour.reset()

A behaviour that steers by a trained policy says so with a class attribute ``runs_policy = True``
(the multi-ship runs last until every such ship has finished).

``others`` must list the other ships in the same order at every call (rule-following keeps one
:class:`~smasv_mj.colregs.EncounterTracker` per position in that list).

Every target ship is a full-dynamics hull, the same hull as own ship, so that targets turn,
slow in turns and respond to the rudder as own ship does; a kinematic target would make the
stand-on and give-way manoeuvres the agent sees unrealistically crisp.

Behaviours:

* :class:`ConstantCourse` - heading autopilot on a fixed course (speed is the hull's).
* :class:`WaypointRoute` - LOS guidance along waypoints plus the autopilot.
* :class:`RuleFollowing` - wraps a course/route; gives way by a starboard alteration in
  head-on, crossing give-way and overtaking; as stand-on keeps course until action is needed
  (Rule 17(a)(ii): within ``stand_on_act_range_m`` or ``stand_on_act_tcpa_s`` of the CPA with the
  risk still there), then alters to starboard (Rule 17(c)); resumes the course/route once past
  and clear.
* :class:`NonCompliant` - wraps a course/route and ignores every other ship (the paper's ENV4
  TS03, which holds course where it should give way).
* :class:`LateTurn` - wraps a course/route; holds it until another ship comes within
  ``trigger_range_m``, then alters once by ``alteration`` towards the side that ship is on (a
  late, wrong-way turn: the hazard the own ship must still survive).
* :class:`PolicyDriven` - a trained policy: ``policy(observation_fn(t, me, others))`` gives an
  action in [-1, 1], scaled to +-``max_rudder_rad`` (the paper's action range is +-20 deg).
"""

from __future__ import annotations

import math
from collections.abc import Callable, Sequence
from typing import Protocol

import numpy as np

from smasv_mj.colregs import (
    RADAR_RANGE_M,
    RISK_HORIZON_S,
    SAFE_DISTANCE_M,
    Encounter,
    EncounterTracker,
    Role,
    ShipState,
    cpa,
    distance,
    relative_bearing,
    role,
)
from smasv_mj.traffic.autopilot import HeadingAutopilot, LineOfSight
from smasv_mj.units import deg_to_rad, nm_to_m, wrap_to_2pi


class Behaviour(Protocol):
    """What the simulation calls once per control step for each target ship."""

    def rudder_command(self, t_s: float, me: ShipState, others: Sequence[ShipState]) -> float: ...

    def reset(self) -> None: ...


class _Steered:
    """A behaviour defined by a desired heading, steered by a :class:`HeadingAutopilot`."""

    def __init__(self, autopilot: HeadingAutopilot | None = None) -> None:
        self.autopilot = autopilot if autopilot is not None else HeadingAutopilot()

    def desired_heading(self, t_s: float, me: ShipState) -> float:
        raise NotImplementedError

    def rudder_command(self, t_s: float, me: ShipState, others: Sequence[ShipState]) -> float:
        return self.autopilot.command(t_s, me.heading, self.desired_heading(t_s, me))

    def reset(self) -> None:
        self.autopilot.reset()


class ConstantCourse(_Steered):
    """Hold a fixed course (rad, clockwise from north)."""

    def __init__(self, course: float, autopilot: HeadingAutopilot | None = None) -> None:
        super().__init__(autopilot)
        self.course = wrap_to_2pi(course)

    def desired_heading(self, t_s: float, me: ShipState) -> float:
        return self.course


class WaypointRoute(_Steered):
    """Follow (north, east) waypoints (m) with lookahead LOS guidance."""

    def __init__(
        self,
        waypoints,
        autopilot: HeadingAutopilot | None = None,
        **los_kwargs,
    ) -> None:
        super().__init__(autopilot)
        self.los = LineOfSight(waypoints, **los_kwargs)

    def desired_heading(self, t_s: float, me: ShipState) -> float:
        return self.los.desired_heading(me.north, me.east)

    def reset(self) -> None:
        super().reset()
        self.los.reset()


class NonCompliant:
    """Follows its course or route and ignores all other ships (never gives way)."""

    def __init__(self, base: ConstantCourse | WaypointRoute) -> None:
        self.base = base

    def rudder_command(self, t_s: float, me: ShipState, others: Sequence[ShipState]) -> float:
        return self.base.rudder_command(t_s, me, ())

    def reset(self) -> None:
        self.base.reset()


class RuleFollowing:
    """Gives way and stands on as the COLREGs ask, around a course or route.

    Avoiding action is a course alteration ``chi_ref + side * dchi`` where ``chi_ref`` is the
    desired heading of the base behaviour when the action starts, ``side`` is +1 (starboard)
    except when overtaken by a ship on own starboard side (then port, away from it), and
    ``dchi`` is the smallest of 30, 40, ..., 90 deg whose predicted DCPA (own ship on the new
    course at present speed, the other ship at its present velocity) is at least
    ``clear_factor * safe_distance_m``; 30 deg is the least "readily apparent" alteration
    (Rule 8(b)). During one action ``dchi`` only grows. The action ends when every held
    encounter is past and clear (:class:`~smasv_mj.colregs.EncounterTracker`).
    """

    def __init__(
        self,
        base: ConstantCourse | WaypointRoute,
        *,
        safe_distance_m: float = SAFE_DISTANCE_M,
        horizon_s: float = RISK_HORIZON_S,
        max_range_m: float = RADAR_RANGE_M,
        stand_on_act_range_m: float = nm_to_m(1.0),
        stand_on_act_tcpa_s: float = 240.0,
        clear_factor: float = 1.2,
        min_alteration: float = deg_to_rad(30.0),
        max_alteration: float = deg_to_rad(90.0),
        alteration_step: float = deg_to_rad(10.0),
    ) -> None:
        self.base = base
        self.safe_distance_m = safe_distance_m
        self.horizon_s = horizon_s
        self.max_range_m = max_range_m
        self.stand_on_act_range_m = stand_on_act_range_m
        self.stand_on_act_tcpa_s = stand_on_act_tcpa_s
        self.clear_factor = clear_factor
        self.alterations = np.arange(
            min_alteration, max_alteration + 1e-9, alteration_step, dtype=float
        )
        self.reset()

    def reset(self) -> None:
        self.base.reset()
        self.trackers: list[EncounterTracker] = []
        self.avoiding = False
        self.reference_course = 0.0
        self.side = 1.0
        self.alteration = 0.0

    def _tracker(self, i: int) -> EncounterTracker:
        while len(self.trackers) <= i:
            self.trackers.append(
                EncounterTracker(
                    safe_distance_m=self.safe_distance_m,
                    horizon_s=self.horizon_s,
                    max_range_m=self.max_range_m,
                )
            )
        return self.trackers[i]

    def _needs_action(self, me: ShipState, other: ShipState, enc: Encounter) -> bool:
        r = role(enc)
        if r is Role.GIVE_WAY:
            return True
        if r is Role.STAND_ON:
            dcpa, tcpa = cpa(me, other)
            at_risk = dcpa < self.safe_distance_m and tcpa >= 0.0
            close = distance(me, other) <= self.stand_on_act_range_m or (
                0.0 <= tcpa <= self.stand_on_act_tcpa_s
            )
            return at_risk and close
        return False

    def _alteration_needed(self, me: ShipState, threats: list[ShipState]) -> float:
        for dchi in self.alterations:
            trial = ShipState(me.north, me.east, self.reference_course + self.side * dchi, me.speed)
            if all(
                cpa(trial, o)[0] >= self.clear_factor * self.safe_distance_m
                or cpa(trial, o)[1] < 0.0
                for o in threats
            ):
                return float(dchi)
        return float(self.alterations[-1])

    def rudder_command(self, t_s: float, me: ShipState, others: Sequence[ShipState]) -> float:
        held = [(o, self._tracker(i).update(me, o, t_s)) for i, o in enumerate(others)]
        active = [(o, e) for o, e in held if e is not Encounter.NONE]
        threats = [(o, e) for o, e in active if self._needs_action(me, o, e)]
        if not self.avoiding and threats:
            self.avoiding = True
            self.reference_course = self.base.desired_heading(t_s, me)
            self.alteration = 0.0
            o, e = min(threats, key=lambda oe: distance(me, oe[0]))
            beta = relative_bearing(me, o)
            self.side = -1.0 if (e is Encounter.OVERTAKEN and 0.0 < beta < math.pi) else 1.0
        elif self.avoiding and not active:
            self.avoiding = False
        if not self.avoiding:
            return self.base.rudder_command(t_s, me, others)
        if threats:
            self.alteration = max(
                self.alteration, self._alteration_needed(me, [o for o, _ in threats])
            )
        desired = self.reference_course + self.side * self.alteration
        return self.base.autopilot.command(t_s, me.heading, desired)


class LateTurn:
    """Holds its course/route, then turns towards the nearest ship once it is close."""

    def __init__(
        self,
        base: ConstantCourse | WaypointRoute,
        *,
        trigger_range_m: float = nm_to_m(1.0),
        alteration: float = deg_to_rad(40.0),
    ) -> None:
        self.base = base
        self.trigger_range_m = trigger_range_m
        self.alteration = alteration
        self.reset()

    def reset(self) -> None:
        self.base.reset()
        self.course: float | None = None

    def rudder_command(self, t_s: float, me: ShipState, others: Sequence[ShipState]) -> float:
        if self.course is None and others:
            near = min(others, key=lambda o: distance(me, o))
            if distance(me, near) <= self.trigger_range_m:
                beta = relative_bearing(me, near)
                side = 1.0 if beta < math.pi else -1.0  # starboard side -> turn to starboard
                self.course = wrap_to_2pi(
                    self.base.desired_heading(t_s, me) + side * self.alteration
                )
        if self.course is None:
            return self.base.rudder_command(t_s, me, others)
        return self.base.autopilot.command(t_s, me.heading, self.course)


class PolicyDriven:
    """Steered by a policy: ``action = policy(observation_fn(t_s, me, others))`` in [-1, 1].

    ``observation_fn`` is supplied by the task layer (it knows the observation layout, the
    ship's goal and its lidar); this class only scales the action to a rudder command.
    """

    runs_policy = True

    def __init__(
        self,
        policy: Callable[[np.ndarray], np.ndarray | float],
        observation_fn: Callable[[float, ShipState, Sequence[ShipState]], np.ndarray],
        *,
        max_rudder_rad: float = deg_to_rad(20.0),
        reset_fn: Callable[[], None] | None = None,
    ) -> None:
        self.policy = policy
        self.observation_fn = observation_fn
        self.max_rudder_rad = max_rudder_rad
        self.reset_fn = reset_fn

    def rudder_command(self, t_s: float, me: ShipState, others: Sequence[ShipState]) -> float:
        action = np.asarray(self.policy(self.observation_fn(t_s, me, others)), dtype=float)
        if action.size != 1:
            raise ValueError(f"policy must return one action (the rudder), got {action.shape}")
        a = float(action.reshape(()))
        if not math.isfinite(a):
            raise ValueError(f"policy returned a non-finite action: {a}")
        return max(-1.0, min(1.0, a)) * self.max_rudder_rad

    def reset(self) -> None:
        if self.reset_fn is not None:
            self.reset_fn()
