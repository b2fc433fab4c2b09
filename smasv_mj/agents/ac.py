"""One-step actor-critic (Sutton & Barto 2018, §13.5), the paper's AC baseline [30].

After every transition: δ = r + γ (1 − terminated) V(s') − V(s); the critic descends ½δ², the
actor ascends δ · log π(a|s) (δ treated as a constant), plus an optional entropy bonus. A
Gaussian policy as PPO's, with actions clipped to [-1, 1] at the environment. Sutton & Barto's
extra factor γ^t is dropped, as every practical implementation does. No replay memory, no
batches: this is the textbook algorithm whose slow, noisy convergence the paper reports.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import torch

from smasv_mj.agents.base import Agent
from smasv_mj.agents.common import field, require, require_reward_scale, reward_scale_field
from smasv_mj.agents.networks import GaussianActor, make_optimizer, mlp


@dataclass
class ACConfig:
    gamma: float = field(0.99, "discount factor γ")
    policy_lr: float = field(3e-4, "actor learning rate")
    v_lr: float = field(3e-4, "critic (state-value) learning rate")
    optimizer: str = field("adam", "'adam' or 'rmsprop' (with momentum)")
    rmsprop_momentum: float = field(0.9, "momentum of RMSprop")
    ent_coef: float = field(0.0, "entropy bonus coefficient")
    actor_hidden: tuple[int, ...] = field((256, 256), "policy hidden widths")
    critic_hidden: tuple[int, ...] = field((256, 256, 256, 256), "value network hidden widths")
    reward_scale: float = reward_scale_field()

    def validate(self) -> None:
        require_reward_scale(self.reward_scale)
        require(0.0 < self.gamma <= 1.0, "gamma must be in (0, 1]")
        require(self.policy_lr > 0 and self.v_lr > 0, "learning rates must be > 0")
        require(self.optimizer in ("adam", "rmsprop"), "optimizer must be 'adam' or 'rmsprop'")
        require(self.ent_coef >= 0, "ent_coef must be >= 0")


class AC(Agent):
    name = "ac"

    def __init__(self, obs_dim, act_dim, config: ACConfig, device, seed: int):
        super().__init__(obs_dim, act_dim, config, device, seed)
        c = config
        self.actor = GaussianActor(obs_dim, act_dim, tuple(c.actor_hidden)).to(device)
        self.critic = mlp(obs_dim, tuple(c.critic_hidden), 1).to(device)
        kw = {"momentum": c.rmsprop_momentum}
        self.actor_opt = make_optimizer(self.actor.parameters(), c.optimizer, c.policy_lr, **kw)
        self.v_opt = make_optimizer(self.critic.parameters(), c.optimizer, c.v_lr, **kw)
        self._raw_action = None

    def policy_module(self):
        return self.actor

    def explore(self, obs):
        with torch.inference_mode():
            a = self.actor.sample(self._obs_tensor(obs), self.gen)[0][0].cpu().numpy()
        self._raw_action = a
        return np.clip(a, -1.0, 1.0)

    def observe(self, obs, action, reward, next_obs, terminated, truncated):
        c = self.config
        s, s2 = self._obs_tensor(obs), self._obs_tensor(next_obs)
        a = torch.as_tensor(self._raw_action, device=self.device).reshape(1, -1)
        with torch.no_grad():
            target = (
                float(reward) * c.reward_scale
                + c.gamma * (1.0 - float(terminated)) * self.critic(s2)[0, 0]
            )
        v = self.critic(s)[0, 0]
        delta = target - v
        v_loss = 0.5 * delta.pow(2)
        self.v_opt.zero_grad(set_to_none=True)
        v_loss.backward()
        self.v_opt.step()

        dist = self.actor.dist(s)
        entropy = dist.entropy().sum()
        actor_loss = -delta.detach() * dist.log_prob(a).sum() - c.ent_coef * entropy
        self.actor_opt.zero_grad(set_to_none=True)
        actor_loss.backward()
        self.actor_opt.step()
        self.env_steps += 1
        self.updates += 1
        return {
            "losses/actor": actor_loss.detach(),
            "losses/value": v_loss.detach(),
            "losses/entropy": entropy.detach(),
        }

    def _modules(self):
        return {
            "actor": self.actor,
            "critic": self.critic,
            "actor_opt": self.actor_opt,
            "v_opt": self.v_opt,
        }

    def policy_state(self):
        return {
            "kind": "gaussian",
            "hidden": list(self.config.actor_hidden),
            "state_dict": {k: v.detach().cpu() for k, v in self.actor.state_dict().items()},
        }
