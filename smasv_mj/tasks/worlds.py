"""Worlds for the registered tasks: named charts (with A* routes) and scenario files."""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np

from smasv_mj.tasks.config import TaskConfig
from smasv_mj.tasks.world import (
    OWN_SHIP,
    PARKED_SHIP_XY_M,
    PARKED_XY_M,
    TRAFFIC_PREFIX,
    UNKNOWN_PREFIX,
    ShipPlan,
    World,
)
from smasv_mj.units import kn_to_ms, nm_to_m

PHYSICS_TIMESTEP_S = 0.2
"""Physics step of the tasks, s. Measured with ``python -m smasv_mj.maneuver`` against the
0.05 s trials: 35 deg turning circle advance 370.7 vs 373.1 m, tactical diameter 531.0 vs
531.9 m; 10/10 zig-zag overshoots 4.28/5.45 vs 4.19/5.46 deg — well inside what a 116 m ship
needs for collision avoidance at 0.5 nm. The steering gear's 0.5 s time constant stays
stable (dt/T = 0.4 < 2 for explicit Euler). The hull tests use smaller steps for the
reference comparison."""

SERVICE_SPEED_MS = kn_to_ms(12.0)
"""The paper's constant 12 kn."""

ROUTE_LENGTH_M = (nm_to_m(2.0), nm_to_m(5.0))
"""Straight-line start-goal distance of random training routes (env_train)."""


def _bearing(a, b) -> float:
    """NED bearing (clockwise from north) from world point a to b, rad."""
    return math.atan2(b[0] - a[0], b[1] - a[1]) % (2 * math.pi)


def own_plan(start_xy, waypoints) -> ShipPlan:
    """The agent's ship at ``start_xy`` heading for the first waypoint at 12 kn."""
    waypoints = np.asarray(waypoints, dtype=float)
    return ShipPlan(
        name=OWN_SHIP,
        start_xy=(float(start_xy[0]), float(start_xy[1])),
        heading=_bearing(waypoints[0], waypoints[1]),
        speed=SERVICE_SPEED_MS,
        waypoints=waypoints,
    )


def plan(chart, start_xy, goal_xy, inflated=None):
    """A* route on the chart inflated by the safe distance (smasv_mj.planning)."""
    from smasv_mj.planning import plan_route

    return plan_route(chart, tuple(start_xy), tuple(goal_xy), inflated=inflated)


def chart_world(
    name: str,
    config: TaskConfig,
    *,
    random_routes: bool = False,
    route_length_m: tuple[float, float] = ROUTE_LENGTH_M,
) -> World:
    """A named chart's world: its default start and goal (or random ones each episode)."""
    from smasv_mj.chart import load as load_chart

    chart = load_chart(name)
    if chart.default_start is None or chart.default_goal is None:
        raise ValueError(f"chart {name!r} has no default start/goal for a task")
    lo, hi = route_length_m
    if not 0 < lo <= hi:
        raise ValueError(f"route_length_m must satisfy 0 < min <= max, got {route_length_m!r}")
    route = plan(chart, chart.default_start, chart.default_goal)
    world = World(
        chart=chart,
        own=own_plan(chart.default_start, route.waypoints),
        targets=traffic_slots(config.traffic[1]),
        traffic_slots=config.traffic[1],
        unknown_slots=config.unknown_obstacles[1],
        route_length_m=float(route.length_m),
        name=name,
        random_routes=bool(random_routes),
        route_length_range_m=(float(lo), float(hi)),
    )
    return world


def traffic_slots(n: int) -> list[ShipPlan]:
    """``n`` parked target ships for random traffic (placed by the task every episode)."""
    from smasv_mj.traffic import ConstantCourse

    x, y = PARKED_SHIP_XY_M
    return [
        ShipPlan(
            name=f"{TRAFFIC_PREFIX}{i + 1:02d}",
            start_xy=(x + 1000.0 * (i + 20), y),
            heading=0.0,
            speed=0.0,
            waypoints=np.array([(x + 1000.0 * (i + 20), y), (x + 1000.0 * (i + 20), y + 1.0)]),
            behaviour=ConstantCourse(0.0),
        )
        for i in range(n)
    ]


