"""n-step returns of the replay-based agents (``n_step``): the stored transitions against a hand
computation (termination, truncation, episode boundaries, interleaved streams), n = 1 against
the one-step target r + γ(1 − term)·V(s'), the checkpoint mid-episode, the config check, and
SAC / DDPG learning from 3-step transitions."""

from __future__ import annotations

import io

import numpy as np
import pytest
import torch

from smasv_mj.agents.common import ConfigError, config_from_dict
from smasv_mj.agents.ddpg import DDPG, DDPGConfig
from smasv_mj.agents.sac import SAC, SACConfig

torch.set_num_threads(1)
CPU = torch.device("cpu")
OBS, ACT = 3, 1
GAMMA = 0.9
SMALL = {"actor_hidden": (16,), "critic_hidden": (16,), "batch_size": 8, "buffer_size": 200}


def agent(cls=SAC, seed=0, **kw):
    cfg_cls = SACConfig if cls is SAC else DDPGConfig
    cfg = config_from_dict(cfg_cls, {"gamma": GAMMA, **SMALL, **kw}, "test")
    return cls(OBS, ACT, cfg, CPU, seed)


def state(label: float) -> np.ndarray:
    """An observation that names itself: every entry is ``label``."""
    return np.full(OBS, label, np.float32)


def run_episode(ag, rewards, end, first=0.0, stream=0):
    """Observe one episode s_first, s_first+1, … with ``rewards``; its last step ends it by
    ``end`` ('term', 'trunc' or None: left open)."""
    for t, r in enumerate(rewards):
        last = t == len(rewards) - 1
        term, trunc = last and end == "term", last and end == "trunc"
        ag.observe(state(first + t), np.zeros(ACT), r, state(first + t + 1), term, trunc, stream)


def stored(ag):
    """The memory's (s label, s' label, R, discount) rows in storage order."""
    b, n = ag.buffer, len(ag.buffer)
    return b.obs[:n, 0], b.next_obs[:n, 0], b.rew[:n], b.discount[:n]


def ret(rewards, scale=1.0):
    return sum(GAMMA**i * r * scale for i, r in enumerate(rewards))


# --- the stored n-step transitions against a hand computation --------------------------------
def test_three_step_returns_stop_at_a_termination_without_bootstrap():
    ag = agent(n_step=3, reward_scale=0.5, learning_starts=10**6)
    r = [1.0, 2.0, 3.0, 4.0, 5.0]
    run_episode(ag, r[:2], None)
    assert len(ag.buffer) == 0  # two steps pending, no 3-step horizon yet
    run_episode(ag, r[2:], "term", first=2)  # the same episode goes on from s_2
    s, s1, rew, disc = stored(ag)
    np.testing.assert_array_equal(s, [0, 1, 2, 3, 4])
    np.testing.assert_array_equal(s1, [3, 4, 5, 5, 5])
    expect = [ret(r[0:3], 0.5), ret(r[1:4], 0.5), ret(r[2:5], 0.5), ret(r[3:5], 0.5), 2.5]
    np.testing.assert_allclose(rew, expect, rtol=1e-6)
    # γ³ while the horizon is full and the episode goes on; 0 once it holds the terminal step
    np.testing.assert_allclose(disc, [GAMMA**3, GAMMA**3, 0, 0, 0], rtol=1e-6)
    assert not ag.nstep.pending[0]


def test_three_step_returns_bootstrap_from_the_final_state_at_a_truncation():
    ag = agent(n_step=3, learning_starts=10**6)
    r = [1.0, -2.0, 0.5, 4.0, 3.0]
    run_episode(ag, r, "trunc")
    s, s1, rew, disc = stored(ag)
    np.testing.assert_array_equal(s, [0, 1, 2, 3, 4])
    np.testing.assert_array_equal(s1, [3, 4, 5, 5, 5])
    np.testing.assert_allclose(rew, [ret(r[0:3]), ret(r[1:4]), ret(r[2:5]), ret(r[3:5]), 3.0])
    np.testing.assert_allclose(disc, [GAMMA**3] * 3 + [GAMMA**2, GAMMA], rtol=1e-6)


