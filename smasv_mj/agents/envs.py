"""Environments for training: our tasks through the lead's gymnasium adapter, or a registered
gymnasium id as ``gym:<id>`` (``gym:Pendulum-v1`` is what the tests use). Task names read from
files never import code (:func:`check_task_name`)."""

from __future__ import annotations

import gymnasium as gym
import numpy as np

from smasv_mj.agents.common import ConfigError

_EXPLICIT_GYM_IDS: set[str] = set()
"""gymnasium ids given on a command line (``train --gym-id``): only these may name a module to
import (``module:Env-v0``)."""


def allow_gym_id(gym_id: str) -> str:
    """Let ``gym:<gym_id>`` be built even when it names a module to import (``module:Env``):
    for an id the user typed on a command line, never one read from a file. Returns the task
    name ``gym:<gym_id>``."""
    if not isinstance(gym_id, str) or not gym_id.strip():
        raise ConfigError(f"--gym-id must be a gymnasium id, got {gym_id!r}")
    gym_id = gym_id.removeprefix("gym:")
    _EXPLICIT_GYM_IDS.add(gym_id)
    return f"gym:{gym_id}"


def check_task_name(task, where: str = "task") -> str:
    """``task`` if it is a task a file may name: a registered smasv_mj task (``ALL_TASKS``: the
    training seas, the chart areas, the shipped scenarios), a scenario file path (``*.toml``),
    or ``gym:<id>`` for an id already in gymnasium's registry. Never an import path
    (``gym:<module>:<Env>`` would make gymnasium import ``<module>``) unless the id was given
    on the command line (:func:`allow_gym_id`). ConfigError naming ``where`` otherwise."""
    if not isinstance(task, str) or not task.strip():
        raise ConfigError(f"{where}: task must be a non-empty string, got {task!r}")
    if task.startswith("gym:"):
        gid = task[4:]
        if gid in _EXPLICIT_GYM_IDS:
            return task
        if ":" in gid:
            raise ConfigError(
                f"{where}: task {task!r} names a module to import ({gid.split(':')[0]!r}); "
                "files may name registered tasks and gymnasium ids only (give an import path "
                "on the command line with --gym-id)"
            )
        if gid.startswith("smasv_mj/"):
            import smasv_mj.tasks.gym  # noqa: F401 - registers the smasv_mj ids
        if gid not in gym.registry:
            raise ConfigError(
                f"{where}: task {task!r}: no gymnasium id {gid!r} is registered (a file may "
                "name registered ids only; see gymnasium.pprint_registry())"
            )
        return task
    if task.endswith(".toml"):
        return task  # a scenario file: smasv_mj.load reads and checks it
    from smasv_mj.tasks import ALL_TASKS

    if task not in ALL_TASKS:
        raise ConfigError(
            f"{where}: unknown task {task!r}; allowed: {', '.join(ALL_TASKS)}, a scenario file "
            "(*.toml) or gym:<registered id>"
        )
    return task


def make_env(task: str, seed: int, **task_options) -> gym.Env:
    """A gymnasium env with a flat float32 Box observation and a Box action space.

    ``task`` is a task name of ``smasv_mj.ALL_TASKS`` (built by ``smasv_mj.tasks.gym.make``),
    a scenario file path, or ``gym:<gymnasium id>`` of a registered id (an import path
    ``gym:<module>:<Env>`` only after :func:`allow_gym_id`; see :func:`check_task_name`).
    ``seed`` seeds the action space; episodes are seeded by the
    caller's ``reset(seed=...)``. Agents act in [-1, 1]: a gymnasium env whose action box is
    another range is wrapped with ``RescaleAction`` so that −1/1 map to its bounds.
    ``task_options`` are TaskConfig fields for ``smasv_mj.load`` (our tasks only).
    """
    check_task_name(task)
    if task.startswith("gym:"):
        if task_options:
            raise ValueError(f"{task}: task options {sorted(task_options)} are for smasv_mj tasks")
        env = gym.make(task[4:])
    else:
        try:
            from smasv_mj.tasks import gym as task_gym
        except ImportError as exc:
            raise RuntimeError(
                f"task {task!r} needs smasv_mj.tasks.gym (the dm_control task suite), which "
                f"could not be imported ({exc}); use gym:<id> for a gymnasium environment"
            ) from exc
        env = task_gym.make(task, seed=seed, **task_options)
    if not isinstance(env.observation_space, gym.spaces.Box) or (
        len(env.observation_space.shape) != 1
    ):
        raise TypeError(f"{task}: agents need a flat Box observation, got {env.observation_space}")
    if not isinstance(env.action_space, gym.spaces.Box):
        raise TypeError(f"{task}: agents need a Box action space, got {env.action_space}")
    low, high = env.action_space.low, env.action_space.high
    if not (np.allclose(low, -1.0) and np.allclose(high, 1.0)):
        shape = env.action_space.shape
        env = gym.wrappers.RescaleAction(
            env, np.full(shape, -1.0, np.float32), np.full(shape, 1.0, np.float32)
        )
    if env.observation_space.dtype != np.float32:
        env = gym.wrappers.TransformObservation(
            env,
            lambda o: np.asarray(o, np.float32),
            gym.spaces.Box(
                env.observation_space.low.astype(np.float32),
                env.observation_space.high.astype(np.float32),
                dtype=np.float32,
            ),
        )
    env.action_space.seed(seed)
    return env


def observation_keys(env: gym.Env) -> list[str] | None:
    """The dm_env observation key order the adapter flattens in, if it says
    (``env.unwrapped.observation_keys``); stored in checkpoints for ``load_policy``."""
    keys = getattr(env.unwrapped, "observation_keys", None)
    return list(keys) if keys is not None else None
