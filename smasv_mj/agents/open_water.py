"""In open water, a track-keeping autopilot steers: the heading held on the route.

The static-obstacle actor (``pretrained-static``, the ship-free actor of the shipped policy,
:mod:`smasv_mj.agents.ship_free_actor`) was trained among ``env_train``'s cylinders, where its
lidar always sees something. In open sea, where every beam reads the radar range, it swings
off its route: on the COLREG battery's no-target twin (open sea, route due north) its heading
reaches 11 deg to starboard of the route at 2 min and comes back over the next 15 min, the
ship walking hundreds of metres off its track. That is more than a wasted mile: a head-on
target drawn 4.3 deg off the reciprocal of the route then meets an own ship heading 11 deg off
it, 15.4 deg from reciprocal at the present headings, beyond Rule 14's "nearly reciprocal"
(:data:`smasv_mj.colregs.HEAD_ON_COURSE_TOLERANCE`, 15 deg), so it reads as crossing from port
and the own ship's Rule 14 turn to starboard as a failure to stand on; and a stand-on ship
whose course wanders is not keeping her course (Rule 17(a)(i)).

A policy file with ``"open_water_autopilot": true`` steers with the PD heading autopilot
(:class:`smasv_mj.traffic.autopilot.HeadingAutopilot`'s gains, the law the COLREGs teacher
and the Rule 17 layer steer with) towards the route's virtual target (the bearing ``chi_r`` of
the ``target`` observation: line-of-sight guidance, so the ship converges on the route) in
every state in which

* the actor that would steer is the static one (the ship-free actor's switch; a file without a
  ship-free actor: the fed observation shows no ship), and
* the water has been open for :data:`CLEAR_FOR_S` (2 min), or since the episode began: in
  every step of it, every lidar
  beam returned nothing nearer than :data:`CLEAR_FRACTION` of the radar range once the returns
  of the ships in the ``traffic`` rows are left out (the stand-on gate's reading,
  :meth:`~smasv_mj.tasks.colregs_teacher.ColregsTeacher.ship_returns`, with a wider margin:
  :data:`SHIP_EXTENT`): no charted or
  unknown obstacle, no land within 3.5 nm. A ship in view does not hand the rudder back by
  itself: where the Rules ask the own ship to act for it, the first condition does (the
  ship-trained actor or the Rule 17 layer steers); a ship at no risk of collision is no reason
  to leave the route (and the no-target twin the COLREG battery reads manoeuvres against is
  then the same track). Any other return hands the rudder back at once; the two minutes are
  there because 24 beams 15 deg apart leave gaps, and near a coast a headland slips into and
  out of them from step to step.

Everywhere else the file's actors steer as before. On ``env_train`` (cylinders always within
radar range) it never acts, so a file's tracks there are unchanged step for step; it acts on
open sea, on the battery, and in the open stretches of the sea-area legs. It is what a
ship's track-keeping autopilot does at sea, with the learned policy taking the con whenever
something is in sight. It is stateful (how long the water has been open): one per ship and
episode, reset by ``policy.reset()``.
``python -m smasv_mj.agents.open_water IN OUT`` writes a copy of policy file IN with it.
"""

from __future__ import annotations

import argparse
import math
import sys
from collections.abc import Sequence
from pathlib import Path

import numpy as np

from smasv_mj.cli import command_line
from smasv_mj.tasks.config import TaskConfig

OPEN_WATER_KEY = "open_water_autopilot"
"""Policy-file key: true when the autopilot steers in open water."""
REQUIRED_KEYS = ("target", "velocity", "lidar")
"""Observation entries it reads: the route's bearing, the yaw rate, and the beams."""
CLEAR_FRACTION = 0.999
"""A beam is clear when it reads at least this fraction of the radar range (no return: the
range limit, 1.0)."""
CLEAR_FOR_S = 120.0
"""How long every beam must have been clear before the autopilot takes the rudder, s: 24 beams
15 deg apart leave gaps between them (1.7 km wide at the radar range, 130 m at 500 m), and near
a coast a headland slips into and out of them from step to step; two minutes clear (740 m run
at 12 kn) is open water, one return hands the rudder back at once."""
SHIP_EXTENT = 1.5
"""A beam returns from an observed ship when its ray passes within 1.5 half lengths of the
ship's position and ends there (the gate's test with 1.0 missed a ray grazing a hull's end at
2.9 km, 58 m from the centre of a 116 m ship, on an exploration battery episode)."""
CONTROL_TIMESTEP_S = TaskConfig().control_timestep_s
"""The tasks' control step (2 s); a task run at another ``control_timestep_s`` needs
``OpenWaterAutopilot(..., dt_s=...)``."""


