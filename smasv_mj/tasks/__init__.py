"""The dm_control task suite: ``load(task_name)`` like ``dm_control.suite.load``.

Tasks (``ALL_TASKS``):

* ``env_train`` — the paper's training sea (nine charted cylinders), a random start and goal
  on water each episode (the paper places the ship "in a new position" every round), the
  A* route between them, and random unknown obstacles near the route.
* ``env_train_fixed`` — the same sea, the paper's fixed start (0, 0) and the chart's goal.
* ``env_train_traffic`` — ``env_train`` with 0-3 random target ships every episode on
  encounter geometries drawn from the Rules (head-on, crossing from either side, overtaking,
  being overtaken, and several at once), timed to meet the own ship on its route, 5-20 kn,
  mixed behaviours (constant course, rule-following, a late turn towards the own ship);
  target ships do not collide with each other; R_c at ten times the paper's weight
  (``smasv_mj.tasks.colregs_reward``).
* ``env_train_paper`` — ``env_train`` with exactly the paper's state vector (eq. 20) as the
  observation, for the comparison that chose the default observation (README).
* one task per named sea area (``smasv_mj.chart.list_charts()``): the area's default start
  and goal, its A* route, random unknown obstacles (the paper's generalisation test).
* one task per scenario file (``scenarios/*.toml``): COLREG encounters, multi-ship runs.

Any scenario file path loads as a task too: ``load("path/to/my_scenario.toml")``.
"""

from __future__ import annotations

import dataclasses
from collections.abc import Callable
from pathlib import Path

from dm_control.rl import control

from smasv_mj.tasks.config import OBSERVATION_VARIANTS, TaskConfig
from smasv_mj.tasks.navigation import MAX_RUDDER_COMMAND_RAD, Navigation
from smasv_mj.tasks.physics import NavigationPhysics
from smasv_mj.tasks.reward import TERM_NAMES, RewardWeights
from smasv_mj.tasks.world import OWN_SHIP, World
from smasv_mj.tasks.worlds import (
    PHYSICS_TIMESTEP_S,
    build_physics,
    chart_world,
    scenario_task_names,
    scenario_world,
)

__all__ = [
    "ALL_TASKS",
    "SUITE",
    "TaskEntry",
    "default_options",
    "register",
    "MAX_RUDDER_COMMAND_RAD",
    "OBSERVATION_VARIANTS",
    "OWN_SHIP",
    "PHYSICS_TIMESTEP_S",
    "TERM_NAMES",
    "Navigation",
    "NavigationPhysics",
    "RewardWeights",
    "TaskConfig",
    "World",
    "load",
]


_UNKNOWN_DEFAULT = (1, 3)
TRAFFIC_DEFAULT = (0, 3)
"""Target ships per ``env_train_traffic`` episode."""
COLREGS_SCALE_TRAFFIC = 10.0
"""R_c weight factor of ``env_train_traffic``: at the paper's lambda_c (1.5 per nm) a 30 deg
starboard alteration earns ~3 per step at 2 nm while it costs ~16 per step of progress
(R_g, 10 per metre): the Rules would not pay. Ten times makes a compliant alteration worth
about what it costs."""


@dataclasses.dataclass(frozen=True)
class TaskEntry:
    """One registered task: how its world is built and its TaskConfig defaults."""

    name: str
    world: Callable[..., World]  # (config, **world_kwargs) -> World
    defaults: dict
    tags: tuple[str, ...] = ()


SUITE: dict[str, TaskEntry] = {}
"""Every registered task by name (like dm_control's ``suite._DOMAINS``)."""


def register(name: str, world, defaults: dict | None = None, tags: tuple[str, ...] = ()):
    """Add a task: ``world(config, **world_kwargs) -> World`` and its TaskConfig defaults."""
    if name in SUITE:
        raise ValueError(f"task {name!r} is registered twice")
    SUITE[name] = TaskEntry(name, world, dict(defaults or {}), tuple(tags))


def _training_sea(name: str, random_routes: bool):
    def build(config, **kw):
        world = chart_world("env_train", config, **{"random_routes": random_routes, **kw})
        world.name = name
        return world

    return build


def _chart(name: str):
    return lambda config, **kw: chart_world(name, config, **kw)


def _scenario(name: str):
    def build(config, **kw):
        if kw:
            raise ValueError(
                f"task {name!r} is a scenario file: its routes are the file's; "
                f"{sorted(kw)} apply to chart tasks only"
            )
        return scenario_world(name, config)

    return build


