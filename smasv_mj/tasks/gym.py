"""gymnasium adapter: ``gymnasium.make("smasv_mj/EnvTrain-v0")`` and one id per task.

Observations are the task's OrderedDict flattened in its (documented, fixed) key order into
one float32 vector; the action is a Box in [-1, 1]. ``terminated`` is a real end (collision,
grounding, leaving the chart, goal reached: dm_env discount 0); ``truncated`` is the time limit
(discount 1), so learners bootstrap the final observation exactly when they should.
``info`` carries ``reward_terms`` every step and ``outcome``, ``success``, ``collision`` at the
end of an episode.

The observation Box is finite wherever a channel is bounded by construction
(:data:`CHANNEL_BOUNDS`; a channel not listed there, or a velocity, stays (-inf, inf)). Where a
task's time limit is the same every episode (a fixed route, or a scenario file's
``time_limit``), ``env.max_episode_steps`` is its number of control steps and the registered
ids carry it (``gymnasium.make(id).spec.max_episode_steps``); with random routes it is None.

The ids are registered by :mod:`smasv_mj.envs` (importing this module does it too); a fresh
process resolves them with ``gymnasium.make("smasv_mj.envs:smasv_mj/EnvTrain-v0")``.
"""

from __future__ import annotations

import math

import gymnasium
import numpy as np
from gymnasium import spaces

from smasv_mj.envs import ENV_ID_PREFIX, env_id, register_envs
from smasv_mj.tasks.navigation import TARGET_DISTANCE_CAP
from smasv_mj.tasks.world import OWN_SHIP

__all__ = [
    "CHANNEL_BOUNDS",
    "ENV_ID_PREFIX",
    "SmasvEnv",
    "env_id",
    "flatten",
    "make",
    "make_registered",
    "observation_bounds",
    "register_all",
]


def flatten(observation) -> np.ndarray:
    """A task observation (OrderedDict of arrays) as one float32 vector, in key order."""
    return np.concatenate([np.asarray(v, dtype=np.float32).ravel() for v in observation.values()])


def _lidar_bounds(task, physics):
    # ranges in [0, cutoff] (no hit reads the cutoff), divided by the radar radius
    return 0.0, physics.lidar_range_m(OWN_SHIP) / task.config.reward.radar_radius_m


def _traffic_bounds(task, physics):
    # per observed ship (Navigation.traffic_observation): present, range / radar radius,
    # sin/cos bearing, sin/cos heading difference, relative velocity (clipped), DCPA, TCPA
    from smasv_mj.tasks.navigation import TRAFFIC_SLOTS_OBSERVED

    low = [0.0, 0.0, -1.0, -1.0, -1.0, -1.0, -4.0, -4.0, 0.0, -1.0]
    high = [1.0, 1.0, 1.0, 1.0, 1.0, 1.0, 4.0, 4.0, 1.0, 1.0]
    return low * TRAFFIC_SLOTS_OBSERVED, high * TRAFFIC_SLOTS_OBSERVED


CHANNEL_BOUNDS = {
    "relative": {
        # distance / position scale saturated at the cap, sin and cos of the bearing error
        "target": lambda task, physics: ([0.0, -1.0, -1.0], [TARGET_DISTANCE_CAP, 1.0, 1.0]),
        "lidar": _lidar_bounds,
        "proximity": lambda task, physics: (0.0, 1.0),  # exp(-gap / L), gap >= 0
        # the rudder follows a command clipped to +-1 x the maximum command
        "rudder": lambda task, physics: (-1.0, 1.0),
        # "velocity" (u, v over the service speed, r L / speed) has no a priori bound
        "traffic": _traffic_bounds,
    },
    "paper": {
        # positions are chart coordinates over a scale: no a priori bound
        "lidar": _lidar_bounds,
    },
}
"""Observation variant -> channel -> ``(task, physics) -> (low, high)`` (scalars or one value
per element). A dm_env spec that declares bounds (``BoundedArraySpec``) wins over this table."""


def observation_bounds(dm_env) -> tuple[np.ndarray, np.ndarray]:
    """Per-element (low, high) of a task's flattened observation, float32; -inf/inf where a
    channel is not bounded by construction."""
    task, physics = dm_env.task, dm_env.physics
    table = CHANNEL_BOUNDS.get(task.config.observation, {})
    lows, highs = [], []
    for key, spec in dm_env.observation_spec().items():
        n = int(np.prod(spec.shape))
        if hasattr(spec, "minimum") and hasattr(spec, "maximum"):
            lo, hi = spec.minimum, spec.maximum
        elif key in table:
            lo, hi = table[key](task, physics)
        else:
            lo, hi = -np.inf, np.inf
        lows.append(np.broadcast_to(np.asarray(lo, np.float64), spec.shape).ravel())
        highs.append(np.broadcast_to(np.asarray(hi, np.float64), spec.shape).ravel())
        assert lows[-1].size == n
    return (
        np.concatenate(lows).astype(np.float32),
        np.concatenate(highs).astype(np.float32),
    )


