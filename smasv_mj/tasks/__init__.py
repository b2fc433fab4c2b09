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


def _chart_task_names() -> list[str]:
    from smasv_mj.chart import list_charts

    return [name for name in list_charts()]


def _all_tasks() -> tuple[str, ...]:
    charts = _chart_task_names()
    names = ["env_train", "env_train_fixed", "env_train_paper", "env_train_traffic"]
    names += [c for c in charts if c != "env_train"]
    return tuple(names + [s for s in scenario_task_names() if s not in names])


ALL_TASKS = _all_tasks()
"""Every registered task name."""

# Per-task defaults; the user's keyword arguments override them.
_UNKNOWN_DEFAULT = (1, 3)
TRAFFIC_DEFAULT = (0, 3)
"""Target ships per ``env_train_traffic`` episode."""
COLREGS_SCALE_TRAFFIC = 10.0
"""R_c weight factor of ``env_train_traffic``: at the paper's lambda_c (1.5 per nm) a 30 deg
starboard alteration earns ~3 per step at 2 nm while it costs ~16 per step of progress
(R_g, 10 per metre): the Rules would not pay. Ten times makes a compliant alteration worth
about what it costs."""


def _default_config(task_name: str) -> dict:
    if task_name == "env_train_paper":
        return {"unknown_obstacles": _UNKNOWN_DEFAULT, "observation": "paper"}
    if task_name == "env_train_traffic":
        return {
            "unknown_obstacles": _UNKNOWN_DEFAULT,
            "traffic": TRAFFIC_DEFAULT,
            "traffic_contacts": False,
            "reward": {"colregs_scale": COLREGS_SCALE_TRAFFIC},
        }
    if task_name.startswith("env_train"):
        return {"unknown_obstacles": _UNKNOWN_DEFAULT}
    if task_name in _chart_task_names():
        return {"unknown_obstacles": _UNKNOWN_DEFAULT}
    return {}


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
    if not is_path and task_name not in ALL_TASKS:
        raise ValueError(f"unknown task {task_name!r}; known tasks: {', '.join(ALL_TASKS)}")
    world_kwargs = {
        k: task_kwargs.pop(k) for k in ("random_routes", "route_length_m") if k in task_kwargs
    }
    fields = {f.name for f in dataclasses.fields(TaskConfig)}
    bad = sorted(set(task_kwargs) - fields)
    if bad:
        raise ValueError(f"unknown task option(s) {bad}; TaskConfig fields: {sorted(fields)}")
    defaults = _default_config(task_name)
    merged = {**defaults, **task_kwargs}
    if isinstance(defaults.get("reward"), dict) and isinstance(task_kwargs.get("reward"), dict):
        merged["reward"] = {**defaults["reward"], **task_kwargs["reward"]}
    if "reward" in merged and isinstance(merged["reward"], dict):
        merged["reward"] = RewardWeights(**merged["reward"])
    config = TaskConfig(**merged)

    if is_path or task_name in scenario_task_names():
        world = scenario_world(task_name, config)
    elif task_name in ("env_train", "env_train_paper", "env_train_traffic"):
        world = chart_world("env_train", config, random_routes=True, **world_kwargs)
        world.name = task_name
    elif task_name == "env_train_fixed":
        world = chart_world("env_train", config, random_routes=False, **world_kwargs)
        world.name = "env_train_fixed"
    else:
        world = chart_world(task_name, config, **world_kwargs)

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
