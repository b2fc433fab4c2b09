"""Scenario files (smasv_mj.traffic) → the task's ships: routes and behaviours.

A scenario gives positions as (north, east); the task's world frame is (x east, y north).
Target ships get a route for the waypoint bookkeeping the task does for every ship: their own
route, or the A* route to their goal, or (constant course, no goal) a leg along their course
to the chart's edge. Policy-driven targets are steered by the task itself (it builds their
observations the way it builds the own ship's), so they carry no behaviour object here.
"""

from __future__ import annotations

import math

import numpy as np

from smasv_mj.tasks.world import ShipPlan


def scenario_chart(scenario):
    """The chart a scenario sails on (a named area, or land-free open sea)."""
    from smasv_mj.traffic import scenario_chart as _chart

    return _chart(scenario)


def _file(scenario) -> str:
    return str(scenario.path) if scenario.path is not None else f"<{scenario.name}>"


def _xy(ne) -> tuple[float, float]:
    return float(ne[1]), float(ne[0])


def _leg_to_edge(chart, start_xy, heading) -> np.ndarray:
    """Start and a point along ``heading`` at the chart's edge (constant-course targets)."""
    xmin, ymin, xmax, ymax = chart.bounds_xy
    span = math.hypot(xmax - xmin, ymax - ymin)
    end = (start_xy[0] + span * math.sin(heading), start_xy[1] + span * math.cos(heading))
    return np.array([start_xy, end], dtype=float)


def target_plans(scenario, chart) -> list[ShipPlan]:
    """One :class:`ShipPlan` per scenario target ship, with its behaviour (None = policy)."""
    from smasv_mj.planning import PlanningError
    from smasv_mj.planning import plan_route as plan
    from smasv_mj.traffic import ScenarioError, make_behaviour

    plans = []
    for i, t in enumerate(scenario.targets):
        start = (t.initial.east, t.initial.north)
        if t.route:
            waypoints = np.array([start, *(_xy(p) for p in t.route)], dtype=float)
        elif t.goal is not None:
            try:
                waypoints = plan(chart, start, _xy(t.goal)).waypoints
            except PlanningError as exc:
                raise ScenarioError(
                    f"{_file(scenario)}: targets[{i}] ({t.name}).goal: {exc}"
                ) from None
        else:
            waypoints = _leg_to_edge(chart, start, t.initial.heading)
        behaviour = None if t.behaviour == "policy" else make_behaviour(t)
        plans.append(
            ShipPlan(
                name=t.name,
                start_xy=start,
                heading=t.initial.heading,
                speed=t.initial.speed,
                waypoints=waypoints,
                behaviour=behaviour,
                # Only ships that steer by the policy need their own beams.
                lidar=t.behaviour == "policy",
            )
        )
    return plans
