"""Agents: the paper's improved SAC and the AC / DDPG / PPO / improved-PPO baselines.

Public API:
- ``ALGOS``: name → (agent class, config dataclass), names ``sac``, ``ddpg``, ``ppo``,
  ``ppo-improved``, ``ac``.
- ``make_env(task, seed)``: the environment the trainers use (``smasv_mj.agents.envs``).
- ``load_policy("pretrained" | path) -> Policy``: a deterministic callable from an observation
  (flat array or dm_env OrderedDict) to an action in [-1, 1].
"""

from __future__ import annotations

from importlib import import_module

ALGO_NAMES = ("sac", "ddpg", "ppo", "ppo-improved", "ac")
"""The keys of ``ALGOS``, without importing torch (command-line choices)."""

# name -> module: imported on first use (PEP 562), so that a command line's --help, or a module
# that only needs ALGO_NAMES, does not import torch.
_LAZY = {
    "AC": "ac",
    "ACConfig": "ac",
    "DDPG": "ddpg",
    "DDPGConfig": "ddpg",
    "make_env": "envs",
    "PRETRAINED_PATH": "policy",
    "Policy": "policy",
    "load_policy": "policy",
    "PPO": "ppo",
    "PPOConfig": "ppo",
    "PPOImproved": "ppo",
    "PPOImprovedConfig": "ppo",
    "SAC": "sac",
    "SACConfig": "sac",
}
_ALGO_CLASSES = {
    "sac": ("SAC", "SACConfig"),
    "ddpg": ("DDPG", "DDPGConfig"),
    "ppo": ("PPO", "PPOConfig"),
    "ppo-improved": ("PPOImproved", "PPOImprovedConfig"),
    "ac": ("AC", "ACConfig"),
}


def __getattr__(name: str):
    if name == "ALGOS":
        value = {
            algo: (__getattr__(agent), __getattr__(config))
            for algo, (agent, config) in _ALGO_CLASSES.items()
        }
    elif name in _LAZY:
        value = getattr(import_module(f"smasv_mj.agents.{_LAZY[name]}"), name)
    else:
        raise AttributeError(f"module 'smasv_mj.agents' has no attribute {name!r}")
    globals()[name] = value
    return value


__all__ = [
    "ALGOS",
    "ALGO_NAMES",
    "AC",
    "ACConfig",
    "DDPG",
    "DDPGConfig",
    "PPO",
    "PPOConfig",
    "PPOImproved",
    "PPOImprovedConfig",
    "PRETRAINED_PATH",
    "Policy",
    "SAC",
    "SACConfig",
    "load_policy",
    "make_env",
]
