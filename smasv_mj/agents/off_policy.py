"""What SAC and DDPG share: the replay memory, random warm-up, the observe → update cycle,
the common settings and their validation, and Polyak averaging (after Stable-Baselines3's
``OffPolicyAlgorithm``).

A subclass builds its networks in ``__init__`` after ``super().__init__`` (``Agent`` seeds
torch's global generator with the run's seed, so the initial weights depend on the seed alone),
acts after the warm-up in ``_explore`` and learns in ``update(obs, act, rew, next_obs,
discount)``, which returns its losses by name (TensorBoard tags). Its target is
rew + discount·V(next_obs): with ``n_step`` = n the memory holds n-step transitions (Sutton &
Barto 2018 §7.1; Hessel et al. 2018), rew the γ-discounted sum of k ≤ n scaled rewards,
next_obs the state k steps on and discount = γ^k·(1 − terminated); n = 1 is the one-step target
r + γ(1 − terminated)·V(s').
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import numpy as np
import torch

from smasv_mj.agents.base import Agent
from smasv_mj.agents.buffer import NStepReturns, ReplayBuffer
from smasv_mj.agents.common import field, require, require_reward_scale, reward_scale_field


@dataclass
class OffPolicyConfig:
    """Settings of every replay-based agent; SACConfig and DDPGConfig add their own."""

    gamma: float = field(0.99, "discount factor γ (Table 3)")
    tau: float = field(0.005, "Polyak coefficient: target ← τ·online + (1−τ)·target")
    q_lr: float = field(3e-4, "learning rate of the critic(s) (Table 3 v_lr, q_soft_lr)")
    policy_lr: float = field(3e-4, "learning rate of the actor (Table 3 p_lr)")
    optimizer: str = field("adam", "'adam', or 'rmsprop' (with momentum, as the paper says)")
    rmsprop_momentum: float = field(0.9, "momentum of RMSprop when optimizer = 'rmsprop'")
    adam_beta1: float = field(0.9, "Adam's β1 (0.9: Adam's default; CrossQ uses 0.5)")
    actor_hidden: tuple[int, ...] = field((256, 256), "actor hidden layer widths (paper 2×256)")
    critic_hidden: tuple[int, ...] = field(
        (256, 256, 256, 256), "hidden layer widths of each critic (paper 4×256)"
    )
    batch_size: int = field(256, "minibatch size of each update")
    buffer_size: int = field(1_000_000, "replay memory capacity, in transitions")
    learning_starts: int = field(5000, "uniformly random warm-up steps before learning")
    updates_per_step: int = field(1, "gradient updates per environment step")
    update_every: int = field(
        1,
        "environment steps per round of updates_per_step updates: 2 halves the update-to-data "
        "ratio, so more episodes are seen per hour of learner time (1: the paper's one per step)",
    )
    policy_frequency: int = field(1, "actor update every this many critic updates")
    n_step: int = field(
        1,
        "rewards summed per stored transition (n-step returns): the target is "
        "Σ_{i<k} γ^i r_i + γ^k V(s_k), k = n or fewer where the episode ends, without the "
        "V term after a termination (1: the paper's one-step target)",
    )
    reward_scale: float = reward_scale_field()

    def validate(self) -> None:
        require(0.0 < self.gamma <= 1.0, f"gamma must be in (0, 1], got {self.gamma}")
        require(0.0 < self.tau <= 1.0, f"tau must be in (0, 1], got {self.tau}")
        for name in ("q_lr", "policy_lr"):
            require(getattr(self, name) > 0, f"{name} must be > 0, got {getattr(self, name)}")
        require(self.optimizer in ("adam", "rmsprop"), "optimizer must be 'adam' or 'rmsprop'")
        require(0.0 <= self.rmsprop_momentum < 1.0, "rmsprop_momentum must be in [0, 1)")
        require(0.0 <= self.adam_beta1 < 1.0, f"adam_beta1 must be in [0, 1): {self.adam_beta1}")
        require(all(w > 0 for w in self.actor_hidden), "actor_hidden widths must be > 0")
        require(
            len(self.critic_hidden) > 0 and all(w > 0 for w in self.critic_hidden),
            "critic_hidden needs at least one width > 0",
        )
        require(self.batch_size > 0, "batch_size must be > 0")
        require(self.buffer_size >= self.batch_size, "buffer_size must be >= batch_size")
        require(self.learning_starts >= 0, "learning_starts must be >= 0")
        require(self.updates_per_step >= 1, "updates_per_step must be >= 1")
        require(self.update_every >= 1, "update_every must be >= 1")
        require(self.policy_frequency >= 1, "policy_frequency must be >= 1")
        require(self.n_step >= 1, f"n_step must be >= 1 (1: one-step returns), got {self.n_step}")
        require_reward_scale(self.reward_scale)


def polyak_update(target: list[torch.Tensor], online: list[torch.Tensor], tau: float) -> None:
    """target ← τ·online + (1−τ)·target, tensor by tensor, outside autograd."""
    with torch.no_grad():
        for t, o in zip(target, online, strict=True):
            t.lerp_(o, tau)


class OffPolicyAgent(Agent):
    config: OffPolicyConfig

    def __init__(self, obs_dim, act_dim, config: OffPolicyConfig, device, seed: int):
        super().__init__(obs_dim, act_dim, config, device, seed)
        self.buffer = ReplayBuffer(obs_dim, act_dim, config.buffer_size)
        self.nstep = NStepReturns(config.n_step, config.gamma)

    # --- acting -----------------------------------------------------------------------------
    def explore(self, obs: np.ndarray) -> np.ndarray:
        """Uniformly random actions for ``learning_starts`` steps, then the agent's own."""
        if self.env_steps < self.config.learning_starts:
            return self.rng.uniform(-1.0, 1.0, self.act_dim).astype(np.float32)
        return self._explore(obs)

    def _explore(self, obs: np.ndarray) -> np.ndarray:
        raise NotImplementedError

    # --- learning ---------------------------------------------------------------------------
    def observe(self, obs, action, reward, next_obs, terminated, truncated, stream: int = 0):
        """Store the transition (reward scaled; truncation is not termination) and, after the
        warm-up, run ``updates_per_step`` updates on uniform minibatches; their last losses.

        With ``n_step`` > 1 the memory gets the n-step transitions this one completes (the
        episode's last n − 1 when it ends); ``stream`` names the episode source where several
        interleave (collector workers), so that their episodes stay apart."""
        c = self.config
        for t in self.nstep.push(
            obs, action, reward * c.reward_scale, next_obs, terminated, truncated, stream
        ):
            self.buffer.add(*t)
        self.env_steps += 1
        if self.env_steps < c.learning_starts or len(self.buffer) < c.batch_size:
            return None
        if self.env_steps % c.update_every:
            return None
        for _ in range(c.updates_per_step):
            losses = self.update(*self.buffer.sample(self.rng, c.batch_size, self.device))
        return losses

    def interrupt_episode(self) -> None:
        """The loop abandons its episodes (after a resume): their pending n-step transitions
        go into the memory, truncated there (bootstrapping from the last observation)."""
        for t in self.nstep.flush():
            self.buffer.add(*t)

    def update(self, obs, act, rew, next_obs, discount) -> dict[str, torch.Tensor]:
        raise NotImplementedError

    # --- checkpoint -------------------------------------------------------------------------
    def _extra_state(self) -> dict[str, Any]:
        return {"buffer": self.buffer.state_dict(), "nstep": self.nstep.state_dict()}

    def _load_extra_state(self, state: dict[str, Any]) -> None:
        buffer = state["buffer"]
        if "discount" not in buffer:  # written before n-step returns: one-step, with term
            buffer = {**buffer, "discount": self.config.gamma * (1.0 - buffer["term"])}
        self.buffer.load_state_dict(buffer)
        self.nstep.load_state_dict(state.get("nstep", {"streams": []}))
