"""``load_policy``: a trained actor as a plain deterministic function observation → action.

Policy files (``policy.pt``, written next to every run's checkpoint, and the shipped
``pretrained/sac_env_train.pt``) hold only the actor weights and what is needed to feed it:
``{"format": "smasv_mj.policy/1", "algo", "task", "obs_dim", "act_dim", "obs_keys",
"policy": {"kind", "hidden", "state_dict", ["obs_norm"]}, ...}``. A full training checkpoint
(``checkpoint.pt``) or a run folder works too.
"""

from __future__ import annotations

from collections.abc import Mapping
from pathlib import Path
from typing import Any

import numpy as np
import torch

from smasv_mj.agents.checkpoint import (
    CHECKPOINT_FORMAT,
    POLICY_FORMAT,
    CheckpointError,
    CheckpointNotFoundError,
    load_policy_file,
    newest_policy_source,
)
from smasv_mj.agents.networks import DeterministicActor, GaussianActor, SquashedGaussianActor

__all__ = [
    "CHECKPOINT_FORMAT",
    "POLICY_FORMAT",
    "ObservationMismatchError",
    "Policy",
    "load_policy",
    "PRETRAINED_PATH",
]

PRETRAINED_DIR = Path(__file__).resolve().parent / "pretrained"
PRETRAINED_FILES = {
    "pretrained": "sac_env_train_traffic.pt",
    "pretrained-static": "sac_env_train.pt",
}
"""Shipped policies by name: ``pretrained`` is the one trained with traffic (ships and
obstacles), ``pretrained-static`` the earlier one that never met a ship."""
PRETRAINED_PATH = PRETRAINED_DIR / PRETRAINED_FILES["pretrained"]

_ACTORS = {
    "squashed_gaussian": SquashedGaussianActor,
    "deterministic": DeterministicActor,
    "gaussian": GaussianActor,
}


class ObservationMismatchError(CheckpointError, KeyError):
    """A policy file that reads observation channels (or a size) the task does not give; a
    :class:`CheckpointError` naming the file (and a ``KeyError``, as the missing-key case was)."""

    __str__ = BaseException.__str__  # the message itself, not KeyError's quoted repr


