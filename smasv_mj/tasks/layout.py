"""What changes between episodes of a world: the own ship's route, unknown obstacles, traffic.

:func:`sample_episode` draws an :class:`EpisodeLayout` from the task's RandomState, in a
fixed order (route, start-heading perturbation, unknown obstacles, traffic) so that a world
without traffic slots draws exactly what it drew before traffic existed, and an episode with
its traffic removed keeps its route and obstacles (the counterfactual of the COLREG battery).
No MuJoCo here: the task applies the layout to its physics.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

from smasv_mj.scene.hull import beam_hull_extent_m

_EXTENT = beam_hull_extent_m()
SHIP_LENGTH_M = float(_EXTENT[0] + _EXTENT[len(_EXTENT) // 2])
"""L of the collision box (bow beam plus stern beam), 116 m."""

ROUTE_TRIES = 200
"""Start/goal draws before the sampler falls back to drawing the start from open water."""


@dataclass
class TrafficShip:
    """One drawn target ship: its encounter and its behaviour's parameters."""

    spec: object  # smasv_mj.traffic.encounters.EncounterSpec
    trigger_range_m: float | None = None  # late_turn: range at which it turns


@dataclass
class EpisodeLayout:
    """Everything random about one episode (world metres, NED heading rad)."""

    own_start_xy: tuple[float, float]
    own_heading: float
    own_waypoints: np.ndarray
    unknown: np.ndarray = field(default_factory=lambda: np.zeros((0, 3)))  # x, y, radius m
    traffic: list[TrafficShip] = field(default_factory=list)


def keep_clear_m(config) -> float:
    """Clearance of an unknown obstacle's edge from the start and the goal: the safe
    distance S1 (0.5 nm). The ship then meets it at least S1 out, inside radar range, with
    room for a turn (tactical diameter ~0.3 nm); and the goal circle stays open. Three S1
    (2.8 km) left no room on the shorter 2-5 nm training routes: a third of env_train
    episodes had no unknown obstacle at all."""
    return config.reward.safe_distance_m


