"""Rule 17(a)(i) in front of a policy: where the own ship stands on, it sees no ship.

Rule 17(a)(i): where one of two vessels is to keep out of the way, the other shall keep her
course and speed. A learned policy that sees the ship it stands on for reacts to it (its lidar
returns, its ``traffic`` row), and SAC's critic, which prices every close pass, pulls it off its
course long before the Rules allow: trained with ships, the shipped policies held the stand-on
course in about a third of the COLREG battery's stand-on encounters, however the actor's loss
was weighted. The gate makes the rule structural instead of learned: it transforms the
observation, not the action. In the states where the COLREGs teacher's reading
(:meth:`smasv_mj.tasks.colregs_teacher.ColregsTeacher.stand_on`: risk with a ship that must keep
out of the own ship's way, Rule 17(a)(ii) not yet reached, and no observed ship the own ship
must act for) says the own ship stands on, the policy is fed the same observation with the
observed ships left out (:meth:`~smasv_mj.tasks.colregs_teacher.ColregsTeacher.without_traffic`:
their traffic rows zeroed, the lidar beams that return from them reset to open water), so it
steers what it would steer with no ship there: what evaluation's stand-on hold measures against
the no-target twin. Everywhere else (no ship, a give-way duty, Rule 17(a)(ii) reached: the
give-way vessel has plainly not acted) the observation passes unchanged, and what the policy
does there is learned.

Where it acts: a policy file with ``"stand_on_gate": true`` (and the ``obs_sizes`` it needs)
applies it on every call (:class:`smasv_mj.agents.policy.Policy`), so every evaluation, video
and multi-ship run of that file keeps it; a training run with ``stand_on_gate = true``
(:class:`smasv_mj.agents.runner.RunConfig`) acts through it while exploring and evaluating, so
the critic learns from the episodes the gated policy sails, and writes it into its policy files.
``python -m smasv_mj.agents.stand_on_gate IN OUT`` writes a gated copy of an existing policy file;
with ``--rule-17-manoeuvre`` the copy also carries the Rule 17(a)(ii) manoeuvre
(:mod:`smasv_mj.agents.rule_17_manoeuvre`) that takes over where the gate opens for a ship the
own ship stood on for.
"""

from __future__ import annotations

import argparse
import sys
from collections.abc import Sequence
from pathlib import Path

import numpy as np

from smasv_mj.cli import command_line

GATE_KEY = "stand_on_gate"
"""Policy-file key: true when the file's actor is meant to be fed through the gate."""
SIZES_KEY = "obs_sizes"
"""Policy-file key: the sizes of ``obs_keys``' entries (the gate slices the flat vector)."""
REQUIRED_KEYS = ("target", "velocity", "lidar", "traffic")
"""Observation entries the gate reads (the teacher's geometry, and the beams it resets)."""
HOLD_KEY = "overtaken_hold"
"""Policy-file key: the teacher's Rule 13(d) reading its layers use
(:data:`smasv_mj.tasks.colregs_teacher.OVERTAKEN_HOLDS`)."""


def checked_layout(keys, sizes, required, what: str) -> tuple[list[str], list[int]]:
    """``(keys, sizes)`` as lists, checked: as many sizes as keys, and every ``required`` key
    there (ValueError naming ``what`` otherwise)."""
    keys, sizes = [str(k) for k in keys], [int(n) for n in sizes]
    if len(keys) != len(sizes):
        raise ValueError(f"{len(keys)} observation keys but {len(sizes)} sizes")
    missing = [k for k in required if k not in keys]
    if missing:
        raise ValueError(
            f"{what} needs the observation entries {list(required)}; missing {missing} "
            f"(keys {keys})"
        )
    return keys, sizes


def entry_index(keys: Sequence[str], sizes: Sequence[int], wanted: Sequence[str]) -> np.ndarray:
    """The positions in a flat observation laid out as ``keys`` / ``sizes`` of the entries
    ``wanted``, in that order (what a policy that reads fewer entries is fed).

    Raises:
        KeyError: some of ``wanted`` are not in ``keys`` (the message lists them).
    """
    offsets, pos = {}, 0
    for k, n in zip(keys, sizes, strict=True):
        offsets[k] = (pos, int(n))
        pos += int(n)
    missing = [k for k in wanted if k not in offsets]
    if missing:
        raise KeyError(missing)
    parts = [np.arange(offsets[k][0], sum(offsets[k])) for k in wanted]
    return np.concatenate(parts) if parts else np.zeros(0, dtype=int)


