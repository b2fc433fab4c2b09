"""The interface the training loop drives every algorithm through.

Per environment step the loop calls ``explore(obs)`` for an action, steps the environment, and
hands the transition to ``observe(...)``; the agent decides when to learn (every step for SAC,
DDPG and one-step AC, once per rollout for PPO) and returns the losses of that update by name
(TensorBoard tags such as ``losses/qf1``, scalar tensors), or None.
"""

from __future__ import annotations

from typing import Any

import numpy as np
import torch

from smasv_mj.agents.common import np_rng_state, set_np_rng_state


class Agent:
    name: str = ""

    def __init__(self, obs_dim: int, act_dim: int, config, device: torch.device, seed: int):
        self.obs_dim = int(obs_dim)
        self.act_dim = int(act_dim)
        self.config = config
        self.device = device
        self.seed = int(seed)
        # The agent's own numpy stream: warm-up actions, replay sampling, exploration noise.
        self.rng = np.random.default_rng(seed)
        # The agent's own torch stream for policy noise, so that two agents (or an agent and
        # the environment) never share torch's global generator.
        self.gen = torch.Generator(device=device)
        self.gen.manual_seed(seed)
        # The networks a subclass builds next draw their initial weights from torch's global
        # generator: seeded here, they depend on the seed alone.
        torch.manual_seed(seed)
        self.env_steps = 0  # transitions observed
        self.updates = 0  # gradient updates done

    # --- acting -----------------------------------------------------------------------------
    def _obs_tensor(self, obs: np.ndarray) -> torch.Tensor:
        return torch.as_tensor(np.asarray(obs, np.float32), device=self.device).reshape(1, -1)

    def act(self, obs: np.ndarray) -> np.ndarray:
        """Deterministic action for evaluation, in [-1, 1]."""
        with torch.inference_mode():
            a = self.policy_module().deterministic(self.normalize_obs(self._obs_tensor(obs)))
        return a[0].cpu().numpy()

    def explore(self, obs: np.ndarray) -> np.ndarray:
        raise NotImplementedError

    def observe(self, obs, action, reward, next_obs, terminated, truncated) -> dict | None:
        raise NotImplementedError

    def interrupt_episode(self) -> None:
        """The loop abandons the current episode (after a resume): on-policy agents close
        their rollout there; replay-based agents need nothing."""

    @staticmethod
    def loss_dict(losses: dict[str, torch.Tensor]) -> dict[str, float]:
        """The named losses (on one device) as floats, read in one transfer."""
        values = torch.stack([v.reshape(()) for v in losses.values()]).tolist()
        return dict(zip(losses, values, strict=True))

    def normalize_obs(self, obs: torch.Tensor) -> torch.Tensor:
        return obs

    # --- export / checkpoint ----------------------------------------------------------------
    def policy_module(self) -> torch.nn.Module:
        raise NotImplementedError

    def policy_state(self) -> dict[str, Any]:
        """What ``load_policy`` needs to rebuild the deterministic policy (small: no critics)."""
        raise NotImplementedError

    def _modules(self) -> dict[str, torch.nn.Module | torch.optim.Optimizer]:
        raise NotImplementedError

    def state_dict(self) -> dict[str, Any]:
        state = {name: m.state_dict() for name, m in self._modules().items()}
        state["rng"] = np_rng_state(self.rng)
        state["torch_gen"] = self.gen.get_state()
        state["env_steps"] = self.env_steps
        state["updates"] = self.updates
        state.update(self._extra_state())
        return state

    def load_state_dict(self, state: dict[str, Any]) -> None:
        for name, m in self._modules().items():
            m.load_state_dict(state[name])
        set_np_rng_state(self.rng, state["rng"])
        self.gen.set_state(state["torch_gen"])
        self.env_steps = int(state["env_steps"])
        self.updates = int(state["updates"])
        self._load_extra_state(state)

    def _extra_state(self) -> dict[str, Any]:
        return {}

    def _load_extra_state(self, state: dict[str, Any]) -> None:
        pass

    def parameters_finite(self) -> bool:
        for m in self._modules().values():
            if isinstance(m, torch.nn.Module):
                for p in m.parameters():
                    if not torch.isfinite(p).all():
                        return False
        return True