class Policy:
    """Deterministic policy: ``policy(obs) -> np.ndarray`` of shape (act_dim,) in [-1, 1].

    ``obs`` is a flat array of ``obs_dim`` numbers, or a mapping (a dm_env observation
    OrderedDict): its entries are flattened and concatenated in ``obs_keys`` order, the order
    recorded from the training environment; when the training environment recorded none, in
    the mapping's own order (what ``dm_control.rl.control.flatten_observation`` does).
    """

    def __init__(
        self, meta: dict[str, Any], gate=None, manoeuvre=None, ship_free=None, open_water=None
    ):
        self.source = "policy"
        """What errors name: the file ``load_policy`` read it from."""
        p = meta["policy"]
        kind = p["kind"]
        if kind not in _ACTORS:
            raise ValueError(f"unknown policy kind {kind!r} in policy file")
        self.algo = meta.get("algo", "")
        self.task = meta.get("task", "")
        self.obs_dim = int(meta["obs_dim"])
        self.act_dim = int(meta["act_dim"])
        self.obs_keys = list(meta["obs_keys"]) if meta.get("obs_keys") else None
        self.actor = _ACTORS[kind](self.obs_dim, self.act_dim, tuple(p["hidden"]))
        self.actor.load_state_dict(p["state_dict"])
        self.actor.eval().requires_grad_(False)
        norm = p.get("obs_norm")
        self._norm = (
            (norm["mean"].float(), norm["std"].float(), float(norm["clip"])) if norm else None
        )
        self.meta = {k: v for k, v in meta.items() if k != "policy"}
        if isinstance(self.meta.get("ship_free_policy"), dict):  # its weights: not metadata
            entry = self.meta["ship_free_policy"]
            self.meta["ship_free_policy"] = {k: v for k, v in entry.items() if k != "policy"}
        from smasv_mj.agents.stand_on_gate import gate_for

        # Rule 17(a)(i) in front of the actor where the file asks for it (agents.stand_on_gate);
        # ``gate``: the one load_policy already built from the same metadata.
        self.gate = gate if gate is not None else gate_for(meta)
        from smasv_mj.agents.rule_17_manoeuvre import manoeuvre_for

        # Rule 17(a)(ii)/(b): the stand-on ship's planned manoeuvre (agents.rule_17_manoeuvre);
        # stateful, so one per ship (fresh) and reset between episodes (reset).
        self.manoeuvre = manoeuvre if manoeuvre is not None else manoeuvre_for(meta)
        from smasv_mj.agents.ship_free_actor import ship_free_for

        # Where the actor would be fed no ship, the static-obstacle actor steers
        # (agents.ship_free_actor).
        self.ship_free = ship_free if ship_free is not None else ship_free_for(meta)
        from smasv_mj.agents.open_water import open_water_for

        # Where that actor would steer and the lidar sees nothing in radar range, the
        # track-keeping autopilot steers (agents.open_water).
        self.open_water = open_water if open_water is not None else open_water_for(meta)

    def reset(self) -> None:
        """Start of an episode: forget any Rule 17 manoeuvre under way and how long the water
        has been open (no-op without those layers)."""
        if self.manoeuvre is not None:
            self.manoeuvre.reset()
        if self.open_water is not None:
            self.open_water.reset()

    def fresh(self) -> Policy:
        """This policy for another ship: the same actors, stateful layers with no state."""
        if self.manoeuvre is None and self.open_water is None:
            return self
        import copy

        other = copy.copy(self)
        if self.manoeuvre is not None:
            other.manoeuvre = self.manoeuvre.fresh()
        if self.open_water is not None:
            other.open_water = self.open_water.fresh()
        return other

    def flatten(self, obs) -> np.ndarray:
        if isinstance(obs, Mapping):
            keys = self.obs_keys if self.obs_keys is not None else list(obs.keys())
            missing = [k for k in keys if k not in obs]
            if missing:
                raise ObservationMismatchError(
                    f"{self.source}: observation lacks key(s) {missing}; policy expects {keys} "
                    f"(the task gives {list(obs.keys())})"
                )
            flat = np.concatenate([np.asarray(obs[k], np.float32).ravel() for k in keys])
        else:
            flat = np.asarray(obs, np.float32).ravel()
        if flat.shape[0] != self.obs_dim:
            raise ObservationMismatchError(
                f"{self.source}: observation has {flat.shape[0]} numbers, the policy expects "
                f"{self.obs_dim} (obs_dim): it was trained on another task's observation"
            )
        return flat

    def adapted_to(self, env):
        """This policy as a callable on ``env``'s flat observations: when the env flattens
        more channels than the policy reads (e.g. the ``traffic`` channel for a policy
        trained without ships), only the policy's keys are passed on, in its order."""
        keys = getattr(getattr(env, "unwrapped", env), "observation_keys", None)
        sizes = getattr(getattr(env, "unwrapped", env), "observation_sizes", None)
        if self.obs_keys is None or keys is None or sizes is None or list(keys) == self.obs_keys:
            return self
        from smasv_mj.agents.stand_on_gate import entry_index

        try:
            index = entry_index(keys, sizes, self.obs_keys)
        except KeyError as exc:
            raise ObservationMismatchError(
                f"{self.source}: observation lacks key(s) {exc.args[0]}; policy expects "
                f"{self.obs_keys} (the task gives {list(keys)})"
            ) from None
        policy = self

        class _Adapted:
            meta = policy.meta

            def __call__(self, obs):
                return policy(np.asarray(obs, np.float32).ravel()[index])

            def reset(self):
                policy.reset()

        return _Adapted()

    def __call__(self, obs) -> np.ndarray:
        flat = self.flatten(obs)
        stand_on = acts = None
        if self.open_water is not None:
            self.open_water.update(flat)  # every step, whoever steers
        if self.manoeuvre is not None:
            rudder = self.manoeuvre(flat)
            if rudder is not None:
                return rudder
            # The same teacher reading (None: not read this step).
            stand_on, acts = self.manoeuvre.stand_on, self.manoeuvre.acts
        if self.gate is not None:
            flat = self.gate(flat, stand_on=stand_on)
        if self.ship_free is not None:
            if self.ship_free.steers(flat, acts):
                if self.open_water is not None:
                    action = self.open_water(flat)
                    if action is not None:
                        return action
                return self.ship_free.act(flat)
        elif self.open_water is not None and not self.open_water.sees_ship(flat):
            action = self.open_water(flat)
            if action is not None:
                return action
        x = torch.from_numpy(flat).reshape(1, -1)
        with torch.inference_mode():
            if self._norm is not None:
                mean, std, clip = self._norm
                x = ((x - mean) / std).clamp(-clip, clip)
            a = self.actor.deterministic(x)
        return a[0].numpy().clip(-1.0, 1.0)