def scenario_task_names() -> list[str]:
    """Names of the shipped scenario files (``scenarios/*.toml``)."""
    from smasv_mj.traffic import list_scenarios

    return list(list_scenarios())


def scenario_world(name_or_path: str, config: TaskConfig) -> World:
    """A scenario file's world: chart (or open sea), own ship, target ships, obstacles."""
    from smasv_mj.scene import Cylinder
    from smasv_mj.tasks.scenario_adapter import scenario_chart, target_plans
    from smasv_mj.traffic import load_scenario

    scenario = load_scenario(name_or_path)
    chart = scenario_chart(scenario)
    own = scenario.own
    start_xy = (own.initial.east, own.initial.north)
    if own.route:
        waypoints = np.array([(e, n) for n, e in own.route], dtype=float)
        if np.hypot(*(waypoints[0] - start_xy)) > 1.0:
            waypoints = np.vstack([start_xy, waypoints])
        length = float(np.sum(np.linalg.norm(np.diff(waypoints, axis=0), axis=1)))
    else:
        goal_xy = (own.goal[1], own.goal[0])
        route = plan(chart, start_xy, goal_xy)
        waypoints, length = route.waypoints, float(route.length_m)
    plan_own = own_plan(start_xy, waypoints)
    plan_own.heading = own.initial.heading
    plan_own.speed = own.initial.speed
    obstacles = [
        Cylinder(name=o.name, x_m=o.east, y_m=o.north, radius_m=o.radius)
        for o in scenario.obstacles
    ]
    world = World(
        chart=chart,
        own=plan_own,
        targets=target_plans(scenario, chart) + traffic_slots(config.traffic[1]),
        traffic_slots=config.traffic[1],
        obstacles=obstacles,
        unknown_slots=config.unknown_obstacles[1],
        route_length_m=length,
        name=scenario.name if not str(name_or_path).endswith(".toml") else Path(name_or_path).stem,
        scenario=scenario,
    )
    return world


def build_physics(world: World, config: TaskConfig):
    """Compile the world into MJCF and load it as a :class:`NavigationPhysics`."""
    from smasv_mj.scene import Cylinder, ShipSpec, compile_scene
    from smasv_mj.tasks.physics import NavigationPhysics

    ships = [
        ShipSpec(p.name, p.start_xy[0], p.start_xy[1], p.heading, lidar=p.lidar)
        for p in world.ships
    ]
    rmin = config.unknown_obstacle_radius_m[0]
    slots = [
        Cylinder(
            name=f"{UNKNOWN_PREFIX}{i:02d}", x_m=PARKED_XY_M[0], y_m=PARKED_XY_M[1], radius_m=rmin
        )
        for i in range(world.unknown_slots)
    ]
    xml, assets = compile_scene(world.chart, ships, list(world.obstacles) + slots)
    physics = NavigationPhysics.from_xml_string(xml, assets)
    physics.model.opt.timestep = PHYSICS_TIMESTEP_S
    if not config.traffic_contacts:
        _no_traffic_to_traffic_contacts(physics, [p.name for p in world.targets])
    return physics


def _no_traffic_to_traffic_contacts(physics, target_names) -> None:
    """Target hulls touch the own ship and static obstacles but not each other.

    Bits: obstacles ``contype 1``; the own hull ``contype 2, conaffinity 1|4``; target hulls
    ``contype 4, conaffinity 1``. A pair touches when ``contype_a & conaffinity_b`` or
    ``contype_b & conaffinity_a`` is non-zero: own-target 4 & 5, target-obstacle 1 & 1,
    target-target 4 & 1 = 0 both ways.
    """
    import mujoco

    m = physics.model.ptr
    targets = set(target_names)
    for g in range(m.ngeom):
        body = mujoco.mj_id2name(m, mujoco.mjtObj.mjOBJ_BODY, int(m.geom_bodyid[g])) or ""
        if not body.endswith("/hull") or m.geom_contype[g] == 0:
            continue
        if body[: -len("/hull")] in targets:
            m.geom_contype[g], m.geom_conaffinity[g] = 4, 1
        else:
            m.geom_contype[g], m.geom_conaffinity[g] = 2, 5
