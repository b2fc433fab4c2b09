"""CrossQ (SACConfig.crossq): the batch-renormalisation layer, the joined critic pass that gives
the target without target networks, checkpoints, and learning a small task."""

from __future__ import annotations

import numpy as np
import pytest
import torch

from smasv_mj.agents.common import ConfigError
from smasv_mj.agents.networks import StackedBatchRenorm, StackedCritic
from smasv_mj.agents.sac import SAC
from tests.test_agents import ACT, CPU, OBS, drive, fixed_batch, tiny_config
from tests.test_learning import mean_miss

torch.set_num_threads(1)


def _x(n=2, batch=512, f=6, seed=0, loc=3.0, scale=2.0):
    g = torch.Generator().manual_seed(seed)
    return loc + scale * torch.randn(n, batch, f, generator=g)


def test_renorm_normalises_each_critic_by_its_batch_and_tracks_running_statistics():
    norm = StackedBatchRenorm(2, 6, momentum=0.25, warmup=10)
    x = _x()
    x[1] = 10.0 * x[1] - 7.0  # the second critic's features live on another scale
    y = norm(x)
    torch.testing.assert_close(y.mean(1), torch.zeros(2, 6), atol=1e-5, rtol=0)
    torch.testing.assert_close(y.std(1, unbiased=False), torch.ones(2, 6), atol=1e-3, rtol=0)
    # One batch moved the running statistics a quarter of the way from (0, 1).
    torch.testing.assert_close(norm.running_mean, 0.25 * x.mean(1, keepdim=True))
    var = x.var(1, unbiased=False, keepdim=True)
    torch.testing.assert_close(norm.running_var, 0.75 + 0.25 * var)
    assert int(norm.steps) == 1
    # Evaluation mode reads the running statistics and leaves them alone.
    norm.eval()
    before = norm.running_mean.clone()
    z = norm(x)
    expected = (x - norm.running_mean) / (norm.running_var + norm.eps).sqrt()
    torch.testing.assert_close(z, expected)
    assert torch.equal(norm.running_mean, before) and int(norm.steps) == 1


def test_renorm_corrects_towards_the_running_statistics_after_warmup_and_clips():
    x = _x(loc=0.0, scale=1.0)
    norm = StackedBatchRenorm(2, 6, momentum=1e-9, warmup=1)
    norm(x)  # the warm-up batch: plain batch normalisation
    with torch.no_grad():
        norm.running_mean.fill_(-1.0)  # the batch mean sits 1 running std above
        norm.running_var.fill_(4.0 - norm.eps)  # running std 2: r = σ_B / 2 ≈ 0.5
    y = norm(x)
    mean = x.mean(1, keepdim=True)
    std = (x.var(1, unbiased=False, keepdim=True) + norm.eps).sqrt()
    r, d = std / 2.0, (mean + 1.0) / 2.0
    torch.testing.assert_close(y, (x - mean) / std * r + d, atol=1e-5, rtol=1e-4)
    # r and d carry no gradient: the gradient of a weighted sum of y is that of the same
    # expression with r and d frozen at their values, not the one with them live.
    c = torch.randn(x.shape, generator=torch.Generator().manual_seed(1))

    def grad_of(fn):
        xg = x.clone().requires_grad_(True)
        (fn(xg) * c).sum().backward()
        return xg.grad

    def reference(xg, frozen=True):
        m = xg.mean(1, keepdim=True)
        s = ((xg - m).square().mean(1, keepdim=True) + norm.eps).sqrt()
        rr, dd = s / 2.0, (m + 1.0) / 2.0
        if frozen:
            rr, dd = rr.detach(), dd.detach()
        return (xg - m) / s * rr + dd

    with torch.no_grad():  # the same running statistics as above
        norm.running_mean.fill_(-1.0)
        norm.running_var.fill_(4.0 - norm.eps)
    got = grad_of(norm)
    torch.testing.assert_close(got, grad_of(reference), atol=1e-4, rtol=1e-3)
    assert not torch.allclose(got, grad_of(lambda xg: reference(xg, frozen=False)), atol=1e-3)
    # Far-off running statistics: r and d are clipped to r_max and d_max.
    with torch.no_grad():
        norm.running_mean.fill_(-100.0)
        norm.running_var.fill_(1e-6)
    y = norm(x)
    torch.testing.assert_close(y, (x - mean) / std * norm.r_max + norm.d_max, atol=1e-4, rtol=1e-4)


