"""Environments for training: our tasks through the lead's gymnasium adapter, or any
gymnasium id as ``gym:<id>`` (``gym:Pendulum-v1`` is what the tests use)."""

from __future__ import annotations

import gymnasium as gym
import numpy as np


def make_env(task: str, seed: int, **task_options) -> gym.Env:
    """A gymnasium env with a flat float32 Box observation and a Box action space.

    ``task`` is a task name of ``smasv_mj.ALL_TASKS`` (built by ``smasv_mj.tasks.gym.make``)
    or ``gym:<gymnasium id>``. ``seed`` seeds the action space; episodes are seeded by the
    caller's ``reset(seed=...)``. Agents act in [-1, 1]: a gymnasium env whose action box is
    another range is wrapped with ``RescaleAction`` so that −1/1 map to its bounds.
    ``task_options`` are TaskConfig fields for ``smasv_mj.load`` (our tasks only).
    """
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
