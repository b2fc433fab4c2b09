"""DDPG (Lillicrap et al. 2016), the paper's off-policy baseline, in the style of CleanRL's
``ddpg_continuous_action.py``: a deterministic actor μ(s), one critic Q(s, a), target copies
of both (Polyak), Gaussian exploration noise, a replay memory and random warm-up steps.

Written here rather than taken from Stable-Baselines3 so that it shares the replay memory,
the networks (same sizes as SAC's by default), the checkpoint/resume path and the logging of
our SAC: the comparison then differs only in the algorithm.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import torch

from smasv_mj.agents.common import field, require
from smasv_mj.agents.networks import DeterministicActor, StackedCritic, make_optimizer
from smasv_mj.agents.off_policy import OffPolicyAgent, OffPolicyConfig, polyak_update


@dataclass
class DDPGConfig(OffPolicyConfig):
    """The shared off-policy settings (``policy_frequency`` also paces the target updates)
    and the exploration noise."""

    exploration_noise: float = field(0.1, "std of the Gaussian noise added to μ(s)")

    def validate(self) -> None:
        super().validate()
        require(self.exploration_noise >= 0, "exploration_noise must be >= 0")


class DDPG(OffPolicyAgent):
    name = "ddpg"

    def __init__(self, obs_dim, act_dim, config: DDPGConfig, device, seed: int):
        super().__init__(obs_dim, act_dim, config, device, seed)
        c = config
        self.actor = DeterministicActor(obs_dim, act_dim, tuple(c.actor_hidden)).to(device)
        self.actor_target = DeterministicActor(obs_dim, act_dim, tuple(c.actor_hidden)).to(device)
        self.critic = StackedCritic(obs_dim, act_dim, tuple(c.critic_hidden), n=1).to(device)
        self.critic_target = StackedCritic(obs_dim, act_dim, tuple(c.critic_hidden), n=1).to(device)
        self.actor_target.load_state_dict(self.actor.state_dict())
        self.critic_target.load_state_dict(self.critic.state_dict())
        self.actor_target.requires_grad_(False)
        self.critic_target.requires_grad_(False)
        kw = {"momentum": c.rmsprop_momentum, "beta1": c.adam_beta1}
        self.q_opt = make_optimizer(self.critic.parameters(), c.optimizer, c.q_lr, **kw)
        self.actor_opt = make_optimizer(self.actor.parameters(), c.optimizer, c.policy_lr, **kw)
        self._online = list(self.critic.parameters()) + list(self.actor.parameters())
        self._target = list(self.critic_target.parameters()) + list(self.actor_target.parameters())
        self._actor_loss = torch.zeros((), device=device)  # of the last actor update

    def policy_module(self):
        return self.actor

    def _explore(self, obs):
        a = self.act(obs)
        a = a + self.config.exploration_noise * self.rng.standard_normal(self.act_dim)
        return np.clip(a, -1.0, 1.0).astype(np.float32)

    def update(self, obs, act, rew, next_obs, discount) -> dict[str, torch.Tensor]:
        """One DDPG update on a batch (``discount`` = γ^k (1 − terminated), the replay
        memory's); returns its detached losses by name."""
        c = self.config
        with torch.no_grad():
            q_next = self.critic_target(next_obs, self.actor_target(next_obs))[0]
            target = rew + discount * q_next
        q = self.critic(obs, act)[0]
        qf_loss = 0.5 * (q - target).pow(2).mean()
        self.q_opt.zero_grad(set_to_none=True)
        qf_loss.backward()
        self.q_opt.step()

        self.updates += 1
        if self.updates % c.policy_frequency == 0:
            self.critic.requires_grad_(False)
            actor_loss = -self.critic(obs, self.actor(obs))[0].mean()
            self.actor_opt.zero_grad(set_to_none=True)
            actor_loss.backward()
            self.actor_opt.step()
            self.critic.requires_grad_(True)
            self._actor_loss = actor_loss.detach()
            polyak_update(self._target, self._online, c.tau)
        return {
            "losses/qf1": qf_loss.detach(),
            "losses/actor": self._actor_loss,
            "losses/qf_values": q.detach().mean(),
        }

    def _modules(self):
        return {
            "actor": self.actor,
            "actor_target": self.actor_target,
            "critic": self.critic,
            "critic_target": self.critic_target,
            "q_opt": self.q_opt,
            "actor_opt": self.actor_opt,
        }

    def policy_state(self):
        return {
            "kind": "deterministic",
            "hidden": list(self.config.actor_hidden),
            "state_dict": {k: v.detach().cpu() for k, v in self.actor.state_dict().items()},
        }