class StandOnGate:
    """``gate(obs) -> obs'``: a flat observation (or an (N, obs_dim) batch) with the observed
    ships left out where the own ship stands on (module docstring), unchanged elsewhere.

    Raises:
        ValueError: ``keys`` lacks one of :data:`REQUIRED_KEYS`, or ``sizes`` does not match.
    """

    def __init__(self, keys: Sequence[str], sizes: Sequence[int], overtaken_hold: str = "beam"):
        from smasv_mj.tasks.colregs_teacher import ColregsTeacher

        keys, sizes = checked_layout(keys, sizes, REQUIRED_KEYS, "the stand-on gate")
        # Rule 13(d)'s reading: a ship coming up from abaft the beam stays an overtaking ship
        # (the own ship stands on for it) after the own ship has turned.
        self.teacher = ColregsTeacher(
            keys, sizes, rules_13d_17b=True, overtaken_hold=overtaken_hold
        )
        self.obs_dim = int(sum(sizes))

    def mask(self, obs) -> np.ndarray:
        """``(N,)`` bool: the rows of ``obs`` in which the own ship stands on."""
        return self.teacher.stand_on(np.atleast_2d(np.asarray(obs, dtype=np.float64)))

    def __call__(self, obs, stand_on=None) -> np.ndarray:
        """``stand_on``: the :meth:`mask` of ``obs`` where the caller has it already (the
        Rule 17 layer reads the same teacher reading each step), else it is computed."""
        x = np.asarray(obs)
        batch = np.atleast_2d(x)
        if batch.shape[-1] != self.obs_dim:
            raise ValueError(
                f"the stand-on gate expects {self.obs_dim} numbers, got {batch.shape[-1]}"
            )
        rows = self.mask(batch) if stand_on is None else np.atleast_1d(np.asarray(stand_on, bool))
        if not rows.any():
            return x
        out = np.array(batch, dtype=x.dtype if x.dtype.kind == "f" else np.float64)
        out[rows] = self.teacher.without_traffic(batch[rows]).astype(out.dtype)
        return out if x.ndim > 1 else out[0]


def layer_from_meta(meta: dict, key: str, make, where: str = "policy file"):
    """``make(obs_keys, obs_sizes)`` where the policy-file metadata ``meta`` sets ``key`` true
    (None where it is absent or false): what the gate and the Rule 17 manoeuvre share.

    Raises:
        ValueError: the entry is not a bool, ``obs_keys`` / ``obs_sizes`` are missing or do not
            fit ``obs_dim``, or ``make`` refuses them; the message names ``where``.
    """
    on = meta.get(key, False)
    if not isinstance(on, bool):
        raise ValueError(f"{where}: {key} must be true or false, got {on!r}")
    if not on:
        return None
    keys, sizes = meta.get("obs_keys"), meta.get(SIZES_KEY)
    if not keys or not sizes:
        raise ValueError(f"{where}: {key} is true but obs_keys / {SIZES_KEY} are missing")
    if sum(int(n) for n in sizes) != int(meta["obs_dim"]):
        raise ValueError(
            f"{where}: {SIZES_KEY} {list(sizes)} add up to {sum(int(n) for n in sizes)}, "
            f"not obs_dim {meta['obs_dim']}"
        )
    try:
        return make(keys, sizes)
    except ValueError as exc:
        raise ValueError(f"{where}: {exc}") from None


def teacher_options(meta: dict, where: str = "policy file") -> dict:
    """The COLREGs-teacher options a policy file's layers read with (``overtaken_hold``,
    :data:`smasv_mj.tasks.colregs_teacher.OVERTAKEN_HOLDS`; absent: ``"beam"``, the reading
    every shipped actor was trained with), as keyword arguments.

    Raises:
        ValueError: an unknown value; the message names ``where``.
    """
    from smasv_mj.tasks.colregs_teacher import OVERTAKEN_HOLDS

    hold = meta.get(HOLD_KEY, "beam")
    if hold not in OVERTAKEN_HOLDS:
        raise ValueError(
            f"{where}: {HOLD_KEY} must be one of {list(OVERTAKEN_HOLDS)}, got {hold!r}"
        )
    return {"overtaken_hold": hold}