def policy_meta_from_checkpoint(ckpt: dict[str, Any]) -> dict[str, Any]:
    meta = {
        "format": POLICY_FORMAT,
        "algo": ckpt["algo"],
        "task": ckpt["run_config"]["task"],
        "obs_dim": ckpt["obs_dim"],
        "act_dim": ckpt["act_dim"],
        "obs_keys": ckpt.get("obs_keys"),
        "global_step": ckpt["counters"]["global_step"],
        "episodes": ckpt["counters"]["episodes"],
        "policy": ckpt["policy"],
    }
    if ckpt["run_config"].get("stand_on_gate"):  # the run acted through it: so does its policy
        meta["stand_on_gate"] = True
        meta["obs_sizes"] = list(ckpt["obs_sizes"])
    return meta


def resolve_policy_path(source: str | Path) -> Path:
    """The file ``source`` names: a shipped policy's name (:data:`PRETRAINED_FILES`), a file,
    or a run folder (its newer of ``policy.pt`` and ``checkpoint.pt`` by the step they record).

    Raises:
        CheckpointNotFoundError: nothing there (also a ``FileNotFoundError``).
    """
    if str(source) in PRETRAINED_FILES:
        path = PRETRAINED_DIR / PRETRAINED_FILES[str(source)]
        if not path.exists():
            raise CheckpointNotFoundError(
                f"no pretrained policy at {path}. Train one with "
                "`python -m smasv_mj.train --algo sac --task env_train` and load its "
                "run folder (runs/<task>__sac__<seed>__<time>) or its policy.pt instead."
            )
    else:
        path = Path(source)
        if path.is_dir():
            path = newest_policy_source(path)
        elif not path.exists():
            raise CheckpointNotFoundError(f"{source}: no such policy file")
    return path


def read_for_copy(sources, out: str | Path) -> list[tuple[Path, dict]]:
    """``(path, content)`` of each policy file ``sources`` names (:func:`resolve_policy_path`),
    read and checked, for a command that writes a copy at ``out``; ``out`` checked too
    (:func:`~smasv_mj.agents.checkpoint.output_problem`: not a folder, not one of the sources).

    Raises:
        CheckpointError: a source missing or damaged, or ``out`` unusable; the message names it.
    """
    from smasv_mj.agents.checkpoint import output_problem

    read = []
    for source in sources:
        path = resolve_policy_path(source)
        read.append((path, load_policy_file(path)))
    problem = output_problem(out, [path for path, _ in read])
    if problem:
        raise CheckpointError(problem)
    return read


def load_policy(source: str | Path = "pretrained") -> Policy:
    """The deterministic policy of ``source``: ``"pretrained"`` (the shipped SAC policy for
    ``env_train``), a policy file, a checkpoint file, or a run folder (its newer of
    ``policy.pt`` and ``checkpoint.pt`` by the step they record).

    Raises:
        CheckpointNotFoundError: nothing at ``source`` (also a ``FileNotFoundError``).
        CheckpointError: a damaged, inconsistent or non-finite file, naming it.
    """
    path = resolve_policy_path(source)
    meta = load_policy_file(path)
    from smasv_mj.agents.open_water import open_water_for
    from smasv_mj.agents.rule_17_manoeuvre import manoeuvre_for
    from smasv_mj.agents.ship_free_actor import ship_free_for
    from smasv_mj.agents.stand_on_gate import gate_for

    try:  # a damaged gate, manoeuvre, ship-free or autopilot entry: an error naming the file
        gate = gate_for(meta, str(path))
        manoeuvre = manoeuvre_for(meta, str(path))
        ship_free = ship_free_for(meta, str(path))
        open_water = open_water_for(meta, str(path))
    except ValueError as exc:
        raise CheckpointError(str(exc)) from None
    try:
        policy = Policy(
            meta, gate=gate, manoeuvre=manoeuvre, ship_free=ship_free, open_water=open_water
        )
    except (ValueError, RuntimeError, KeyError, TypeError) as exc:
        # load_state_dict: missing or misshapen weights for the recorded actor.
        detail = str(exc).splitlines()[0][:300] if str(exc) else type(exc).__name__
        raise CheckpointError(
            f"{path}: the weights do not fit the recorded actor: {detail}"
        ) from None
    policy.source = str(path)
    return policy
