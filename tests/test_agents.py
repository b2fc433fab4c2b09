"""Unit tests of the agents: the SAC update, the temperature, the squashed-Gaussian log-prob,
the stacked critics, save → load, determinism, load_policy."""

from __future__ import annotations

import collections
import copy
import dataclasses

import numpy as np
import pytest
import torch

from smasv_mj.agents import ALGOS, load_policy
from smasv_mj.agents.common import ConfigError, config_from_dict
from smasv_mj.agents.networks import SquashedGaussianActor, StackedCritic
from smasv_mj.agents.off_policy import OffPolicyConfig
from smasv_mj.agents.policy import POLICY_FORMAT, Policy
from smasv_mj.agents.sac import SAC, SACConfig

torch.set_num_threads(1)
CPU = torch.device("cpu")
TINY = {"actor_hidden": (32, 32), "critic_hidden": (32, 32)}
OBS, ACT = 5, 2


def tiny_config(algo: str, **kw):
    """``algo``'s config with small networks and, for a replay memory or a rollout, small
    batches (read from the config's fields, so a new algorithm needs no entry here)."""
    _, cls = ALGOS[algo]
    names = {f.name for f in dataclasses.fields(cls)}
    extra = {}
    if issubclass(cls, OffPolicyConfig):
        extra = {"learning_starts": 10, "batch_size": 16, "buffer_size": 1000}
    elif "n_steps" in names:
        extra = {"n_steps": 32, "minibatches": 4, "epochs": 2}
    return config_from_dict(cls, {**TINY, **extra, **kw}, algo)


def fixed_batch(n=64, seed=0):
    g = torch.Generator().manual_seed(seed)
    obs = torch.randn(n, OBS, generator=g)
    act = torch.rand(n, ACT, generator=g) * 2 - 1
    rew = torch.randn(n, generator=g)
    nxt = torch.randn(n, OBS, generator=g)
    term = (torch.rand(n, generator=g) < 0.1).float()
    return obs, act, rew, nxt, 0.99 * (1 - term)  # the replay memory's discount γ·(1 − term)


def critic_loss(agent: SAC, batch) -> float:
    obs, act, rew, nxt, discount = batch
    with torch.no_grad():
        alpha = agent.log_alpha.exp()
        na, nlp = agent.actor.sample(nxt)
        target = rew + discount * (agent.critic_target(nxt, na).min(0).values - alpha * nlp)
        return float(0.5 * (agent.critic(obs, act) - target).pow(2).mean(1).sum())


def test_sac_update_lowers_the_critic_loss_on_a_fixed_batch():
    agent = SAC(OBS, ACT, tiny_config("sac", q_lr=1e-3), CPU, seed=0)
    batch = fixed_batch()

    def loss():
        torch.manual_seed(1)  # the same next-action noise in the target every time
        return critic_loss(agent, batch)

    before = loss()
    agent.update(*batch)
    one = loss()
    assert one < before
    for _ in range(150):
        agent.update(*batch)
    assert loss() < 0.5 * before, (before, loss())


@pytest.mark.parametrize("start_alpha, target, direction", [(1.0, 5.0, +1), (1.0, -20.0, -1)])
def test_alpha_moves_toward_the_target_entropy(start_alpha, target, direction):
    # A 2-D tanh-Gaussian cannot have entropy 5 (max ≈ 2·log 2): α must grow; with target −20
    # the policy's entropy is far above it: α must shrink.
    cfg = tiny_config("sac", alpha=start_alpha, target_entropy=target, alpha_lr=1e-2)
    agent = SAC(OBS, ACT, cfg, CPU, seed=0)
    batch = fixed_batch()
    for _ in range(30):
        agent.update(*batch)
    alpha = float(agent.log_alpha.detach().exp())
    assert (alpha - start_alpha) * direction > 0.1 * start_alpha, alpha


def test_default_target_entropy_is_minus_action_dimension():
    assert SAC(OBS, ACT, tiny_config("sac"), CPU, seed=0).target_entropy == -ACT


def test_squashed_gaussian_log_prob_matches_change_of_variables():
    torch.manual_seed(0)
    actor = SquashedGaussianActor(OBS, ACT, (16, 16))
    obs = torch.randn(256, OBS)
    torch.manual_seed(3)
    a, logp = actor.sample(obs)
    mean, log_std = actor(obs)
    dist = torch.distributions.TransformedDistribution(
        torch.distributions.Normal(mean, log_std.exp()),
        [torch.distributions.TanhTransform(cache_size=1)],
    )
    # Recompute u = atanh(a) from the same noise to avoid atanh's ill-conditioning near ±1.
    torch.manual_seed(3)
    u = mean + log_std.exp() * torch.randn_like(mean)
    ref = dist.base_dist.log_prob(u).sum(-1) - torch.log1p(-(torch.tanh(u) ** 2)).sum(-1)
    assert torch.allclose(logp, ref, atol=1e-3)
    assert torch.all(a.abs() <= 1.0)


