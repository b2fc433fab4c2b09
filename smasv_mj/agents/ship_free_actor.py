"""Where the actor is fed no ship, the static-obstacle actor steers.

Fine-tuned with traffic, the shipped actors lost some of what they knew among the charted and
unknown obstacles alone: ``pretrained-static`` reaches 98 % of ``env_train``'s 100 held-out
episodes, the actors fine-tuned from it with ships 93-95 %. Those states, with no ship in view,
are the ones the static actor was trained on and the ship-trained actor was trained away from.
A policy file with a ``"ship_free_policy"`` entry (a whole policy file's metadata: the static
actor, its ``obs_keys`` a subset of the file's) is two actors and a switch in front of them: in
every state in which the observation the actor would be fed (after the stand-on gate,
:mod:`smasv_mj.agents.stand_on_gate`) shows no ship (every ``traffic`` row's *present* flag
off: none inside radar range, or the only ones there are ships the own ship stands on for and
the gate has left out), the static actor steers, fed the entries it knows; in every other state
the ship-trained actor does, and the Rule 17(a)(ii) layer
(:mod:`smasv_mj.agents.rule_17_manoeuvre`) before both. What the ship-trained actor learned
(giving way, Rule 17(a)(ii) before the layer takes over) is used wherever a ship is in view; what
the static one learned, wherever none is.

With ``"ship_free_when": "no_threat"`` the static actor steers in more states: wherever the
fed observation shows no ship *the Rules ask the own ship to act for*: the COLREGs teacher's
reading (:class:`~smasv_mj.tasks.colregs_teacher.ColregsTeacher`, lidar-aware as the Rule 17
layer's) has no threat (risk judged on the route's course with a ship to give way to, or one
stood on for past Rule 17(a)(ii)). Ships at no risk are then seen by the static actor only as
lidar returns, and it takes the ship back to the route once the teacher, judging on the route,
predicts that course clear. The default, ``"no_ship"``, is the narrower switch above. Why the
wider one: with the narrower, every ``env_train_traffic`` collision on an exploration stream was
with an unknown obstacle or land while a ship the teacher did not act for was in view, in
episodes whose no-ship twin (the static actor alone) arrives; the shipped ``pretrained`` carries
the wider switch (docs/selection_rule17f.md).

The switch reads only the observation (no state): the same observation always gets the same
action, and the no-target twin the COLREG battery measures manoeuvres against is the static
actor's track. ``python -m smasv_mj.agents.ship_free_actor IN STATIC OUT [--when no-threat]``
writes a copy of policy file IN with STATIC's actor as its ship-free actor.
"""

from __future__ import annotations

import argparse
import sys
from collections.abc import Sequence
from pathlib import Path

import numpy as np

from smasv_mj.cli import command_line

SHIP_FREE_KEY = "ship_free_policy"
"""Policy-file key: the metadata of the policy that steers where the actor is fed no ship."""
WHEN_KEY = "ship_free_when"
"""Policy-file key: where the ship-free actor steers, one of :data:`WHEN`."""
WHEN = ("no_ship", "no_threat")
"""No ship in the fed observation (the default); or no ship the teacher acts for."""
_NESTED_KEYS = (
    "stand_on_gate",
    "rule_17_manoeuvre",
    SHIP_FREE_KEY,
    WHEN_KEY,
    "open_water_autopilot",
)
"""Entries a ship-free policy may not carry itself: it sees no ship, so nothing to gate."""


class ShipFreeActor:
    """``actor(flat) -> action or None``: the static policy's action where ``flat`` (the
    observation the ship-trained actor would be fed, in ``keys`` order) shows no ship (with
    ``when="no_threat"``: no ship the teacher acts for), else None.

    Raises:
        ValueError: ``keys`` has no ``traffic`` entry, the static policy reads an entry
            ``keys`` lacks, or ``when`` is not one of :data:`WHEN`.
    """

    def __init__(
        self,
        policy,
        keys: Sequence[str],
        sizes: Sequence[int],
        when: str = "no_ship",
        overtaken_hold: str = "beam",
    ):
        if when not in WHEN:
            raise ValueError(f"{WHEN_KEY} must be one of {list(WHEN)}, got {when!r}")
        self.when = when
        from smasv_mj.agents.stand_on_gate import checked_layout, entry_index
        from smasv_mj.tasks.navigation import TRAFFIC_FEATURES, TRAFFIC_SLOTS_OBSERVED

        keys, sizes = checked_layout(keys, sizes, ("traffic",), "the ship-free actor")
        traffic = entry_index(keys, sizes, ["traffic"])
        if traffic.size != TRAFFIC_SLOTS_OBSERVED * TRAFFIC_FEATURES:
            raise ValueError(
                f"the traffic entry has {traffic.size} numbers, expected "
                f"{TRAFFIC_SLOTS_OBSERVED} x {TRAFFIC_FEATURES}"
            )
        self._present = traffic[::TRAFFIC_FEATURES]  # each row's first feature: present
        wanted = policy.obs_keys
        if wanted is None:
            raise ValueError("the ship-free policy records no obs_keys")
        try:
            self._index = entry_index(keys, sizes, wanted)
        except KeyError as exc:
            raise ValueError(
                f"the ship-free policy reads {exc.args[0]}, which the file's observation "
                f"{keys} lacks"
            ) from None
        self.policy = policy
        if self._index.size != policy.obs_dim:
            raise ValueError(
                f"the ship-free policy's entries {wanted} give {self._index.size} numbers in "
                f"this layout, it expects {policy.obs_dim}"
            )
        self.teacher = None
        if when == "no_threat":
            from smasv_mj.agents.rule_17_manoeuvre import layer_teacher

            self.teacher = layer_teacher(keys, sizes, overtaken_hold)

    def sees_ship(self, flat: np.ndarray) -> bool:
        """True where some traffic row of ``flat`` is present (its first feature > 0.5)."""
        return bool((flat[self._present] > 0.5).any())

    def steers(self, flat: np.ndarray, acts: bool | None = None) -> bool:
        """Whether the static actor steers on ``flat`` (the switch of the module docstring).
        ``acts``: whether the teacher acts on this observation, where the caller has read it
        already (the Rule 17 layer reads it each step); else it is read here if needed."""
        if not self.sees_ship(flat):
            return True
        if self.teacher is None:
            return False
        if acts is None:
            acts = bool(self.teacher.label(np.asarray(flat, np.float64)[None])[1][0])
        return not acts

    def act(self, flat: np.ndarray) -> np.ndarray:
        """The static actor's action on ``flat``, fed the entries it knows."""
        return self.policy(flat[self._index])

    def __call__(self, flat: np.ndarray, acts: bool | None = None) -> np.ndarray | None:
        """The static actor's action where it :meth:`steers`, else None."""
        return self.act(flat) if self.steers(flat, acts) else None