_UNKNOWN = {"unknown_obstacles": _UNKNOWN_DEFAULT}
register("env_train", _training_sea("env_train", True), _UNKNOWN, ("training",))
register("env_train_fixed", _training_sea("env_train_fixed", False), _UNKNOWN, ("training",))
register(
    "env_train_paper",
    _training_sea("env_train_paper", True),
    {**_UNKNOWN, "observation": "paper"},
    ("training",),
)
register(
    "env_train_traffic",
    _training_sea("env_train_traffic", True),
    {
        **_UNKNOWN,
        "traffic": TRAFFIC_DEFAULT,
        "traffic_contacts": False,
        "reward": {"colregs_scale": COLREGS_SCALE_TRAFFIC},
    },
    ("training", "colregs"),
)


def _register_data_tasks() -> None:
    from smasv_mj.chart import list_charts

    for chart in list_charts():
        if chart != "env_train":
            register(chart, _chart(chart), _UNKNOWN, ("sea_area",))
    for name in scenario_task_names():
        if name not in SUITE:
            register(name, _scenario(name), {}, ("scenario",))


_register_data_tasks()
ALL_TASKS = tuple(SUITE)
"""Every registered task name."""


def default_options(task_name: str) -> dict:
    """The TaskConfig defaults a registered task adds to ``TaskConfig()`` (a copy)."""
    if task_name not in SUITE:
        raise ValueError(f"unknown task {task_name!r}; known tasks: {', '.join(ALL_TASKS)}")
    return {k: dict(v) if isinstance(v, dict) else v for k, v in SUITE[task_name].defaults.items()}


def load(
    task_name: str,
    seed: int | None = None,
    environment_kwargs: dict | None = None,
    target_policy=None,
    **task_kwargs,
) -> control.Environment:
    """A dm_control ``Environment`` for a task name or a scenario file path.

    Args:
        task_name: one of ``ALL_TASKS``, or a path to a scenario ``.toml`` file.
        seed: seeds the task's ``RandomState`` (start/goal, unknown obstacles).
        environment_kwargs: passed to ``control.Environment`` (e.g. ``flat_observation``).
        target_policy: what steers policy-driven target ships (multi-ship scenarios): a
            callable observation -> action, or a ``load_policy`` source; default
            ``"pretrained"``.
        **task_kwargs: fields of :class:`TaskConfig` (``observation="paper"``,
            ``unknown_obstacles=(0, 5)``, ``control_timestep_s=...``, ...) and, for chart
            tasks, ``random_routes`` / ``route_length_m``.
    """
    is_path = task_name.endswith(".toml") or Path(task_name).exists()
    if not is_path and task_name not in SUITE:
        raise ValueError(f"unknown task {task_name!r}; known tasks: {', '.join(ALL_TASKS)}")
    world_kwargs = {
        k: task_kwargs.pop(k) for k in ("random_routes", "route_length_m") if k in task_kwargs
    }
    fields = {f.name for f in dataclasses.fields(TaskConfig)}
    bad = sorted(set(task_kwargs) - fields)
    if bad:
        raise ValueError(f"unknown task option(s) {bad}; TaskConfig fields: {sorted(fields)}")
    entry = SUITE.get(task_name)
    defaults = entry.defaults if entry is not None else {}
    merged = {**defaults, **task_kwargs}
    if isinstance(defaults.get("reward"), dict) and isinstance(task_kwargs.get("reward"), dict):
        merged["reward"] = {**defaults["reward"], **task_kwargs["reward"]}
    if "reward" in merged and isinstance(merged["reward"], dict):
        merged["reward"] = RewardWeights(**merged["reward"])
    config = TaskConfig(**merged)
    if entry is None:  # a scenario file path
        world = _scenario(task_name)(config, **world_kwargs)
    else:
        world = entry.world(config, **world_kwargs)

    physics = build_physics(world, config)
    task = Navigation(world, config, random=seed, target_policy=target_policy)
    n_sub = config.control_timestep_s / PHYSICS_TIMESTEP_S
    if abs(n_sub - round(n_sub)) > 1e-9:
        raise ValueError(
            f"control_timestep_s={config.control_timestep_s} must be a whole number of "
            f"physics steps of {PHYSICS_TIMESTEP_S} s"
        )
    environment_kwargs = dict(environment_kwargs or {})
    # The episode's own time limit (route-dependent) ends it as a truncation in the task;
    # the Environment's limit is only a backstop.
    environment_kwargs.setdefault("time_limit", float("inf"))
    return control.Environment(
        physics,
        task,
        control_timestep=config.control_timestep_s,
        **environment_kwargs,
    )
