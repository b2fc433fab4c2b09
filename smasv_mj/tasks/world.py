"""What a navigation task sails in: a chart, the own ship's route, target ships, obstacles.

A :class:`World` is plain data, built once per task from a named chart or a scenario file.
The task turns it into a MuJoCo scene (through :func:`smasv_mj.scene.compile_scene`) and
moves the pieces that change between episodes (unknown obstacles, start perturbations).
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass, field

import numpy as np

OWN_SHIP = "own"
"""Name (MJCF prefix) of the agent's ship."""
UNKNOWN_PREFIX = "unknown_"
"""Name prefix of the unknown-obstacle cylinder slots (not on the chart, unseen by A*)."""
PARKED_XY_M = (-1.0e6, -1.0e6)
"""Where unused unknown-obstacle slots wait: far outside any chart and any radar."""
TRAFFIC_PREFIX = "tr"
"""Name prefix of the random-traffic target-ship slots (``tr01``, ``tr02``, ...)."""
PARKED_SHIP_XY_M = (1.0e6, -1.0e6)
"""Where target ships that arrived or failed wait (1 km apart), away from parked cylinders."""


@dataclass
class ShipPlan:
    """One ship of a world. Positions in world metres (x east, y north); NED heading, rad."""

    name: str
    start_xy: tuple[float, float]
    heading: float
    speed: float  # m/s through the water at the start
    waypoints: np.ndarray  # (n, 2) world metres, first = start, last = final goal
    behaviour: object | None = None  # traffic behaviour; None for the agent's own ship
    lidar: bool = True

    def __post_init__(self):
        self.waypoints = np.asarray(self.waypoints, dtype=float).reshape(-1, 2)
        if len(self.waypoints) < 2:
            raise ValueError(f"ship {self.name!r}: a route needs at least start and goal")
        if not (np.all(np.isfinite(self.waypoints)) and math.isfinite(self.heading)):
            raise ValueError(f"ship {self.name!r}: non-finite start, heading or waypoint")


@dataclass
class World:
    """A chart, the ships on it and the obstacles not on the chart."""

    chart: object  # smasv_mj.chart.Chart
    own: ShipPlan
    targets: Sequence[ShipPlan] = ()
    obstacles: Sequence[object] = ()  # smasv_mj.scene.Cylinder, fixed (scenario) obstacles
    unknown_slots: int = 0  # cylinders compiled in, placed at random each episode
    traffic_slots: int = 0  # the last this many targets are random traffic, drawn each episode
    route_length_m: float = 0.0
    name: str = "world"
    random_routes: bool = False  # new start, goal and A* route every episode (env_train)
    route_length_range_m: tuple[float, float] = (3704.0, 9260.0)  # start-goal distance
    scenario: object | None = field(default=None, repr=False)  # traffic.Scenario, if any

    @property
    def ships(self) -> list[ShipPlan]:
        return [self.own, *self.targets]

    def apply_layout(self, layout) -> None:
        """Take an episode's own-ship route (``tasks.layout.EpisodeLayout``): start, the
        route's initial heading (the drawn start-heading perturbation is the physics'), and
        the waypoints."""
        from smasv_mj.tasks.worlds import own_plan

        if self.random_routes:
            fresh = own_plan(layout.own_start_xy, layout.own_waypoints)
            self.own.start_xy = fresh.start_xy
            self.own.heading = fresh.heading
            self.own.waypoints = fresh.waypoints
            legs = np.diff(np.asarray(fresh.waypoints, dtype=float), axis=0)
            self.route_length_m = float(np.sum(np.linalg.norm(legs, axis=1)))