def fixed_episode_steps(dm_env) -> int | None:
    """Control steps until the time limit when it is the same every episode, else None.

    The time limit is a scenario file's ``time_limit`` or, for a fixed route,
    ``max(time_limit_min_s, time_limit_factor x route length / speed)`` (as the task sets it
    at each reset); the count replays the physics clock (the task truncates once
    ``physics.time() >= limit`` after a control step)."""
    task, physics = dm_env.task, dm_env.physics
    world, cfg = task.world, task.config
    scenario = world.scenario
    if scenario is not None and scenario.time_limit_s is not None:
        limit = float(scenario.time_limit_s)
    elif world.random_routes:
        return None
    else:
        own = world.own
        length = float(np.sum(np.linalg.norm(np.diff(own.waypoints, axis=0), axis=1)))
        limit = max(cfg.time_limit_min_s, cfg.time_limit_factor * length / max(own.speed, 0.5))
    dt = float(physics.model.opt.timestep)
    n_sub = round(dm_env.control_timestep() / dt)
    if not (math.isfinite(limit) and limit / (n_sub * dt) < 1e7):
        return None
    t, steps = 0.0, 0
    while t < limit:
        for _ in range(n_sub):
            t += dt
        steps += 1
    return steps


class SmasvEnv(gymnasium.Env):
    """A smasv-mj dm_control environment behind the gymnasium API."""

    metadata = {"render_modes": ["rgb_array"], "render_fps": 10}

    def __init__(self, task_name: str = "env_train", render_mode=None, seed=None, **task_kwargs):
        from smasv_mj.tasks import load

        self.task_name = task_name
        self._seed = seed
        self._task_kwargs = task_kwargs
        self._env = load(task_name, seed=seed, **task_kwargs)
        self.render_mode = render_mode
        spec = self._env.observation_spec()
        self.observation_keys = tuple(spec.keys())
        self.observation_sizes = tuple(int(np.prod(v.shape)) for v in spec.values())
        """Numbers per observation key, in the flattened order."""
        low, high = observation_bounds(self._env)
        self.observation_space = spaces.Box(low, high, dtype=np.float32)
        self.action_space = spaces.Box(
            -1.0, 1.0, shape=self._env.action_spec().shape, dtype=np.float32
        )
        self.max_episode_steps = fixed_episode_steps(self._env)
        """Control steps per episode when the time limit is fixed, else None."""

    @property
    def episode_conditions(self) -> str:
        """What an episode of this task holds, in words (routes, traffic, unknown obstacles,
        observation): model cards and reports quote it."""
        task = self._env.task
        cfg, world = task.config, task.world
        route = "a random start, goal and A* route" if world.random_routes else "the fixed route"
        lo, hi = cfg.unknown_obstacles
        rlo, rhi = cfg.unknown_obstacle_radius_m
        traffic = ""
        if world.traffic_slots:
            tlo, thi = cfg.traffic
            traffic = f"{tlo}-{thi} target ships on encounters drawn from Rules 13-17, "
        return (
            f"{route} each episode, {traffic}{lo}-{hi} unknown cylinders ({rlo:.0f}-{rhi:.0f} m "
            f"radius, not on the chart) within {cfg.unknown_obstacle_offset_m:.0f} m of the "
            f"route, observation `{cfg.observation}`"
        )

    @property
    def dm_env(self):
        """The wrapped dm_control ``control.Environment``."""
        return self._env

    def reset(self, *, seed=None, options=None):
        super().reset(seed=seed)
        if seed is not None:
            # dm_control tasks draw everything random from their RandomState.
            self._env.task._random = np.random.RandomState(seed)
        ts = self._env.reset()
        return flatten(ts.observation), {}

    def step(self, action):
        ts = self._env.step(np.asarray(action, dtype=np.float64))
        task = self._env.task
        info = {"reward_terms": task.reward_terms}
        terminated = truncated = False
        if ts.last():
            terminated = ts.discount == 0.0
            truncated = not terminated
            info["outcome"] = task.outcome if terminated else "time_limit"
            info["success"] = task.outcome == "arrived"
            info["collision"] = task.outcome in ("collision", "grounding", "left_chart")
        return flatten(ts.observation), float(ts.reward), terminated, truncated, info

    def render(self):
        return self._env.physics.render(height=480, width=640, camera_id="top")


def make(task_name: str = "env_train", seed: int | None = None, **task_kwargs) -> SmasvEnv:
    """A gymnasium environment for a task name (or a scenario file path)."""
    return SmasvEnv(task_name, seed=seed, **task_kwargs)


def make_registered(task_name: str = "env_train", **kwargs) -> gymnasium.Env:
    """What a registered id builds: :class:`SmasvEnv`, inside ``TimeLimit`` when the task's time
    limit is fixed (both end the episode at the same step; the wrapper makes
    ``env.spec.max_episode_steps`` say so)."""
    env = SmasvEnv(task_name, **kwargs)
    if env.max_episode_steps is not None:
        return gymnasium.wrappers.TimeLimit(env, env.max_episode_steps)
    return env


make_registered.metadata = SmasvEnv.metadata


def register_all() -> list[str]:
    """Register one gymnasium id per task in ``smasv_mj.ALL_TASKS`` (idempotent)."""
    return register_envs()


register_all()
