"""Every algorithm learns a task small enough to learn in seconds (after Stable-Baselines3's
``tests/test_identity.py``): the observation is a number s drawn uniformly from [-1, 1], the
action should repeat it, the reward is -(a - s)², and every episode is one step long. An
untrained policy misses by about 0.55 on average; a broken update (wrong sign, no step, a
target that ignores the reward) leaves it there, so these fail when learning does."""

from __future__ import annotations

import numpy as np
import pytest
import torch

from smasv_mj.agents import ALGOS
from smasv_mj.agents.common import config_from_dict

torch.set_num_threads(1)
CPU = torch.device("cpu")
MISS_AFTER = 0.2  # mean |μ(s) - s| a trained policy must beat (untrained: about 0.55)

REPLAY = {"learning_starts": 100, "batch_size": 64, "buffer_size": 5000, "q_lr": 3e-3}
ROLLOUT = {"n_steps": 256, "minibatches": 4, "epochs": 10, "lr": 3e-3}
SETTINGS = {  # (config, environment steps)
    "sac": ({**REPLAY, "policy_lr": 3e-3, "alpha_lr": 3e-3}, 600),
    "ddpg": ({**REPLAY, "policy_lr": 3e-3}, 600),
    "ppo": (ROLLOUT, 4000),
    "ppo-improved": (ROLLOUT, 4000),
    "ac": ({"policy_lr": 1e-2, "v_lr": 1e-2}, 1500),
}


def mean_miss(agent) -> float:
    """Mean |deterministic action - observation| over fixed observations."""
    s = np.random.default_rng(99).uniform(-1.0, 1.0, (200, 1)).astype(np.float32)
    return float(np.mean([abs(agent.act(x)[0] - x[0]) for x in s]))


def train_identity(algo: str, seed: int = 0):
    cls, config_cls = ALGOS[algo]
    values, steps = SETTINGS[algo]
    tiny = {"actor_hidden": (32,), "critic_hidden": (32, 32) if algo in ("sac", "ddpg") else (32,)}
    agent = cls(1, 1, config_from_dict(config_cls, {**tiny, **values}, algo), CPU, seed)
    agent.total_steps = steps  # the training loop's job: PPO anneals against it
    rng = np.random.default_rng(seed)
    obs = rng.uniform(-1.0, 1.0, 1).astype(np.float32)
    for _ in range(steps):
        action = agent.explore(obs)
        reward = -float((np.clip(action[0], -1.0, 1.0) - obs[0]) ** 2)
        next_obs = rng.uniform(-1.0, 1.0, 1).astype(np.float32)
        agent.observe(obs, action, reward, next_obs, True, False)
        obs = next_obs
    return agent


def test_every_registered_algorithm_has_learning_settings():
    assert set(SETTINGS) == set(ALGOS), "give a new algorithm its row in SETTINGS"


@pytest.mark.parametrize("algo", list(ALGOS))
def test_every_algorithm_learns_to_repeat_its_observation(algo):
    agent = train_identity(algo)
    assert agent.updates > 0
    miss = mean_miss(agent)
    assert miss < MISS_AFTER, f"{algo} did not learn: mean miss {miss:.3f} (untrained ~0.55)"


def test_the_untrained_policies_miss_by_far_more_than_the_threshold():
    # What the learning test measures against: without training the miss is large.
    for algo in ALGOS:
        cls, config_cls = ALGOS[algo]
        tiny = {"actor_hidden": (32,), "critic_hidden": (32,)}
        agent = cls(1, 1, config_from_dict(config_cls, tiny, algo), CPU, 0)
        assert mean_miss(agent) > 2 * MISS_AFTER, algo