def test_stacked_critic_equals_two_separate_mlps():
    torch.manual_seed(0)
    critic = StackedCritic(OBS, ACT, (8, 8), n=2)
    obs, act = torch.randn(10, OBS), torch.randn(10, ACT)
    out = critic(obs, act)
    x = torch.cat([obs, act], -1)
    for i in range(2):
        h = x
        for k, layer in enumerate(critic.layers):
            h = h @ layer.weight[i] + layer.bias[i]
            if k < len(critic.layers) - 1:
                h = torch.relu(h)
        assert torch.allclose(out[i], h.squeeze(-1), atol=1e-6)


def drive(agent, steps: int, seed: int = 0):
    """Feed a deterministic synthetic stream of transitions through explore/observe."""
    rng = np.random.default_rng(seed)
    obs = rng.standard_normal(OBS).astype(np.float32)
    actions = []
    for t in range(steps):
        a = agent.explore(obs)
        actions.append(a)
        nxt = (0.9 * obs + 0.1 * rng.standard_normal(OBS)).astype(np.float32)
        agent.observe(obs, a, float(-np.sum(a**2)), nxt, False, t % 25 == 24)
        obs = nxt
    return np.array(actions)


@pytest.mark.parametrize("algo", list(ALGOS))
def test_same_seed_gives_identical_actions_and_updates(algo):
    cls, _ = ALGOS[algo]
    a1 = cls(OBS, ACT, tiny_config(algo), CPU, seed=7)
    a2 = cls(OBS, ACT, tiny_config(algo), CPU, seed=7)
    x1, x2 = drive(a1, 80), drive(a2, 80)
    assert a1.updates > 0
    np.testing.assert_array_equal(x1, x2)
    for p1, p2 in zip(
        a1.policy_module().parameters(), a2.policy_module().parameters(), strict=True
    ):
        assert torch.equal(p1, p2)
    a3 = cls(OBS, ACT, tiny_config(algo), CPU, seed=8)
    assert not np.array_equal(drive(a3, 80), x1)


@pytest.mark.parametrize("algo", list(ALGOS))
def test_save_load_gives_identical_actions_and_continuation(algo, tmp_path):
    cls, _ = ALGOS[algo]
    a = cls(OBS, ACT, tiny_config(algo), CPU, seed=3)
    drive(a, 60)
    torch.save(a.state_dict(), tmp_path / "s.pt")
    b = cls(OBS, ACT, tiny_config(algo), CPU, seed=99)
    b.load_state_dict(torch.load(tmp_path / "s.pt", weights_only=True))
    obs = np.random.default_rng(5).standard_normal((10, OBS)).astype(np.float32)
    for o in obs:
        np.testing.assert_array_equal(a.act(o), b.act(o))
    # Both continue identically: optimiser, replay/rollout and RNG states were restored.
    torch.manual_seed(11)
    xa = drive(a, 40, seed=1)
    torch.manual_seed(11)
    xb = drive(b, 40, seed=1)
    np.testing.assert_array_equal(xa, xb)
    assert a.updates == b.updates and a.env_steps == b.env_steps


def test_load_policy_reads_a_policy_file_and_dm_env_observations(tmp_path):
    agent = SAC(OBS, ACT, tiny_config("sac"), CPU, seed=0)
    keys = ["position", "goal", "lidar"]
    meta = {
        "format": POLICY_FORMAT,
        "algo": "sac",
        "task": "t",
        "obs_dim": OBS,
        "act_dim": ACT,
        "obs_keys": keys,
        "policy": agent.policy_state(),
    }
    torch.save(meta, tmp_path / "policy.pt")
    policy = load_policy(tmp_path)
    flat = np.arange(OBS, dtype=np.float32) / 10
    np.testing.assert_array_equal(policy(flat), agent.act(flat))
    # Keys in another order than recorded: the recorded order is used.
    od = collections.OrderedDict([("lidar", flat[3:]), ("goal", flat[1:3]), ("position", flat[:1])])
    np.testing.assert_array_equal(policy(od), agent.act(flat))
    with pytest.raises(ValueError, match="expects 5"):
        policy(np.zeros(4))
    with pytest.raises(KeyError, match="lidar"):
        policy({"position": flat[:1], "goal": flat[1:3]})