class EpisodeSampler:
    """Draws :class:`EpisodeLayout`\\ s for one world (caches its inflated grid)."""

    def __init__(self, world, config):
        self.world = world
        self.config = config
        self._inflated = None
        self._free_cells = None

    # ------------------------------------------------------------------ route
    def inflated(self) -> np.ndarray:
        """The chart grid inflated by the safe distance (A*'s forbidden cells)."""
        if self._inflated is None:
            from smasv_mj.planning import inflate

            self._inflated = inflate(self.world.chart, self.config.reward.safe_distance_m)
        return self._inflated

    def clear_of_hazards(self, xy) -> bool:
        """Whether world point ``xy`` lies outside the chart's safe-distance inflation."""
        row, col = self.world.chart.cell_of(float(xy[0]), float(xy[1]))
        grid = self.inflated()
        ny, nx = grid.shape
        return 0 <= row < ny and 0 <= col < nx and not grid[row, col]

    def _random_water_point(self, random) -> np.ndarray:
        """A start drawn uniformly over the open-water cells (charts mostly land)."""
        chart = self.world.chart
        if self._free_cells is None:
            rows, cols = np.nonzero(~self.inflated().astype(bool))
            self._free_cells = np.stack([rows, cols], axis=1)
        if len(self._free_cells) == 0:
            raise RuntimeError(f"chart {chart.name!r} has no water outside the safe distance")
        row, col = self._free_cells[int(random.randint(len(self._free_cells)))]
        xmin, ymin, _, _ = chart.bounds_xy
        cell = chart.cell_m
        return np.array([xmin + (col + 0.5) * cell, ymin + (row + 0.5) * cell])

    def sample_route(self, random):
        """A new start, goal and A* route on water, as the paper does every training round.

        Uniform draws over the chart first (what ``env_train`` always did); a chart that is
        mostly land then draws its starts from the open-water cells."""
        from smasv_mj.planning import PlanningError
        from smasv_mj.tasks.worlds import own_plan, plan

        chart = self.world.chart
        xmin, ymin, xmax, ymax = chart.bounds_xy
        margin = 2.0 * self.config.reward.safe_distance_m
        lo, hi = self.world.route_length_range_m
        last_error = None
        for attempt in range(2 * ROUTE_TRIES):
            if attempt < ROUTE_TRIES:
                start = np.array(
                    [
                        random.uniform(xmin + margin, xmax - margin),
                        random.uniform(ymin + margin, ymax - margin),
                    ]
                )
            else:
                start = self._random_water_point(random)
            bearing = random.uniform(0.0, 2.0 * math.pi)
            dist = random.uniform(lo, hi)
            goal = start + dist * np.array([math.sin(bearing), math.cos(bearing)])
            if not (
                xmin + margin <= goal[0] <= xmax - margin
                and ymin + margin <= goal[1] <= ymax - margin
            ):
                continue
            # Both ends at least the safe distance from land, walls and charted hazards: a
            # start beside a cylinder is a collision the agent never had a chance to avoid.
            if not (self.clear_of_hazards(start) and self.clear_of_hazards(goal)):
                continue
            try:
                route = plan(chart, start, goal, inflated=self.inflated())
            except PlanningError as exc:  # start/goal in the inflated zone, or no route
                last_error = exc
                continue
            return own_plan(start, route.waypoints)
        raise RuntimeError(
            f"could not sample a navigable route of {lo:.0f}-{hi:.0f} m on chart "
            f"{chart.name!r} in {2 * ROUTE_TRIES} tries (last planner error: {last_error})"
        )

    # ------------------------------------------------------------------ obstacles
    def _obstacle_fits(self, xy, r, placed, start, goal) -> bool:
        clear = keep_clear_m(self.config)
        if np.hypot(*(xy - start)) < clear + r or np.hypot(*(xy - goal)) < clear + r:
            return False
        if not self.world.chart.navigable_xy(float(xy[0]), float(xy[1])):
            return False
        for x, y, rr in placed:
            if math.hypot(xy[0] - x, xy[1] - y) < r + rr + 4 * SHIP_LENGTH_M:
                return False
        return True

    def sample_unknown(self, random, route: np.ndarray, start) -> np.ndarray:
        """Random cylinders near the route, unknown to A*: the paper's generalisation test."""
        cfg = self.config
        lo, hi = cfg.unknown_obstacles
        n = min(int(random.randint(lo, hi + 1)) if hi > 0 else 0, self.world.unknown_slots)
        seg = np.diff(route, axis=0)
        seg_len = np.linalg.norm(seg, axis=1)
        total = float(seg_len.sum())
        rmin, rmax = cfg.unknown_obstacle_radius_m
        keep_clear = keep_clear_m(cfg)  # not on top of the start or the goal
        start, goal = np.asarray(start), route[-1]
        placed = []
        attempts = 0
        while len(placed) < n and attempts < 200 * max(n, 1):
            attempts += 1
            s = random.uniform(keep_clear, max(keep_clear, total - keep_clear))
            k = int(np.searchsorted(np.cumsum(seg_len), s))
            k = min(k, len(seg) - 1)
            along = s - (np.cumsum(seg_len)[k] - seg_len[k])
            direction = seg[k] / max(seg_len[k], 1e-9)
            normal = np.array([-direction[1], direction[0]])
            offset = random.uniform(-1.0, 1.0) * cfg.unknown_obstacle_offset_m
            xy = route[k] + direction * along + normal * offset
            r = random.uniform(rmin, rmax)
            if not self._obstacle_fits(xy, r, placed, start, goal):
                continue
            placed.append((xy[0], xy[1], r))
        return np.array(placed, dtype=float).reshape(-1, 3)

    # ------------------------------------------------------------------ traffic
    def sample_traffic(self, random, route: np.ndarray, own_speed: float) -> list[TrafficShip]:
        """This episode's random target ships (``TaskConfig.traffic``): encounter geometries
        timed to meet the own ship on its route; several meet near one point."""
        if self.world.traffic_slots == 0:
            return []
        from smasv_mj.traffic.encounters import BEHAVIOURS, EncounterError, sample_encounter

        cfg = self.config
        s1 = cfg.reward.safe_distance_m
        lo, hi = cfg.traffic
        n = int(random.randint(lo, hi + 1))
        kinds = cfg.traffic_kinds
        meet_s = None
        specs = []
        for _ in range(n):
            for _attempt in range(len(kinds) + 2):
                kind = kinds[int(random.randint(len(kinds)))]
                try:
                    spec = sample_encounter(
                        random,
                        kind,
                        route,
                        own_speed,
                        navigable=self.world.chart.navigable_xy,
                        meet_s_m=meet_s,
                        speed_range_ms=cfg.traffic_speed_range_ms,
                        behaviour_weights=cfg.traffic_behaviours,
                        min_start_range_m=2.0 * s1,
                        max_tries=60,
                    )
                except EncounterError:
                    continue
                specs.append(spec)
                break
            if specs and meet_s is None:
                # Further ships meet near the first one: multi-ship encounters, duties that
                # may conflict (e.g. give way to one while standing on for another).
                s0 = specs[0].meet_time_s * own_speed
                meet_s = s0 + random.uniform(-1.0, 1.0) * s1
        ships = []
        for spec in specs[: self.world.traffic_slots]:
            trigger = None
            if spec.behaviour == BEHAVIOURS[2]:
                trigger = random.uniform(0.6, 1.2) * 2.0 * s1
            ships.append(TrafficShip(spec, trigger))
        return ships

    # ------------------------------------------------------------------ all of it
    def sample(self, random) -> EpisodeLayout:
        """The next episode's layout (module docstring: the order of the draws)."""
        world, cfg = self.world, self.config
        own = self.sample_route(random) if world.random_routes else world.own
        heading = own.heading
        if cfg.random_start_heading_rad > 0:
            heading += random.uniform(-cfg.random_start_heading_rad, cfg.random_start_heading_rad)
        waypoints = np.asarray(own.waypoints, dtype=float)
        unknown = self.sample_unknown(random, waypoints, own.start_xy)
        traffic = self.sample_traffic(random, waypoints, world.own.speed)
        return EpisodeLayout(
            own_start_xy=tuple(own.start_xy),
            own_heading=float(heading),
            own_waypoints=waypoints,
            unknown=unknown,
            traffic=traffic,
        )