def ship_free_for(meta: dict, where: str = "policy file") -> ShipFreeActor | None:
    """The ship-free actor a policy file's metadata asks for (None without the entry).

    Raises:
        ValueError: the entry is not a policy's metadata (damaged weights, another format), it
            carries a gate / layer / ship-free entry of its own, or it does not fit the file's
            observation layout; the message names ``where``.
    """
    entry = meta.get(SHIP_FREE_KEY)
    if entry is None:
        return None
    from smasv_mj.agents.checkpoint import CheckpointError, check_policy_meta
    from smasv_mj.agents.policy import Policy
    from smasv_mj.agents.stand_on_gate import SIZES_KEY

    if not isinstance(entry, dict):
        raise ValueError(f"{where}: {SHIP_FREE_KEY} must be a policy's metadata, got {entry!r}")
    try:
        check_policy_meta(f"{where} [{SHIP_FREE_KEY}]", entry)
    except CheckpointError as exc:
        raise ValueError(str(exc)) from None
    nested = [k for k in _NESTED_KEYS if entry.get(k)]
    if nested:
        raise ValueError(f"{where}: its {SHIP_FREE_KEY} carries {nested} itself")
    keys, sizes = meta.get("obs_keys"), meta.get(SIZES_KEY)
    if not keys or not sizes:
        raise ValueError(f"{where}: {SHIP_FREE_KEY} is set but obs_keys / {SIZES_KEY} are missing")
    when = meta.get(WHEN_KEY, "no_ship")
    if when not in WHEN:
        raise ValueError(f"{where}: {WHEN_KEY} must be one of {list(WHEN)}, got {when!r}")
    from smasv_mj.agents.stand_on_gate import teacher_options

    opts = teacher_options(meta, where)
    try:
        return ShipFreeActor(Policy(entry), keys, sizes, when=when, **opts)
    except (RuntimeError, KeyError, TypeError) as exc:  # load_state_dict: weights do not fit
        detail = str(exc).splitlines()[0][:300] if str(exc) else type(exc).__name__
        raise ValueError(f"{where}: {SHIP_FREE_KEY}: the weights do not fit: {detail}") from None
    except ValueError as exc:
        raise ValueError(f"{where}: {SHIP_FREE_KEY}: {exc}") from None


@command_line
def main(argv: Sequence[str] | None = None) -> int:
    """``python -m smasv_mj.agents.ship_free_actor IN STATIC OUT``: a copy of policy file IN
    whose ship-free states STATIC's actor steers."""
    from smasv_mj.agents.checkpoint import DIGEST_KEY, CheckpointError, save_checked
    from smasv_mj.agents.policy import read_for_copy

    ap = argparse.ArgumentParser(
        prog="python -m smasv_mj.agents.ship_free_actor", description=main.__doc__
    )
    ap.add_argument("source", help="a policy file trained with ships (its `traffic` input)")
    ap.add_argument(
        "static", help="the policy that steers where no ship is seen (e.g. pretrained-static)"
    )
    ap.add_argument("out", type=Path, help="where to write the copy")
    ap.add_argument(
        "--when",
        choices=[w.replace("_", "-") for w in WHEN],
        default="no-ship",
        help="where STATIC steers: no ship in sight (default), or no ship the COLREGs teacher "
        "acts for",
    )
    args = ap.parse_args(argv)
    try:
        (src, meta), (static_path, static) = read_for_copy([args.source, args.static], args.out)
    except CheckpointError as exc:
        print(f"error: {exc}", file=sys.stderr)
        return 2
    nested = [k for k in _NESTED_KEYS if static.get(k)]
    if nested:
        print(f"error: {static_path}: carries {nested}; give a plain actor's file", file=sys.stderr)
        return 2
    entry = {k: v for k, v in static.items() if k != DIGEST_KEY}
    entry["source_file"] = str(args.static)
    out = {k: v for k, v in meta.items() if k != DIGEST_KEY}
    out[SHIP_FREE_KEY] = entry
    out[WHEN_KEY] = args.when.replace("-", "_")
    try:
        ship_free_for(out, str(src))
    except ValueError as exc:
        print(f"error: {exc}", file=sys.stderr)
        return 2
    args.out.parent.mkdir(parents=True, exist_ok=True)
    save_checked(out, args.out)
    where = "no ship is seen" if out[WHEN_KEY] == "no_ship" else "the teacher reads no threat"
    print(f"wrote {args.out}: {src}, with {args.static}'s actor where {where}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