class OpenWaterAutopilot:
    """``pilot.update(flat)`` every step, then ``pilot(flat) -> action or None``: the
    autopilot's rudder (shape (1,), in [-1, 1]) where the water has been open for
    :data:`CLEAR_FOR_S` (module docstring), else None. ``flat`` is laid out as ``keys`` /
    ``sizes``. Whether the static actor is the one that would steer is the caller's reading
    (:class:`smasv_mj.agents.policy.Policy`); :meth:`sees_ship` is the reading for a file
    without a ship-free actor. Stateful: one per ship and episode (:meth:`reset`,
    :meth:`fresh`).

    Raises:
        ValueError: ``keys`` lacks one of :data:`REQUIRED_KEYS`, or ``sizes`` does not match.
    """

    def __init__(
        self, keys: Sequence[str], sizes: Sequence[int], *, dt_s: float = CONTROL_TIMESTEP_S
    ):
        from smasv_mj.agents.stand_on_gate import checked_layout, entry_index
        from smasv_mj.scene.hull import N_BEAMS
        from smasv_mj.tasks.layout import SHIP_LENGTH_M
        from smasv_mj.tasks.navigation import MAX_RUDDER_COMMAND_RAD
        from smasv_mj.tasks.worlds import SERVICE_SPEED_MS
        from smasv_mj.traffic.autopilot import HeadingAutopilot

        keys, sizes = checked_layout(keys, sizes, REQUIRED_KEYS, "the open-water autopilot")
        self.keys, self.sizes, self.dt_s = keys, sizes, float(dt_s)
        self.obs_dim = int(sum(sizes))
        self._lidar = entry_index(keys, sizes, ["lidar"])
        if self._lidar.size != N_BEAMS:
            raise ValueError(f"the lidar entry has {self._lidar.size} beams, expected {N_BEAMS}")
        self._target = entry_index(keys, sizes, ["target"])
        self._velocity = entry_index(keys, sizes, ["velocity"])
        self.teacher = None  # reads the observed ships' lidar returns, where there are any
        self._present = None
        if "traffic" in keys:
            from smasv_mj.tasks.colregs_teacher import ColregsTeacher
            from smasv_mj.tasks.navigation import TRAFFIC_FEATURES

            self.teacher = ColregsTeacher(keys, sizes)  # checks the traffic entry's size
            self._present = entry_index(keys, sizes, ["traffic"])[::TRAFFIC_FEATURES]
        pilot = HeadingAutopilot()
        self.kp, self.kd = pilot.kp, pilot.kd
        # The observation's scales (the teacher's): yaw rate r = velocity[2] * U / L.
        self.rate_scale = SERVICE_SPEED_MS / SHIP_LENGTH_M
        self.max_rudder_rad = MAX_RUDDER_COMMAND_RAD
        self.steps_needed = max(1, int(math.ceil(CLEAR_FOR_S / self.dt_s - 1e-9)))
        self.reset()

    def fresh(self) -> OpenWaterAutopilot:
        """A new autopilot for another ship (same layout, no state)."""
        return OpenWaterAutopilot(self.keys, self.sizes, dt_s=self.dt_s)

    def reset(self) -> None:
        """A new episode (call at its start): the water counts as open until a return says
        otherwise (a ship starting in open sea holds its route from the first step; one that
        starts with land in sight waits :data:`CLEAR_FOR_S` once it is out of sight)."""
        self.clear_steps = self.steps_needed

    def _check(self, flat) -> np.ndarray:
        x = np.asarray(flat, dtype=np.float64)
        if x.ndim != 1 or x.shape[0] != self.obs_dim:
            raise ValueError(
                f"the open-water autopilot reads one observation of {self.obs_dim} numbers, "
                f"got shape {x.shape}"
            )
        return x

    def clear_now(self, flat) -> bool:
        """Every beam of ``flat`` clear (:data:`CLEAR_FRACTION` of the radar range or more)
        once the returns of the ships in its ``traffic`` rows are left out."""
        x = self._check(flat)
        lidar = x[self._lidar]
        if self.sees_ship(x):
            g = self.teacher.reading(x[None])[0]
            lidar = np.where(self.teacher.ship_returns(lidar[None], g, SHIP_EXTENT)[0], 1.0, lidar)
        return bool(np.min(lidar) >= CLEAR_FRACTION)

    def update(self, flat) -> bool:
        """Read one step's observation (every step, whoever steers); True once the water has
        been open for :data:`CLEAR_FOR_S`."""
        self.clear_steps = self.clear_steps + 1 if self.clear_now(flat) else 0
        return self.open_water

    @property
    def open_water(self) -> bool:
        return self.clear_steps >= self.steps_needed

    def sees_ship(self, flat) -> bool:
        """Some traffic row of ``flat`` present (False for a layout without ``traffic``)."""
        return self._present is not None and bool((np.asarray(flat)[self._present] > 0.5).any())

    def __call__(self, flat) -> np.ndarray | None:
        x = self._check(flat)
        if not self.open_water:
            return None
        tgt = x[self._target]
        chi_r = float(np.arctan2(tgt[1], tgt[2]))  # the route's bearing from the bow, + stbd
        r = float(x[self._velocity][2]) * self.rate_scale
        delta = self.kp * chi_r - self.kd * r
        return np.array([np.clip(delta / self.max_rudder_rad, -1.0, 1.0)], dtype=np.float32)


