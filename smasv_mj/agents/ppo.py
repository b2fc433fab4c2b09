"""PPO (Schulman et al. 2017) and the improved PPO, after CleanRL's ``ppo_continuous_action.py``.

``ppo`` is the algorithm of the PPO paper: a Gaussian policy, the clipped surrogate objective,
GAE(λ) advantages, several epochs of minibatch Adam on each rollout, a value loss and nothing
else.

``ppo-improved``: the paper compares against an "improved PPO" (its ref. [35]) whose changes
the text does not list, so ours is the set that Huang et al. (2022, "The 37 implementation
details of PPO") and Engstrom et al. (2020, "Implementation matters in deep policy gradients")
show to matter most for continuous control — the defaults of CleanRL's and Stable-Baselines3's
PPO: per-minibatch advantage normalisation, value-function clipping, global gradient-norm
clipping (0.5), linear learning-rate annealing to zero, running observation normalisation
(clipped to ±10) and reward scaling by the running std of the discounted return (clipped to
±10). Each is a switch in the config, so any subset can be compared.

Both bootstrap the value of the true final observation at a time-limit truncation (as SB3):
r_T ← r_T + γ V(s_{T+1}), then the episode boundary cuts GAE.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import torch
from torch import nn

from smasv_mj.agents.base import Agent
from smasv_mj.agents.common import field, require, require_reward_scale, reward_scale_field
from smasv_mj.agents.networks import GaussianActor, make_optimizer, mlp
from smasv_mj.agents.normalize import RunningMeanStd


@dataclass
class PPOConfig:
    gamma: float = field(0.99, "discount factor γ")
    gae_lambda: float = field(0.95, "GAE λ")
    lr: float = field(3e-4, "learning rate of actor and critic (one optimiser)")
    optimizer: str = field("adam", "'adam' or 'rmsprop' (with momentum)")
    rmsprop_momentum: float = field(0.9, "momentum of RMSprop")
    n_steps: int = field(2048, "environment steps per rollout")
    epochs: int = field(10, "passes over each rollout")
    minibatches: int = field(32, "minibatches per pass")
    clip_coef: float = field(0.2, "surrogate clipping ε")
    ent_coef: float = field(0.0, "entropy bonus coefficient")
    vf_coef: float = field(0.5, "value loss coefficient")
    actor_hidden: tuple[int, ...] = field((256, 256), "policy hidden widths (as SAC's actor)")
    critic_hidden: tuple[int, ...] = field((256, 256, 256, 256), "value network hidden widths")
    norm_adv: bool = field(False, "normalise advantages per minibatch")
    clip_vloss: bool = field(False, "clip the value update to ±clip_coef around the old value")
    max_grad_norm: float = field(0.0, "clip the global gradient norm (0: off)")
    anneal_lr: bool = field(False, "anneal the learning rate linearly to 0 over the run")
    norm_obs: bool = field(False, "normalise observations by a running mean/std")
    norm_reward: bool = field(False, "scale rewards by the running std of the return")
    obs_clip: float = field(10.0, "clip normalised observations to ±obs_clip")
    reward_clip: float = field(10.0, "clip scaled rewards to ±reward_clip")
    reward_scale: float = reward_scale_field()

    def validate(self) -> None:
        require_reward_scale(self.reward_scale)
        require(0.0 < self.gamma <= 1.0, "gamma must be in (0, 1]")
        require(0.0 <= self.gae_lambda <= 1.0, "gae_lambda must be in [0, 1]")
        require(self.lr > 0, "lr must be > 0")
        require(self.optimizer in ("adam", "rmsprop"), "optimizer must be 'adam' or 'rmsprop'")
        require(self.n_steps >= 2, "n_steps must be >= 2")
        require(self.epochs >= 1, "epochs must be >= 1")
        require(1 <= self.minibatches <= self.n_steps, "minibatches must be in [1, n_steps]")
        require(self.clip_coef > 0, "clip_coef must be > 0")
        require(self.max_grad_norm >= 0, "max_grad_norm must be >= 0")
        require(self.obs_clip > 0 and self.reward_clip > 0, "clips must be > 0")


@dataclass
class PPOImprovedConfig(PPOConfig):
    norm_adv: bool = field(True, "normalise advantages per minibatch")
    clip_vloss: bool = field(True, "clip the value update to ±clip_coef around the old value")
    max_grad_norm: float = field(0.5, "clip the global gradient norm (0: off)")
    anneal_lr: bool = field(True, "anneal the learning rate linearly to 0 over the run")
    norm_obs: bool = field(True, "normalise observations by a running mean/std")
    norm_reward: bool = field(True, "scale rewards by the running std of the return")


class PPO(Agent):
    name = "ppo"

    def __init__(self, obs_dim, act_dim, config: PPOConfig, device, seed: int):
        super().__init__(obs_dim, act_dim, config, device, seed)
        c = config
        self.actor = GaussianActor(obs_dim, act_dim, tuple(c.actor_hidden)).to(device)
        self.critic = mlp(obs_dim, tuple(c.critic_hidden), 1).to(device)
        self.params = list(self.actor.parameters()) + list(self.critic.parameters())
        self.opt = make_optimizer(self.params, c.optimizer, c.lr, momentum=c.rmsprop_momentum)
        self.obs_rms = RunningMeanStd((obs_dim,))
        self.ret_rms = RunningMeanStd(())
        self.ret = 0.0  # running discounted return, for reward scaling
        self.total_steps = 0  # set by the training loop, for learning-rate annealing
        n = c.n_steps
        self.b_obs = np.zeros((n, obs_dim), np.float32)
        self.b_act = np.zeros((n, act_dim), np.float32)
        self.b_logp = np.zeros(n, np.float32)
        self.b_val = np.zeros(n, np.float32)
        self.b_rew = np.zeros(n, np.float32)
        self.b_done = np.zeros(n, np.float32)
        self.pos = 0
        self.last_next_obs = np.zeros(obs_dim, np.float32)
        self.last_done = True
        self._pending = None

    # --- normalisation ----------------------------------------------------------------------
    def _norm_np(self, obs: np.ndarray) -> np.ndarray:
        if not self.config.norm_obs:
            return np.asarray(obs, np.float32)
        z = (obs - self.obs_rms.mean) / np.sqrt(self.obs_rms.var + 1e-8)
        return np.clip(z, -self.config.obs_clip, self.config.obs_clip).astype(np.float32)

    def normalize_obs(self, obs: torch.Tensor) -> torch.Tensor:
        if not self.config.norm_obs:
            return obs
        mean = torch.as_tensor(self.obs_rms.mean, dtype=torch.float32, device=obs.device)
        std = torch.as_tensor(np.sqrt(self.obs_rms.var + 1e-8), dtype=torch.float32)
        z = (obs - mean) / std.to(obs.device)
        return z.clamp(-self.config.obs_clip, self.config.obs_clip)

    def _value(self, obs_norm: np.ndarray) -> float:
        with torch.inference_mode():
            return float(self.critic(self._obs_tensor(obs_norm))[0, 0])

    # --- acting -----------------------------------------------------------------------------
    def policy_module(self):
        return self.actor

    def explore(self, obs):
        if self.config.norm_obs:
            self.obs_rms.update(obs)
        o = self._norm_np(obs)
        with torch.inference_mode():
            t = self._obs_tensor(o)
            a, logp = self.actor.sample(t, self.gen)
            v = self.critic(t)[0, 0]
        a = a[0].cpu().numpy()
        self._pending = (o, a, float(logp[0]), float(v))
        return np.clip(a, -1.0, 1.0)

    def observe(self, obs, action, reward, next_obs, terminated, truncated):
        c = self.config
        o, a_raw, logp, v = self._pending
        self._pending = None
        r = float(reward) * c.reward_scale
        done = bool(terminated or truncated)
        if c.norm_reward:
            self.ret = self.ret * c.gamma + r
            self.ret_rms.update(np.array([self.ret]))
            r = float(np.clip(r / np.sqrt(self.ret_rms.var + 1e-8), -c.reward_clip, c.reward_clip))
            if done:
                self.ret = 0.0
        if truncated and not terminated:
            r += c.gamma * self._value(self._norm_np(next_obs))
        i = self.pos
        self.b_obs[i], self.b_act[i], self.b_logp[i], self.b_val[i] = o, a_raw, logp, v
        self.b_rew[i], self.b_done[i] = r, float(done)
        self.pos += 1
        self.last_next_obs = np.asarray(next_obs, np.float32)
        self.last_done = done
        self.env_steps += 1
        if self.pos == c.n_steps:
            return self.update()
        return None

    def interrupt_episode(self) -> None:
        """The loop could not continue the episode (resume): close it as a truncation."""
        if self.pos > 0 and not self.last_done:
            self.b_rew[self.pos - 1] += self.config.gamma * self._value(
                self._norm_np(self.last_next_obs)
            )
            self.b_done[self.pos - 1] = 1.0
            self.last_done = True
        self.ret = 0.0

    # --- learning ---------------------------------------------------------------------------
    def update(self) -> dict[str, torch.Tensor]:
        c = self.config
        n = c.n_steps
        next_value = 0.0 if self.last_done else self._value(self._norm_np(self.last_next_obs))
        adv = np.zeros(n, np.float32)
        last = 0.0
        for t in reversed(range(n)):
            nonterminal = 1.0 - self.b_done[t]
            next_v = next_value if t == n - 1 else self.b_val[t + 1]
            delta = self.b_rew[t] + c.gamma * next_v * nonterminal - self.b_val[t]
            last = delta + c.gamma * c.gae_lambda * nonterminal * last
            adv[t] = last
        returns = adv + self.b_val

        lr = c.lr
        if c.anneal_lr and self.total_steps > 0:
            lr = c.lr * max(1.0 - (self.env_steps - n) / self.total_steps, 0.0)
        for g in self.opt.param_groups:
            g["lr"] = lr

        dev = self.device
        obs, act = torch.from_numpy(self.b_obs).to(dev), torch.from_numpy(self.b_act).to(dev)
        old_logp = torch.from_numpy(self.b_logp).to(dev)
        old_v = torch.from_numpy(self.b_val).to(dev)
        adv_t = torch.from_numpy(adv).to(dev)
        ret_t = torch.from_numpy(returns).to(dev)
        mb = n // c.minibatches
        stats = []
        for _ in range(c.epochs):
            perm = torch.from_numpy(self.rng.permutation(n)).to(dev)
            for k in range(c.minibatches):
                idx = perm[k * mb : (k + 1) * mb]
                dist = self.actor.dist(obs[idx])
                logp = dist.log_prob(act[idx]).sum(-1)
                entropy = dist.entropy().sum(-1).mean()
                log_ratio = logp - old_logp[idx]
                ratio = log_ratio.exp()
                a = adv_t[idx]
                if c.norm_adv:
                    a = (a - a.mean()) / (a.std() + 1e-8)
                pg_loss = torch.max(
                    -a * ratio, -a * ratio.clamp(1 - c.clip_coef, 1 + c.clip_coef)
                ).mean()
                v = self.critic(obs[idx]).squeeze(-1)
                if c.clip_vloss:
                    v_clip = old_v[idx] + (v - old_v[idx]).clamp(-c.clip_coef, c.clip_coef)
                    v_loss = 0.5 * torch.max((v - ret_t[idx]) ** 2, (v_clip - ret_t[idx]) ** 2)
                    v_loss = v_loss.mean()
                else:
                    v_loss = 0.5 * ((v - ret_t[idx]) ** 2).mean()
                loss = pg_loss - c.ent_coef * entropy + c.vf_coef * v_loss
                self.opt.zero_grad(set_to_none=True)
                loss.backward()
                if c.max_grad_norm > 0:
                    nn.utils.clip_grad_norm_(self.params, c.max_grad_norm)
                self.opt.step()
                self.updates += 1
                with torch.no_grad():
                    kl = ((ratio - 1) - log_ratio).mean()
                    clipfrac = ((ratio - 1).abs() > c.clip_coef).float().mean()
                    stats.append(torch.stack([pg_loss, v_loss, entropy, kl, clipfrac]))
        self.pos = 0
        means = torch.stack(stats).mean(0).cpu()
        names = ("policy", "value", "entropy", "approx_kl", "clipfrac")
        losses = {f"losses/{name}": m for name, m in zip(names, means, strict=True)}
        return {**losses, "charts/learning_rate": torch.tensor(lr)}

    # --- checkpoint -------------------------------------------------------------------------
    def _modules(self):
        return {"actor": self.actor, "critic": self.critic, "opt": self.opt}

    def _extra_state(self):
        return {
            "obs_rms": self.obs_rms.state_dict(),
            "ret_rms": self.ret_rms.state_dict(),
            "ret": self.ret,
            "rollout": {
                "pos": self.pos,
                "last_done": self.last_done,
                "last_next_obs": torch.from_numpy(self.last_next_obs.copy()),
                **{
                    k: torch.from_numpy(getattr(self, k).copy())
                    for k in ("b_obs", "b_act", "b_logp", "b_val", "b_rew", "b_done")
                },
            },
        }

    def _load_extra_state(self, state):
        self.obs_rms.load_state_dict(state["obs_rms"])
        self.ret_rms.load_state_dict(state["ret_rms"])
        self.ret = float(state["ret"])
        r = state["rollout"]
        self.pos = int(r["pos"])
        self.last_done = bool(r["last_done"])
        self.last_next_obs = r["last_next_obs"].numpy().copy()
        for k in ("b_obs", "b_act", "b_logp", "b_val", "b_rew", "b_done"):
            getattr(self, k)[:] = r[k].numpy()

    def policy_state(self):
        state = {
            "kind": "gaussian",
            "hidden": list(self.config.actor_hidden),
            "state_dict": {k: v.detach().cpu() for k, v in self.actor.state_dict().items()},
        }
        if self.config.norm_obs:
            state["obs_norm"] = {
                "mean": torch.from_numpy(self.obs_rms.mean.astype(np.float32)),
                "std": torch.from_numpy(np.sqrt(self.obs_rms.var + 1e-8).astype(np.float32)),
                "clip": float(self.config.obs_clip),
            }
        return state


class PPOImproved(PPO):
    name = "ppo-improved"