def test_crossq_critic_has_no_target_and_its_target_comes_from_the_joined_pass():
    agent = SAC(OBS, ACT, tiny_config("sac", crossq=True, crossq_warmup=0), CPU, seed=0)
    assert agent.critic_target is None
    assert "critic_target" not in agent.state_dict()
    plain = SAC(OBS, ACT, tiny_config("sac"), CPU, seed=0)
    assert "critic_target" in plain.state_dict() and plain.critic.norms is None
    batch = fixed_batch()
    obs, act, rew, nxt, discount = batch
    # The expected loss, from a copy of the agent's modules and random generator.
    critic = StackedCritic(OBS, ACT, (32, 32), n=2, batch_renorm=True, renorm={"warmup": 0})
    critic.load_state_dict(agent.critic.state_dict())
    gen = torch.Generator().set_state(agent.gen.get_state())
    with torch.no_grad():
        alpha = agent.log_alpha.exp()
        na, nlp = agent.actor.sample(nxt, gen)
        q, qn = critic(torch.cat([obs, nxt]), torch.cat([act, na])).split(len(obs), dim=1)
        target = rew + discount * (qn.min(0).values - alpha * nlp)
        expected = 0.5 * (q - target).pow(2).mean(1)
    first_norm = critic.norms[0]
    out = agent.update(*batch)
    torch.testing.assert_close(torch.stack([out["losses/qf1"], out["losses/qf2"]]), expected)
    # The normalisers saw (s, a) and (s', a') together, once (the actor read them in eval mode).
    torch.testing.assert_close(agent.critic.norms[0].running_mean, first_norm.running_mean)
    assert int(agent.critic.norms[0].steps) == 1
    assert agent.critic.training


@pytest.mark.parametrize("warmup", [0, 10_000])
def test_crossq_save_load_continues_identically(warmup, tmp_path):
    cfg = tiny_config("sac", crossq=True, crossq_warmup=warmup, policy_frequency=3)
    a = SAC(OBS, ACT, cfg, CPU, seed=3)
    drive(a, 60)
    torch.save(a.state_dict(), tmp_path / "s.pt")
    b = SAC(OBS, ACT, cfg, CPU, seed=99)
    b.load_state_dict(torch.load(tmp_path / "s.pt", weights_only=True))
    for k, v in a.critic.state_dict().items():  # running statistics and step counts included
        assert torch.equal(v, b.critic.state_dict()[k]), k
    torch.manual_seed(11)
    xa = drive(a, 40, seed=1)
    torch.manual_seed(11)
    xb = drive(b, 40, seed=1)
    np.testing.assert_array_equal(xa, xb)


def test_crossq_learns_to_repeat_its_observation():
    """The identity task of tests/test_learning.py (untrained miss ~0.55, threshold 0.2)."""
    values = {"learning_starts": 100, "batch_size": 64, "buffer_size": 5000, "q_lr": 3e-3,
              "policy_lr": 3e-3, "alpha_lr": 3e-3, "crossq": True, "crossq_warmup": 200,
              "adam_beta1": 0.5, "actor_hidden": (32,), "critic_hidden": (32, 32)}  # fmt: skip
    from smasv_mj.agents.common import config_from_dict
    from smasv_mj.agents.sac import SACConfig

    agent = SAC(1, 1, config_from_dict(SACConfig, values, "sac"), CPU, 0)
    rng = np.random.default_rng(0)
    obs = rng.uniform(-1.0, 1.0, 1).astype(np.float32)
    for _ in range(600):
        action = agent.explore(obs)
        reward = -float((np.clip(action[0], -1.0, 1.0) - obs[0]) ** 2)
        nxt = rng.uniform(-1.0, 1.0, 1).astype(np.float32)
        agent.observe(obs, action, reward, nxt, True, False)
        obs = nxt
    assert agent.updates > 0 and int(agent.critic.norms[0].steps) > 200  # renorm reached
    assert mean_miss(agent) < 0.2


@pytest.mark.parametrize(
    "values, match",
    [
        ({"crossq_warmup": -1}, "crossq_warmup"),
        ({"crossq_momentum": 0.0}, "crossq_momentum"),
        ({"adam_beta1": 1.0}, "adam_beta1"),
    ],
)
def test_bad_crossq_settings_raise_a_clear_error(values, match):
    with pytest.raises(ConfigError, match=match):
        tiny_config("sac", crossq=True, **values)


def test_adam_beta1_reaches_the_optimisers():
    agent = SAC(OBS, ACT, tiny_config("sac", adam_beta1=0.5), CPU, seed=0)
    for opt in (agent.q_opt, agent.actor_opt, agent.alpha_opt):
        assert opt.param_groups[0]["betas"] == (0.5, 0.999)