def open_water_for(meta: dict, where: str = "policy file") -> OpenWaterAutopilot | None:
    """The autopilot a policy file's metadata asks for (None when ``open_water_autopilot`` is
    absent or false; errors as :func:`smasv_mj.agents.stand_on_gate.layer_from_meta`)."""
    from smasv_mj.agents.stand_on_gate import layer_from_meta

    return layer_from_meta(meta, OPEN_WATER_KEY, OpenWaterAutopilot, where)


@command_line
def main(argv: Sequence[str] | None = None) -> int:
    """``python -m smasv_mj.agents.open_water IN OUT [--task T]``: a copy of policy file IN
    whose open-water states the track-keeping autopilot steers."""
    from smasv_mj.agents.checkpoint import DIGEST_KEY, CheckpointError, save_checked
    from smasv_mj.agents.envs import make_env, observation_keys
    from smasv_mj.agents.policy import read_for_copy
    from smasv_mj.agents.stand_on_gate import SIZES_KEY

    ap = argparse.ArgumentParser(
        prog="python -m smasv_mj.agents.open_water", description=main.__doc__
    )
    ap.add_argument("source", help="a policy file (policy.pt, a snapshot, or a name)")
    ap.add_argument("out", type=Path, help="where to write the copy")
    ap.add_argument(
        "--task",
        default=None,
        help="task whose observation layout the file was trained on, for a file that records "
        "no obs_sizes (default: the file's task)",
    )
    args = ap.parse_args(argv)
    try:
        ((src, meta),) = read_for_copy([args.source], args.out)
    except CheckpointError as exc:
        print(f"error: {exc}", file=sys.stderr)
        return 2
    out = {k: v for k, v in meta.items() if k != DIGEST_KEY}
    if not out.get(SIZES_KEY):  # the sizes of the file's entries, from its task's layout
        task = args.task or meta.get("task")
        env = make_env(task, seed=0)
        layout = dict(zip(observation_keys(env), env.unwrapped.observation_sizes, strict=True))
        keys = list(meta.get("obs_keys") or layout)
        missing = [k for k in keys if k not in layout]
        if missing:
            print(
                f"error: {src}: its observation entries {missing} are not in task {task!r}'s "
                f"{list(layout)}",
                file=sys.stderr,
            )
            return 2
        out["obs_keys"] = keys
        out[SIZES_KEY] = [int(layout[k]) for k in keys]
    out[OPEN_WATER_KEY] = True
    try:
        open_water_for(out, str(src))
    except ValueError as exc:
        print(f"error: {exc}", file=sys.stderr)
        return 2
    args.out.parent.mkdir(parents=True, exist_ok=True)
    save_checked(out, args.out)
    print(f"wrote {args.out}: {src}, with the track-keeping autopilot in open water")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
