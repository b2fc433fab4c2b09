"""gymnasium ids in a fresh process, the observation Box's bounds and max_episode_steps."""

from __future__ import annotations

import os
import subprocess
import sys
from importlib import import_module
from pathlib import Path

import numpy as np
import pytest

if sys.version_info >= (3, 11):
    import tomllib
else:  # pragma: no cover - Python 3.10
    import tomli as tomllib

gymnasium = pytest.importorskip("gymnasium")

from smasv_mj import envs  # noqa: E402

ROOT = Path(__file__).resolve().parents[1]


def _python(code: str, cwd: Path) -> subprocess.CompletedProcess:
    env = {**os.environ, "MUJOCO_GL": os.environ.get("MUJOCO_GL", "egl")}
    return subprocess.run(
        [sys.executable, "-c", code], cwd=cwd, env=env, capture_output=True, text=True, timeout=300
    )


def test_an_id_resolves_in_a_fresh_process(tmp_path):
    """What Ray workers and subprocess vector envs do: make by id, nothing imported first."""
    code = (
        "import gymnasium\n"
        "env = gymnasium.make('smasv_mj.envs:smasv_mj/EnvTrain-v0')\n"
        "obs, _ = env.reset(seed=0)\n"
        "assert env.observation_space.contains(obs)\n"
        "print(env.spec.id, obs.shape)\n"
    )
    r = _python(code, tmp_path)
    assert r.returncode == 0, r.stderr[-2000:]
    assert "smasv_mj/EnvTrain-v0 (" in r.stdout


def test_every_task_has_an_id():
    from smasv_mj import ALL_TASKS

    ids = envs.register_envs()
    assert ids == [envs.env_id(n) for n in ALL_TASKS]
    assert all(i in gymnasium.registry for i in ids)
    assert len(set(ids)) == len(ids)


def test_the_gymnasium_entry_point_is_declared_and_registers():
    """gymnasium < 1.0 calls it on import (1.x has no plugin system; the module:id form works)."""
    with open(ROOT / "pyproject.toml", "rb") as fh:
        eps = tomllib.load(fh)["project"]["entry-points"]["gymnasium.envs"]
    module, attr = eps["smasv_mj"].split(":")
    fn = getattr(import_module(module), attr)
    assert envs.env_id("env_train") in fn()


def _rollout_within_bounds(env, steps: int, seed: int) -> None:
    rng = np.random.default_rng(seed)
    obs, _ = env.reset(seed=seed)
    box = env.observation_space
    for _ in range(steps):
        assert obs.dtype == np.float32 and box.contains(obs), obs[
            (obs < box.low) | (obs > box.high)
        ]
        obs, _, terminated, truncated, _ = env.step(rng.uniform(-1, 1, size=1).astype(np.float32))
        if terminated or truncated:
            obs, _ = env.reset()


@pytest.mark.parametrize("task_name", ["env_train", "env_train_paper", "head_on_000"])
def test_observation_box_is_finite_where_the_channel_is_bounded(task_name):
    from smasv_mj.tasks import gym as smasv_gym

    env = smasv_gym.make(task_name, seed=1)
    low, high = env.observation_space.low, env.observation_space.high
    sizes = {k: int(np.prod(s.shape)) for k, s in env.dm_env.observation_spec().items()}
    offsets = np.cumsum([0, *sizes.values()])
    table = smasv_gym.CHANNEL_BOUNDS[env.dm_env.task.config.observation]
    for (key, n), start in zip(sizes.items(), offsets[:-1], strict=True):
        lo, hi = low[start : start + n], high[start : start + n]
        if key in table:
            assert np.all(np.isfinite(lo)) and np.all(np.isfinite(hi)), key
            assert np.all(lo < hi), key
        else:  # velocity, positions, channels not declared (e.g. traffic): honest infinities
            assert np.all(lo == -np.inf) and np.all(hi == np.inf), key
    assert set(table) <= set(sizes), "a declared channel is missing from the observation"
    _rollout_within_bounds(env, 120, seed=2)


def test_max_episode_steps_is_where_the_task_itself_truncates():
    """A fixed time limit: the registered id's TimeLimit and the task end at the same step."""
    for limit_s, steps in ((20.0, 11), (60.0, 30)):  # 20 s: the float clock reads 19.999... at 10
        env = gymnasium.make(
            envs.env_id("env_train_fixed"), time_limit_min_s=limit_s, time_limit_factor=1e-6
        )
        assert env.spec.max_episode_steps == steps
        env.reset(seed=0)
        k, terminated, truncated = 0, False, False
        while not (terminated or truncated) and k < 200:
            _, _, terminated, truncated, info = env.step(np.zeros(1, np.float32))
            k += 1
        assert (k, truncated, terminated) == (steps, True, False)
        assert info["outcome"] == "time_limit"  # the task's own ending, not only the wrapper's


def test_max_episode_steps_is_none_for_random_routes_and_set_for_a_scenario_limit():
    train = gymnasium.make(envs.env_id("env_train"))
    assert train.spec.max_episode_steps is None
    assert train.unwrapped.max_episode_steps is None
    head_on = gymnasium.make(envs.env_id("head_on_000"))
    task = head_on.unwrapped.dm_env.task
    head_on.reset(seed=0)
    dt = head_on.unwrapped.dm_env.control_timestep()
    n = head_on.spec.max_episode_steps
    assert n is not None and (n - 1) * dt < task.time_limit_s <= n * dt + 1e-6
