"""Start a new run's actor from a trained policy whose observation lacks some channels.

Network surgery on the first layer: the columns of the observation keys both share are
copied, the columns of keys the old policy never saw (e.g. the ``traffic`` channel) start at
zero weight, so the warm-started actor acts exactly as the old one did until learning moves
the new weights. The rest of the actor is copied as it is; the critic starts fresh (the new
task's reward differs), which is what ``SACConfig.actor_delay`` is for.
"""

from __future__ import annotations

import torch

from smasv_mj.agents.common import ConfigError
from smasv_mj.agents.policy import PRETRAINED_DIR, PRETRAINED_FILES

STATIC_POLICY = PRETRAINED_DIR / PRETRAINED_FILES["pretrained-static"]
"""The shipped static-obstacle policy (env_train, no ships)."""


def _key_sizes(env) -> list[tuple[str, int]]:
    u = env.unwrapped
    keys, sizes = getattr(u, "observation_keys", None), getattr(u, "observation_sizes", None)
    if keys is None or sizes is None:
        raise ConfigError("init_policy needs one of our tasks (its observation keys and sizes)")
    return list(zip(keys, sizes, strict=True))


def warm_start_actor(agent, source: str, env) -> dict:
    """Copy ``source``'s actor into ``agent.actor`` (and its averaged twin); returns what was
    mapped: ``{"copied": [...keys], "zero": [...keys]}``."""
    from smasv_mj.agents import load_policy

    policy = load_policy(source)
    if not hasattr(agent, "actor"):
        raise ConfigError(f"init_policy: algorithm {agent.name!r} has no actor to warm-start")
    keys_new = _key_sizes(env)
    sizes = dict(keys_new)
    old_keys = policy.obs_keys or [k for k, _ in keys_new]
    missing = [k for k in old_keys if k not in sizes]
    if missing:
        raise ConfigError(
            f"init_policy {source}: the task's observation lacks key(s) {missing} the policy reads"
        )
    if sum(sizes[k] for k in old_keys) != policy.obs_dim:
        raise ConfigError(
            f"init_policy {source}: its {policy.obs_dim} inputs do not match the task's sizes "
            f"of {old_keys}"
        )
    old_sd = policy.actor.state_dict()
    new_sd = agent.actor.state_dict()
    if set(old_sd) != set(new_sd) or any(
        old_sd[k].shape != new_sd[k].shape for k in old_sd if not k.endswith("0.weight")
    ):
        raise ConfigError(f"init_policy {source}: its actor's layers differ from this run's")
    first = next(k for k in new_sd if k.endswith("0.weight"))
    w_old, w_new = old_sd[first], torch.zeros_like(new_sd[first])
    old_offset = {}
    off = 0
    for k in old_keys:
        old_offset[k] = off
        off += sizes[k]
    col = 0
    copied, zero = [], []
    for k, n in keys_new:
        if k in old_offset:
            w_new[:, col : col + n] = w_old[:, old_offset[k] : old_offset[k] + n]
            copied.append(k)
        else:
            zero.append(k)
        col += n
    sd = {k: v.clone() for k, v in old_sd.items()}
    sd[first] = w_new
    agent.actor.load_state_dict(sd)
    if getattr(agent, "actor_avg", None) is not None:
        agent.actor_avg.load_state_dict(sd)
    return {"copied": copied, "zero": zero}