def gate_for(meta: dict, where: str = "policy file") -> StandOnGate | None:
    """The gate a policy file's metadata asks for (None when ``stand_on_gate`` is absent or
    false; errors as :func:`layer_from_meta` and :func:`teacher_options`)."""
    opts = teacher_options(meta, where)
    return layer_from_meta(meta, GATE_KEY, lambda k, s: StandOnGate(k, s, **opts), where)


@command_line
def main(argv: Sequence[str] | None = None) -> int:
    """``python -m smasv_mj.agents.stand_on_gate IN OUT [--task T] [--rule-17-manoeuvre]``: a
    gated copy of IN (with the Rule 17(a)(ii) manoeuvre layer too)."""
    from smasv_mj.agents.checkpoint import CheckpointError, save_checked
    from smasv_mj.agents.envs import make_env, observation_keys
    from smasv_mj.agents.policy import read_for_copy
    from smasv_mj.agents.rule_17_manoeuvre import (
        GIVE_WAY_PLAN_KEY,
        MANOEUVRE_KEY,
        manoeuvre_for,
    )

    ap = argparse.ArgumentParser(
        prog="python -m smasv_mj.agents.stand_on_gate", description=main.__doc__
    )
    ap.add_argument("source", help="a policy file (policy.pt, a snapshot, a run folder or a name)")
    ap.add_argument("out", type=Path, help="where to write the gated copy")
    ap.add_argument(
        "--task",
        default=None,
        help="task whose observation layout the file was trained on (default: the file's task)",
    )
    ap.add_argument(
        "--rule-17-manoeuvre",
        action="store_true",
        help="also plan and hold the stand-on ship's own manoeuvre once Rule 17(a)(ii) is "
        "reached (smasv_mj.agents.rule_17_manoeuvre)",
    )
    ap.add_argument(
        "--overtaken-hold",
        choices=["beam", "rule-13b"],
        default=None,
        help="the teacher's Rule 13(d) reading the layers use: hold a gaining ship as overtaking "
        "anywhere abaft the beam (beam, the default) or only more than 22.5 deg abaft it "
        "(rule-13b); smasv_mj.tasks.colregs_teacher.OVERTAKEN_HOLDS",
    )
    ap.add_argument(
        "--give-way-plan",
        action="store_true",
        help="with --rule-17-manoeuvre: the layer also plans the give-way turn in a head-on or "
        "crossing situation where the learned one falls short (smasv_mj.agents.rule_17_manoeuvre)",
    )
    args = ap.parse_args(argv)
    if args.give_way_plan and not args.rule_17_manoeuvre:
        ap.error("--give-way-plan needs --rule-17-manoeuvre")
    try:
        ((_, meta),) = read_for_copy([args.source], args.out)
    except CheckpointError as exc:
        print(f"error: {exc}", file=sys.stderr)
        return 2
    lacking = [k for k in REQUIRED_KEYS if k not in (meta.get("obs_keys") or REQUIRED_KEYS)]
    if lacking:
        print(
            f"error: {args.source}: the policy has no {lacking} input (it never saw ships): "
            "nothing to gate",
            file=sys.stderr,
        )
        return 2
    task = args.task or meta.get("task")
    env = make_env(task, seed=0)
    keys = observation_keys(env)
    sizes = [int(n) for n in env.unwrapped.observation_sizes]
    if meta.get("obs_keys") and list(meta["obs_keys"]) != list(keys):
        print(
            f"error: {args.source}: its observation keys {meta['obs_keys']} are not task "
            f"{task!r}'s {keys}",
            file=sys.stderr,
        )
        return 2
    out = {**meta, GATE_KEY: True, SIZES_KEY: sizes, "obs_keys": list(keys)}
    if args.rule_17_manoeuvre:
        out[MANOEUVRE_KEY] = True
    if args.give_way_plan:
        out[GIVE_WAY_PLAN_KEY] = True
    if args.overtaken_hold is not None:
        out[HOLD_KEY] = args.overtaken_hold.replace("-", "_")
    try:
        gate_for(out, str(args.source))
        manoeuvre_for(out, str(args.source))
        from smasv_mj.agents.ship_free_actor import ship_free_for

        ship_free_for(out, str(args.source))
    except ValueError as exc:
        print(f"error: {exc}", file=sys.stderr)
        return 2
    args.out.parent.mkdir(parents=True, exist_ok=True)
    save_checked(out, args.out)
    extra = " and the Rule 17(a)(ii) manoeuvre" if out.get(MANOEUVRE_KEY) else ""
    print(f"wrote {args.out}: {args.source} behind the Rule 17(a)(i) stand-on gate{extra}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
