"""Warm start across observation layouts: the new actor acts as the old one did."""

from __future__ import annotations

import numpy as np
import pytest

import smasv_mj
from smasv_mj.agents import load_policy
from smasv_mj.agents.common import ConfigError
from smasv_mj.agents.envs import make_env
from smasv_mj.agents.sac import SAC, SACConfig
from smasv_mj.agents.warm_start import warm_start_actor


def _agent(env):
    return SAC(env.observation_space.shape[0], 1, SACConfig(actor_ema=0.01), "cpu", seed=0)


def test_the_warm_started_actor_acts_as_the_static_policy_and_learns_the_new_inputs():
    env = make_env("env_train_traffic", seed=0)
    agent = _agent(env)
    mapped = warm_start_actor(agent, "pretrained-static", env)
    assert mapped["zero"] == ["traffic"] and "lidar" in mapped["copied"]
    static = load_policy("pretrained-static")
    dm = smasv_mj.load("env_train_traffic", seed=3, traffic=(2, 2))
    ts = dm.reset()
    for _ in range(30):
        flat = np.concatenate([np.asarray(v, np.float32).ravel() for v in ts.observation.values()])
        assert agent.act(flat) == pytest.approx(static(ts.observation), abs=1e-6)
        ts = dm.step(static(ts.observation))
    # the averaged twin starts at the same weights (it is what the policy file ships)
    for a, b in zip(agent.actor.parameters(), agent.actor_avg.parameters(), strict=True):
        assert np.array_equal(a.detach().numpy(), b.detach().numpy())


def test_a_policy_that_reads_keys_the_task_lacks_is_refused():
    env = make_env("env_train_paper", seed=0)  # no proximity, velocity, rudder channels
    with pytest.raises(ConfigError, match="lacks key"):
        warm_start_actor(_agent(env), "pretrained-static", env)


def test_the_behaviour_cloning_term_holds_the_actor_near_its_start():
    import torch

    torch.manual_seed(0)
    obs_dim = 6
    moved = {}
    for w in (0.0, 1.0):
        agent = SAC(obs_dim, 1, SACConfig(bc_weight=w, batch_size=32, learning_starts=0), "cpu", 0)
        start = [p.detach().clone() for p in agent.actor.parameters()]
        gen = torch.Generator().manual_seed(1)
        obs = torch.randn(32, obs_dim, generator=gen)
        act = torch.rand(32, 1, generator=gen) * 2 - 1
        rew = act[:, 0] * 5.0  # the critic learns that +1 pays: the actor is pulled there
        for _ in range(150):
            losses = agent.update(obs, act, rew, obs, torch.full((32,), 0.99))  # γ, no end
        assert ("losses/bc" in losses) and (float(losses["losses/bc"]) > 0) == (w > 0)
        moved[w] = sum(
            float((p.detach() - q).pow(2).sum())
            for p, q in zip(agent.actor.parameters(), start, strict=True)
        )
    assert moved[1.0] < moved[0.0]
