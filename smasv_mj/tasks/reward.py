"""The paper's reward, R = R_g + R_yaw + R_r + R_l + R_c (Cui et al. 2023, Sec. 3.3, Table 3).

Pure maths: no MuJoCo. The plain-text extraction of the paper lost every operator, so each
term below is a *reading*: the symbols the paper names, combined so the term rewards what the
paper's prose says it rewards. Distances inside are metres; ``d_nm`` marks nautical miles.

* **Goal approach** (eq. 21 reads ``R_g = lambda_g sqrt((x_p-x_g)^2 + (y_p-y_g)^2)``): the
  prose says it "guides the SMASV to the target". A term proportional to the distance itself
  would pay the ship for staying away (or, negated, would dwarf every other term and punish
  long routes). We read it as the change of that distance over the control step,
  ``R_g = lambda_g (d_{t-1} - d_t)`` in metres, i.e. progress towards the current virtual
  target. Summed over an episode it is ``lambda_g`` times the route length made good, which
  is the order of the paper's reported average episode rewards (~3e4 for ~3 km routes).
  When the virtual target switches to the next waypoint, progress is measured against the
  target that was active during the step, so switching is neither rewarded nor punished.
* **Yaw** (eq. 22 reads ``R_yaw = t_r lambda_a e epsilon yaw sqrt(...)``; the prose: positive
  when sailing in the planned direction, negative otherwise; ``t_r`` "coefficient of the
  heading angle error", ``epsilon`` makes the reward "change with the distance"). Reading:
  ``R_yaw = lambda_a (t_r - |yaw_err|) exp(-epsilon d_nm)`` with ``yaw_err`` the wrapped
  difference between the heading and the bearing to the virtual target, in radians. It is
  positive for ``|yaw_err| < t_r`` (0.8 rad ~ 46 deg), negative beyond, and bounded.
* **Reach / collision**: ``+2000`` when the final goal is reached, ``-1000`` on a collision
  (land, obstacle, ship) — both terminal.
* **Obstacle proximity** (Fig. 8): ``-5`` when the nearest lidar return is inside the safe
  distance S1 = 0.5 nm, ``-1`` when it is inside the radar radius (3.5 nm), ``0`` beyond.
* **COLREGs** (eq. 24, operators lost): our reading, per encounter and per step, lives in
  :mod:`smasv_mj.tasks.colregs_reward` (starboard alterations rewarded in head-on and
  crossing give-way, standing on where Rule 17 says so, crossing ahead of a stand-on vessel
  penalised); ``lambda_c`` per nautical mile of range, times ``colregs_scale`` (ours, 1 by
  default). Zero when no encounter is held.

One term is ours, not the paper's, and off by default (``clearance = 0``):

* **Clearance**: ``R_s = clearance (1 - gap / clearance_distance)^2`` while the gap between
  the hull and the nearest lidar return (the range less the hull's own extent along that
  beam) is below ``clearance_distance``, 0 beyond. The paper's proximity term is flat
  inside S1 (-5 whether the hull is 900 m or 5 m from the obstacle), so nothing in it tells
  a close pass from a collision about to happen; this term grows as the gap closes. The
  shipped policy's card says whether it was trained with it.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass, fields

from smasv_mj.units import nm_to_m, wrap_to_pi


@dataclass(frozen=True)
class RewardWeights:
    """Table 3 of the paper; distances in metres (converted from nautical miles once)."""

    lambda_g: float = 10.0  # goal-approach weight, per metre of progress
    t_r: float = 0.80  # yaw-error coefficient, rad: the yaw reward changes sign here
    lambda_a: float = 0.30  # yaw reward weight
    epsilon: float = 0.50  # distance variation parameter, 1/nm
    lambda_c: float = 1.50  # COLREGs reward weight, per nm
    reach: float = 2000.0  # final goal reached
    collision: float = -1000.0  # land, obstacle or ship hit
    obstacle_near: float = -5.0  # nearest return inside the safe distance S1
    obstacle_seen: float = -1.0  # nearest return inside the radar radius
    safe_distance_m: float = nm_to_m(0.5)  # S1
    radar_radius_m: float = nm_to_m(3.5)
    clearance: float = 0.0  # ours: per-step reward at zero hull gap (<= 0); 0 = the paper's
    clearance_distance_m: float = nm_to_m(0.25)  # ours: the clearance term starts here
    colregs_scale: float = 1.0  # ours: multiplies lambda_c (1 = the paper's weight)
    cross_ahead: float = -500.0  # ours: once, for crossing ahead of a stand-on vessel (Rule 15)

    def __post_init__(self):
        for f in fields(self):
            value = getattr(self, f.name)
            if not isinstance(value, (int, float)) or not math.isfinite(value):
                raise ValueError(f"RewardWeights.{f.name} must be a finite number, got {value!r}")
        if not 0.0 < self.safe_distance_m < self.radar_radius_m:
            raise ValueError(
                "RewardWeights: need 0 < safe_distance_m < radar_radius_m, got "
                f"{self.safe_distance_m} and {self.radar_radius_m}"
            )
        if self.colregs_scale < 0.0 or self.cross_ahead > 0.0:
            raise ValueError(
                "RewardWeights: need colregs_scale >= 0 and cross_ahead <= 0, got "
                f"{self.colregs_scale} and {self.cross_ahead}"
            )
        if self.clearance > 0.0:
            raise ValueError(
                f"RewardWeights.clearance must be <= 0 (a penalty), got {self.clearance}"
            )
        if self.clearance_distance_m <= 0.0:
            raise ValueError(
                f"RewardWeights.clearance_distance_m must be > 0, got {self.clearance_distance_m}"
            )


@dataclass(frozen=True)
class StepInputs:
    """What one control step hands the reward: distances in metres, angles in radians."""

    d_prev_m: float  # distance to the active virtual target before the step
    d_now_m: float  # and after it
    yaw_error_rad: float  # heading minus the bearing to the virtual target
    nearest_return_m: float  # shortest lidar range
    hull_gap_m: float  # smallest range less the hull's extent along its beam
    colregs: float  # R_c of the step (smasv_mj.tasks.colregs_reward: it keeps per-encounter state)
    reached: bool  # the final goal was reached
    collided: bool  # land, obstacle, ship, or off the chart


def goal_term(w: RewardWeights, d_prev_m: float, d_now_m: float) -> float:
    """R_g: lambda_g times the progress (metres) towards the active virtual target."""
    return w.lambda_g * (d_prev_m - d_now_m)


def yaw_term(w: RewardWeights, yaw_err_rad: float, d_m: float) -> float:
    """R_yaw: positive when |yaw error| < t_r, decaying with the distance to the target."""
    d_nm = d_m / nm_to_m(1.0)
    return w.lambda_a * (w.t_r - abs(wrap_to_pi(yaw_err_rad))) * math.exp(-w.epsilon * d_nm)


def terminal_term(w: RewardWeights, reached: bool, collided: bool) -> float:
    """R_r: +reach on arrival at the final goal, collision (negative) on any hit."""
    if collided:
        return w.collision
    return w.reach if reached else 0.0


def obstacle_term(w: RewardWeights, nearest_return_m: float) -> float:
    """R_l: -5 inside S1, -1 inside the radar radius, 0 beyond (a no-hit reads the radius)."""
    if nearest_return_m < w.safe_distance_m:
        return w.obstacle_near
    if nearest_return_m < w.radar_radius_m:
        return w.obstacle_seen
    return 0.0


def clearance_term(w: RewardWeights, gap_m: float) -> float:
    """R_s: ``clearance (1 - gap/clearance_distance)^2`` for a hull gap inside the
    clearance distance, 0 beyond (and always 0 with the paper's weights)."""
    if w.clearance == 0.0 or gap_m >= w.clearance_distance_m:
        return 0.0
    x = 1.0 - max(gap_m, 0.0) / w.clearance_distance_m
    return w.clearance * x * x


TERMS: tuple[tuple[str, Callable[[RewardWeights, StepInputs], float]], ...] = (
    ("goal", lambda w, x: goal_term(w, x.d_prev_m, x.d_now_m)),
    ("yaw", lambda w, x: yaw_term(w, x.yaw_error_rad, x.d_now_m)),
    ("terminal", lambda w, x: terminal_term(w, reached=x.reached, collided=x.collided)),
    ("obstacle", lambda w, x: obstacle_term(w, x.nearest_return_m)),
    ("colregs", lambda w, x: x.colregs),
    ("clearance", lambda w, x: clearance_term(w, x.hull_gap_m)),
)
"""The reward as a table: each term once, by name, as a function of the step's inputs; the
paper's five in its order, then ours (0 by default). Adding a term is one row here (and a
weight in :class:`RewardWeights`)."""

TERM_NAMES = tuple(name for name, _ in TERMS)
"""Names of the reward terms, in :data:`TERMS` order."""


def reward_terms(w: RewardWeights, step: StepInputs) -> dict[str, float]:
    """Every term of :data:`TERMS` for one step; the reward is their sum."""
    return {name: float(term(w, step)) for name, term in TERMS}