def test_policy_without_recorded_keys_uses_the_mapping_order():
    agent = SAC(OBS, ACT, tiny_config("sac"), CPU, seed=0)
    p = Policy({"obs_dim": OBS, "act_dim": ACT, "obs_keys": None, "policy": agent.policy_state()})
    flat = np.linspace(-1, 1, OBS).astype(np.float32)
    od = collections.OrderedDict([("b", flat[:2]), ("a", flat[2:])])
    np.testing.assert_array_equal(p(od), agent.act(flat))


def test_pretrained_policy_missing_says_how_to_train(monkeypatch, tmp_path):
    import smasv_mj.agents.policy as pol

    monkeypatch.setattr(pol, "PRETRAINED_DIR", tmp_path)  # neither shipped file there
    for name in pol.PRETRAINED_FILES:
        with pytest.raises(FileNotFoundError, match="python -m smasv_mj.train"):
            load_policy(name)


@pytest.mark.parametrize(
    "values, match",
    [
        ({"gama": 0.9}, "unknown key.*'gama'"),
        ({"gamma": 1.5}, "gamma"),
        ({"batch_size": "256"}, "batch_size: expected an integer"),
        ({"optimizer": "sgd"}, "optimizer"),
        ({"critic_hidden": 256}, "expected a list"),
    ],
)
def test_bad_sac_config_values_raise_a_clear_error(values, match):
    with pytest.raises(ConfigError, match=match):
        config_from_dict(SACConfig, values, "sac")


def test_rmsprop_option_uses_momentum():
    agent = SAC(OBS, ACT, tiny_config("sac", optimizer="rmsprop"), CPU, seed=0)
    assert isinstance(agent.q_opt, torch.optim.RMSprop)
    assert agent.q_opt.param_groups[0]["momentum"] == pytest.approx(0.9)
    agent.update(*fixed_batch())
    assert all(bool(torch.isfinite(p).all()) for p in agent.critic.parameters())


@pytest.mark.parametrize("algo", list(ALGOS))
def test_exported_policy_acts_exactly_like_the_agent(algo):
    cls, _ = ALGOS[algo]
    agent = cls(OBS, ACT, tiny_config(algo), CPU, seed=2)
    drive(agent, 70)  # past warm-up and a PPO rollout: normalisers have moved off identity
    policy = Policy(
        {"obs_dim": OBS, "act_dim": ACT, "obs_keys": None, "policy": agent.policy_state()}
    )
    for o in np.random.default_rng(1).standard_normal((10, OBS)).astype(np.float32) * 3:
        np.testing.assert_allclose(policy(o), agent.act(o), atol=1e-6)


def test_ppo_bootstraps_the_value_of_the_final_observation_at_truncation():
    from smasv_mj.agents.ppo import PPO

    agent = PPO(OBS, ACT, tiny_config("ppo"), CPU, seed=0)
    obs = np.ones(OBS, np.float32)
    final = np.full(OBS, 2.0, np.float32)
    value = agent._value(final)
    assert abs(value) > 1e-4
    for truncated, expected in ((False, 1.0), (True, 1.0 + 0.99 * value)):
        agent.explore(obs)
        agent.observe(obs, None, 1.0, final, False, truncated)
        assert agent.b_rew[agent.pos - 1] == pytest.approx(expected, rel=1e-5)
    agent.explore(obs)
    agent.observe(obs, None, 1.0, final, True, False)  # a real termination: no bootstrap
    assert agent.b_rew[agent.pos - 1] == pytest.approx(1.0)
    assert agent.b_done[agent.pos - 1] == 1.0


def test_policy_frequency_skips_actor_updates_between():
    agent = SAC(OBS, ACT, tiny_config("sac", policy_frequency=3), CPU, seed=0)
    batch = fixed_batch()
    snapshots = []
    for _ in range(6):
        agent.update(*batch)
        snapshots.append([p.clone() for p in agent.actor.parameters()])

    def same(a, b):
        return all(torch.equal(x, y) for x, y in zip(a, b, strict=True))

    # Updates 1 (first ever), 3 and 6 touch the actor; 2, 4, 5 leave it alone.
    assert same(snapshots[0], snapshots[1]) and not same(snapshots[1], snapshots[2])
    assert same(snapshots[2], snapshots[3]) and same(snapshots[3], snapshots[4])
    assert not same(snapshots[4], snapshots[5])


