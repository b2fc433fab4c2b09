"""Legs inside a sea area for the generalisation experiment: start, goal and A* route.

The areas' default routes are 20-1,276 km long (hours of simulated time each); the paper's
figures show tens of nautical miles. A *leg* of a given straight-line length is drawn inside
the area from the episode's own generator:

1. the chart inflated by the safe distance S1 (:func:`smasv_mj.planning.inflate`): a cell is
   free when it is water at least S1 from land, the forbidden zones and charted hazards;
2. the start: a free cell drawn uniformly among all free cells (a point in it, uniform);
3. the goal: a free cell drawn uniformly among the free cells whose centre lies between
   ``lo`` and ``hi`` from the start (none: draw another start);
4. the A* route between them (:func:`smasv_mj.planning.plan_route` on the same inflated grid);
   no route (start and goal in different basins): draw again.

Drawing from the free cells themselves, not from the area's bounding box, is what makes it
work on charts that are mostly land: on ``chesapeake`` 7 % of the box is free water (the
bay's deep channel at the 6.8 m safety depth), and a start and a goal drawn from the box (the
training task's sampler) are both free in one draw in 50 for 2-5 nm legs and one in 800 for
10-30 nm legs (Monte Carlo, 20,000 draws).

The leg becomes an episode as a scenario file (:func:`leg_scenario`: the area's chart, the own
ship's start, the A* route's waypoints as its ``route`` (ending at the goal) and its initial
heading along the first A* leg, at 12 kn); the task adds its unknown obstacles near the route
from the episode's seed. The route must be written out: a scenario file's own ship sails
straight legs between the points it is given, so a file with the goal alone would send it
across whatever land lies between (until 2026-12-22 the legs were written that way: on the
legs whose A* route bends, the ship was steered at the land; see the README).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from smasv_mj.colregs import SAFE_DISTANCE_M
from smasv_mj.units import m_to_nm, nm_to_m

LEG_RANGE_M = (nm_to_m(10.0), nm_to_m(30.0))
"""Default straight-line start-goal distance of a leg, 10-30 nm."""
MAX_TRIES = 200

_INFLATED: dict[int, np.ndarray] = {}


class LegError(RuntimeError):
    """No leg of the asked length fits the area."""


@dataclass(frozen=True)
class Leg:
    """One leg: world metres (x east, y north)."""

    start_xy: tuple[float, float]
    goal_xy: tuple[float, float]
    heading_rad: float  # NED course of the route's first leg
    route_length_m: float
    straight_m: float
    waypoints_xy: tuple[tuple[float, float], ...] = ()
    """The A* route after the start, world x, y, m; the last point is the goal."""


def inflated_grid(chart, safe_distance_m: float = SAFE_DISTANCE_M) -> np.ndarray:
    """The chart's grid inflated by the safe distance (cached per chart object)."""
    key = id(chart)
    if key not in _INFLATED:
        from smasv_mj.planning import inflate

        _INFLATED[key] = np.asarray(inflate(chart, safe_distance_m), bool)
    return _INFLATED[key]


def free_cell_centres(chart, inflated: np.ndarray) -> np.ndarray:
    """(k, 2) world x, y of the centres of every free (not inflated) cell."""
    rows, cols = np.nonzero(~inflated)
    x0, y0 = chart.origin_xy_m
    return np.stack([x0 + (cols + 0.5) * chart.cell_m, y0 + (rows + 0.5) * chart.cell_m], axis=1)


def sample_leg(
    chart,
    rng: np.random.Generator,
    length_m: tuple[float, float] = LEG_RANGE_M,
    *,
    safe_distance_m: float = SAFE_DISTANCE_M,
    max_tries: int = MAX_TRIES,
) -> Leg:
    """Draw one leg on ``chart`` (see the module docstring)."""
    from smasv_mj.planning import PlanningError, plan_route

    lo, hi = length_m
    if not 0 < lo <= hi:
        raise ValueError(f"leg length must satisfy 0 < min <= max, got {length_m!r}")
    inflated = inflated_grid(chart, safe_distance_m)
    centres = free_cell_centres(chart, inflated)
    if len(centres) == 0:
        raise LegError(f"chart {chart.name!r} has no water {safe_distance_m:.0f} m from land")
    half = 0.5 * chart.cell_m
    last = None
    for _ in range(max_tries):
        s = centres[rng.integers(len(centres))]
        d = np.hypot(*(centres - s).T)
        far = np.flatnonzero((d >= lo) & (d <= hi))
        if far.size == 0:
            last = "no free cell at that distance from the start"
            continue
        g = centres[far[rng.integers(far.size)]]
        start = s + rng.uniform(-half, half, 2) * 0.9
        goal = g + rng.uniform(-half, half, 2) * 0.9
        try:
            route = plan_route(
                chart, tuple(start), tuple(goal), safe_distance_m=safe_distance_m, inflated=inflated
            )
        except PlanningError as exc:
            last = str(exc)
            continue
        w = np.asarray(route.waypoints, float)
        heading = math.atan2(w[1, 0] - w[0, 0], w[1, 1] - w[0, 1]) % (2.0 * math.pi)
        return Leg(
            (float(start[0]), float(start[1])),
            (float(goal[0]), float(goal[1])),
            heading,
            float(route.length_m),
            float(np.hypot(*(goal - start))),
            tuple((float(x), float(y)) for x, y in w[1:]),
        )
    raise LegError(
        f"no {m_to_nm(lo):.0f}-{m_to_nm(hi):.0f} nm leg on chart {chart.name!r} in {max_tries} "
        f"tries ({last})"
    )


def leg_scenario(area: str, leg: Leg, name: str, speed_kn: float = 12.0) -> dict:
    """A scenario table sailing ``leg`` on chart ``area`` (no target ship): the own ship's
    ``route`` is the leg's A* waypoints (its goal alone where the leg has none)."""
    if leg.waypoints_xy:
        where = {"route": [{"north_m": y, "east_m": x} for x, y in leg.waypoints_xy]}
    else:
        where = {"goal": {"north_m": leg.goal_xy[1], "east_m": leg.goal_xy[0]}}
    return {
        "name": name,
        "description": (
            f"Sea-area leg on {area}: {m_to_nm(leg.straight_m):.1f} nm start to goal, "
            f"A* route {m_to_nm(leg.route_length_m):.1f} nm."
        ),
        "chart": area,
        "own": {
            "start": {"north_m": leg.start_xy[1], "east_m": leg.start_xy[0]},
            **where,
            "heading_deg": math.degrees(leg.heading_rad),
            "speed_kn": speed_kn,
        },
    }