def test_episodes_never_mix_across_an_end_a_restart_or_interleaved_streams():
    ag = agent(n_step=4, learning_starts=10**6)
    run_episode(ag, [1.0, 2.0], "term", first=0)  # shorter than n: both flushed at once
    run_episode(ag, [3.0, 4.0, 5.0], None, first=100)  # abandoned, never ended…
    run_episode(ag, [6.0, 7.0], "trunc", first=200)  # … a new start cuts it, as truncated
    # two workers' episodes interleaved step by step (the collectors' order within a round)
    for t in range(3):
        for w, base in ((1, 300), (2, 400)):
            last = t == 2
            ag.observe(
                state(base + t), np.zeros(ACT), base + t, state(base + t + 1), last, False, w
            )
    s, s1, rew, disc = stored(ag)
    assert np.all(s1 // 100 == s // 100), (s, s1)  # s' of the same episode as s
    rows = {
        float(a): (float(b), float(r), float(d))
        for a, b, r, d in zip(s, s1, rew, disc, strict=True)
    }
    assert rows[0] == pytest.approx((2, ret([1, 2]), 0))
    assert rows[1] == pytest.approx((2, 2, 0))
    assert rows[100] == pytest.approx((103, ret([3, 4, 5]), GAMMA**3))
    assert rows[102] == pytest.approx((103, 5, GAMMA))
    assert rows[200] == pytest.approx((202, ret([6, 7]), GAMMA**2))
    for base in (300, 400):
        assert rows[base] == pytest.approx((base + 3, ret([base, base + 1, base + 2]), 0))
        assert rows[base + 2] == pytest.approx((base + 3, base + 2, 0))
    assert len(ag.buffer) == 2 + 3 + 2 + 6


# --- n = 1 is the one-step path ---------------------------------------------------------------
def one_step_stream(ag, steps=60, seed=0):
    """Random transitions through observe (episodes of 7: terminated, then truncated, …);
    the terminal flags in order."""
    rng = np.random.default_rng(seed)
    obs, terms, t = rng.standard_normal(OBS).astype(np.float32), [], 0
    for k in range(steps):
        nxt = rng.standard_normal(OBS).astype(np.float32)
        t += 1
        term = t == 7 and (k // 7) % 2 == 0
        trunc = t == 7 and not term
        ag.observe(obs, ag.explore(obs), float(rng.standard_normal()), nxt, term, trunc)
        terms.append(float(term))
        t = 0 if term or trunc else t
        obs = rng.standard_normal(OBS).astype(np.float32) if term or trunc else nxt
    return np.array(terms, np.float32)


@pytest.mark.parametrize("cls", [SAC, DDPG])
def test_n_step_one_gives_the_one_step_losses_bit_for_bit(cls):
    """The memory holds the scaled rewards and γ(1 − term); every update's critic loss is the
    old target's rew + γ·(1 − term)·V(s'), to the last bit, so parameters follow the same path."""
    ag = agent(cls, reward_scale=0.3, learning_starts=10**6, buffer_size=100)
    terms = one_step_stream(ag)
    n = len(ag.buffer)
    assert n == len(terms) == 60 and terms.sum() > 0
    old = GAMMA * (1.0 - torch.from_numpy(terms))  # the former target's coefficient
    assert torch.equal(torch.from_numpy(ag.buffer.discount[:n]), old)
    rng = np.random.default_rng(5)
    for _ in range(6):
        idx = rng.integers(0, n, 8)
        b = ag.buffer
        obs, act, rew, nxt = (torch.from_numpy(x[idx]) for x in (b.obs, b.act, b.rew, b.next_obs))
        term = torch.from_numpy(terms[idx])
        with torch.no_grad():
            if cls is SAC:
                gen = torch.Generator().set_state(ag.gen.get_state())
                alpha = ag.log_alpha.exp()
                na, nlp = ag.actor.sample(nxt, gen)
                v = ag.critic_target(nxt, na).min(0).values - alpha * nlp
            else:
                v = ag.critic_target(nxt, ag.actor_target(nxt))[0]
            target = rew + GAMMA * (1.0 - term) * v
            expect = 0.5 * (ag.critic(obs, act)[0] - target).pow(2).mean()
        losses = ag.update(obs, act, rew, nxt, torch.from_numpy(b.discount[idx]))
        assert torch.equal(losses["losses/qf1"], expect)


# --- checkpoints ------------------------------------------------------------------------------
def test_a_checkpoint_mid_episode_resumes_the_pending_returns_identically():
    kw = {"n_step": 3, "learning_starts": 6, "batch_size": 4}
    a = agent(**kw)
    run_episode(a, [float(r) for r in range(12)], None)  # learning, s_10 and s_11 pending
    assert len(a.nstep.pending[0]) == 2 and a.updates > 0
    blob = io.BytesIO()
    torch.save(a.state_dict(), blob)
    blob.seek(0)
    b = agent(seed=1, **kw)
    b.load_state_dict(torch.load(blob, weights_only=True))
    for ag in (a, b):  # the same episode goes on
        run_episode(ag, [12.0, 13.0, 14.0], "trunc", first=12)
    assert a.updates == b.updates
    for x, y in zip(stored(a), stored(b), strict=True):
        np.testing.assert_array_equal(x, y)
    assert 11 in stored(b)[0]  # pending at the save: their returns are kept
    for p, q in zip(a.critic.parameters(), b.critic.parameters(), strict=True):
        assert torch.equal(p, q)


def test_an_abandoned_episode_is_flushed_as_truncated_on_resume():
    a = agent(n_step=3, learning_starts=10**6)
    run_episode(a, [1.0, 2.0, 3.0, 4.0], None)  # s_2, s_3 pending
    a.interrupt_episode()  # what the training loop does after loading a checkpoint
    s, s1, rew, disc = stored(a)
    np.testing.assert_array_equal(s, [0, 1, 2, 3])
    np.testing.assert_array_equal(s1, [3, 4, 4, 4])
    np.testing.assert_allclose(rew[2:], [ret([3.0, 4.0]), 4.0])
    np.testing.assert_allclose(disc, [GAMMA**3, GAMMA**3, GAMMA**2, GAMMA], rtol=1e-6)


def test_a_checkpoint_from_before_n_step_returns_loads_its_terminal_flags():
    a = agent(learning_starts=10**6)
    terms = one_step_stream(a, steps=20)
    legacy = a.state_dict()
    buf = legacy["buffer"]
    buf["term"] = torch.from_numpy(terms)  # the former layout: term, no discount, no nstep
    del buf["discount"], legacy["nstep"]
    b = agent(learning_starts=10**6)
    b.load_state_dict(legacy)
    np.testing.assert_array_equal(b.buffer.discount[:20], a.buffer.discount[:20])
    assert not b.nstep.pending


# --- configuration ----------------------------------------------------------------------------
@pytest.mark.parametrize("cfg_cls", [SACConfig, DDPGConfig])
def test_n_step_comes_from_the_algorithm_table_and_must_be_positive(cfg_cls):
    assert cfg_cls().n_step == 1
    assert config_from_dict(cfg_cls, {"n_step": 3}, "sac").n_step == 3
    with pytest.raises(ConfigError, match=r"^sac: n_step must be >= 1 .*got 0"):
        config_from_dict(cfg_cls, {"n_step": 0}, "sac")


def test_n_step_in_a_toml_file(tmp_path):
    from smasv_mj.train import build_configs

    path = tmp_path / "run.toml"
    path.write_text('task = "gym:Pendulum-v1"\nalgo = "ddpg"\n[ddpg]\nn_step = 5\n')
    assert build_configs(path, {})[1].n_step == 5
    path.write_text('task = "gym:Pendulum-v1"\nalgo = "ddpg"\n[ddpg]\nn_step = 0\n')
    with pytest.raises(ConfigError, match=r"\[ddpg\]: n_step must be >= 1"):
        build_configs(path, {})


def test_caps_temporal_needs_one_step_transitions():
    with pytest.raises(ConfigError, match="caps_temporal needs n_step = 1"):
        config_from_dict(SACConfig, {"n_step": 3, "caps_temporal": 0.1}, "sac")
    config_from_dict(SACConfig, {"n_step": 3, "caps_spatial": 0.1}, "sac")  # spatial is fine


# --- learning from 3-step transitions ---------------------------------------------------------
def test_ddpg_target_is_the_n_step_return_plus_the_discounted_bootstrap():
    ag = agent(DDPG, n_step=3, learning_starts=10**6)
    run_episode(ag, [1.0, 2.0, 3.0, 4.0, 5.0], "trunc")
    b = ag.buffer
    obs, act, rew, nxt, disc = (
        torch.from_numpy(x[:5]) for x in (b.obs, b.act, b.rew, b.next_obs, b.discount)
    )
    with torch.no_grad():
        v = ag.critic_target(nxt, ag.actor_target(nxt))[0]
        assert float(v.abs().min()) > 1e-4  # the bootstrap matters
        n_step = rew + disc * v
        one_step = rew + GAMMA * v  # what a 1-step target would add instead
        q = ag.critic(obs, act)[0]
    losses = ag.update(obs, act, rew, nxt, disc)
    assert float(losses["losses/qf1"]) == pytest.approx(float(0.5 * (q - n_step).pow(2).mean()))
    assert float(losses["losses/qf1"]) != pytest.approx(float(0.5 * (q - one_step).pow(2).mean()))


@pytest.mark.parametrize("cls", [SAC, DDPG])
def test_sac_and_ddpg_learn_from_three_step_transitions(cls):
    ag = agent(cls, n_step=3, learning_starts=16)
    one_step_stream(ag, steps=60)
    assert ag.updates == 60 - 16 + 1
    d = ag.buffer.discount[: len(ag.buffer)]
    horizons = {0.0, *(np.float32(GAMMA**k) for k in (1, 2, 3))}
    assert set(d.tolist()) <= {float(h) for h in horizons}
    assert np.float32(GAMMA**3) in d and np.float32(GAMMA) in d and 0.0 in d
    assert ag.parameters_finite()