def test_averaged_actor_follows_the_online_one_by_its_polyak_coefficient():
    ema = 0.25
    agent = SAC(OBS, ACT, tiny_config("sac", actor_ema=ema), CPU, seed=0)
    before = [p.detach().clone() for p in agent.actor_avg.parameters()]
    agent.update(*fixed_batch())
    online = list(agent.actor.parameters())
    for b, avg, on in zip(before, agent.actor_avg.parameters(), online, strict=True):
        torch.testing.assert_close(avg, b + ema * (on.detach() - b))
        assert not torch.equal(avg, on)  # the average lags the online actor
    # Evaluation and the policy file use the average; exploration the online actor.
    o = np.random.default_rng(0).standard_normal(OBS).astype(np.float32)
    with torch.no_grad():
        expect = agent.actor_avg.deterministic(torch.from_numpy(o).reshape(1, -1))[0].numpy()
        online_a = agent.actor.deterministic(torch.from_numpy(o).reshape(1, -1))[0].numpy()
    np.testing.assert_allclose(agent.act(o), expect, atol=1e-6)
    assert not np.allclose(expect, online_a)
    policy = Policy(
        {"obs_dim": OBS, "act_dim": ACT, "obs_keys": None, "policy": agent.policy_state()}
    )
    np.testing.assert_allclose(policy(o), expect, atol=1e-6)


def test_switching_the_averaged_actor_on_at_resume_starts_it_at_the_online_actor():
    plain = SAC(OBS, ACT, tiny_config("sac"), CPU, seed=4)
    drive(plain, 40)
    resumed = SAC(OBS, ACT, tiny_config("sac", actor_ema=0.01), CPU, seed=4)
    resumed.load_state_dict(copy.deepcopy(plain.state_dict()))  # no tensors shared
    for avg, on in zip(resumed.actor_avg.parameters(), plain.actor.parameters(), strict=True):
        assert torch.equal(avg, on)
    # Learning is unchanged by the average: both go on with identical actions.
    torch.manual_seed(3)
    xa = drive(plain, 30, seed=1)
    torch.manual_seed(3)
    xb = drive(resumed, 30, seed=1)
    np.testing.assert_array_equal(xa, xb)
    # A checkpoint with an average restores that average, not the online actor.
    again = SAC(OBS, ACT, tiny_config("sac", actor_ema=0.01), CPU, seed=0)
    again.load_state_dict(copy.deepcopy(resumed.state_dict()))
    for a, b in zip(again.actor_avg.parameters(), resumed.actor_avg.parameters(), strict=True):
        assert torch.equal(a, b)
    assert not all(
        torch.equal(a, b)
        for a, b in zip(again.actor_avg.parameters(), again.actor.parameters(), strict=True)
    )


def test_caps_regulariser_smooths_the_deterministic_actor_on_a_fixed_batch():
    obs, act, rew, nxt, discount = fixed_batch()

    def roughness(agent):
        with torch.no_grad():
            mu, mu_next = agent.actor.deterministic(obs), agent.actor.deterministic(nxt)
            return float((mu - mu_next).norm(dim=-1).mean())

    plain = SAC(OBS, ACT, tiny_config("sac", policy_lr=1e-3), CPU, seed=0)
    caps = SAC(OBS, ACT, tiny_config("sac", policy_lr=1e-3, caps_temporal=5.0), CPU, seed=0)
    assert roughness(plain) == roughness(caps)  # same initial actor
    for _ in range(60):
        lp = plain.update(obs, act, rew, nxt, discount)
        lc = caps.update(obs, act, rew, nxt, discount)
    assert roughness(caps) < 0.5 * roughness(plain)
    smooth = "losses/smoothness"
    assert float(lp[smooth]) == 0.0 and float(lc[smooth]) > 0.0
    # The logged term is λ_T times the mean distance of the actor before its last step.
    assert float(lc[smooth]) == pytest.approx(5.0 * roughness(caps), rel=0.5)


def test_caps_spatial_term_is_zero_for_a_constant_actor_and_off_by_default():
    agent = SAC(OBS, ACT, tiny_config("sac", caps_spatial=1.0, caps_sigma=0.5), CPU, seed=0)
    obs, _, _, nxt, _ = fixed_batch()
    with torch.no_grad():
        assert float(agent._smoothness(obs, nxt)) > 0.0
        agent.actor.mean.weight.zero_()  # a network whose output ignores its input
        assert float(agent._smoothness(obs, nxt)) == pytest.approx(0.0, abs=1e-5)
        off = SAC(OBS, ACT, tiny_config("sac"), CPU, seed=0)
        assert float(off._smoothness(obs, nxt)) == 0.0
