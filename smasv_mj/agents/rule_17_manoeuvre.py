"""Rule 17(a)(ii) and (b) behind a policy: the stand-on ship's own manoeuvre, planned and held.

Rule 17(a)(ii): the stand-on vessel "may take action to avoid collision by her manoeuvre alone,
as soon as it becomes apparent to her that the vessel required to keep out of the way is not
taking appropriate action"; 17(b): when so close that collision cannot be avoided by the
give-way vessel alone, she shall take "such action as will best aid to avoid collision"; 17(c):
in a crossing situation, not to port for a vessel on her own port side. The stand-on gate
(:mod:`smasv_mj.agents.stand_on_gate`) holds the course until then; what the learned policy did
from there was poor: the COLREG battery's ``--room-left`` reading
(:mod:`smasv_mj.evaluation.room_left`) found room for a 0.5 nm pass in every stand-on encounter
of an exploration battery (seed 3: 25 of 25, best CPA median 0.85 nm) where the shipped policy
reached 0.5 nm in 10 of them (40 %), turning too little, straightening up early, or turning back
across the other ship's track. This layer does instead what a mariner does: one manoeuvre,
chosen by prediction, held until the other ship is past, then back to the route.

**When it takes the rudder**: in the first state in which the COLREGs teacher (Rule 13(d) and
17(b) readings, lidar-aware at :data:`OBSTACLE_CLEARANCE_M`) acts *as the stand-on vessel*: the
ship it acts for is one the own ship stands on for and Rule 17(a)(ii) is reached (1 nm or 4 min:
the point the battery's stand-on hold and the compliance score use;
:meth:`~smasv_mj.tasks.colregs_teacher.ColregsTeacher.label`'s ``late``).

**The plan** (:meth:`Rule17Manoeuvre.plan`): courses ``chi_r + side * a`` for ``a`` in 15, 20,
..., 180 deg (``chi_r``: the bearing of the route's active waypoint; ``side``: starboard, or
port when overtaken by a ship on the own starboard quarter, turning away from it: the teacher's
side, Rule 17(c)); each is predicted (:func:`predicted_closest_range`) with a turning model of
the hull (the yaw rate approaches :data:`TURN_RATE_RAD_S` with lag :data:`TURN_LAG_S`, the
speed falls to :data:`TURN_SPEED_RATIO` of the service speed in the turn; measured on the paper
hull at 12 kn, rudder 20 deg, and checked against the simulator by the tests) against every
observed ship at its present velocity: the turn simulated for :data:`HORIZON_S`, then both
holding course and speed, so the closest range ever on that course (a course that runs beside a
ship and closes on it slowly is not clear); courses the lidar sees blocked
closer than :data:`OBSTACLE_CLEARANCE_M` on the arc the bow sweeps are left out (none left: no
plan, the policy steers: Rule 2(b)). Steered (the teacher's PD law): the smallest alteration
predicted to pass every ship at :data:`CLEAR_FACTOR` times the safe distance with the closest
approach within :data:`PASS_WITHIN_S` (else, of those that clear, the one passing soonest: a
course beside the other ship is no way out; else the one passing farthest); where another observed
ship is one the own ship must act for too (conflicting duties), only if that range is at least
the safe distance (else no plan: the policy steers).

**Held** (``phase == "avoid"``; chosen again the same way, from the present state, whenever the
held course is predicted to pass some ship under the safe distance) until the ship is past
(opening) and turning onto the route is predicted never to close on it again (at least
:data:`CLEAR_FACTOR` times the safe distance, and its present range up to 1 nm: Rule 17(c), no
turn to port for a ship on the own port side while the two still close); then ``"resume"``:
steer for the route (back to ``"avoid"``, holding the present heading, if that turn is predicted
under the safe distance) until the ship is beyond the safe distance and the heading within
:data:`RESUMED_DEG` of the route's bearing; then the policy steers again. The ship is followed
from step to step by its course and speed (ships hold them; the own heading change is the
integrated yaw rate of the ``velocity`` observation). The policy gets the rudder back at once
when that ship is lost from sight, when another observed ship is one the own ship must act for
(the teacher's reading) and the held course is predicted to pass some ship under the safe
distance (handing back at the first such ship made the layer and the policy take turns, step by
step, on an exploration battery), when the lidar sees the bow sector blocked closer than
:data:`OBSTACLE_CLEARANCE_M`, or after :data:`MAX_MANOEUVRE_S`.

**The give-way plan** (``give_way_plan``, policy-file key ``"give_way_plan": true``; off by
default): the same plan and hold for a ship the own ship must keep out of the way of in a
head-on or crossing situation (Rules 14-16), taken where the learned turn falls short
(:meth:`Rule17Manoeuvre.falls_short`): the teacher acts for that ship, it is within
:data:`GIVE_WAY_PLAN_RANGE_M` (2 nm), and the present heading, the turn under way eased off, is
predicted to pass some ship under the safe distance. Always to starboard, alterations from 30
deg (readily apparent, Rule 8(b)) to 180 (:data:`GIVE_WAY_ALTERATIONS_RAD`; the teacher the
actors were trained towards stops at 90, which does not get astern of a faster ship crossing
from near the beam). On the repository's crossing from 110 deg (a 20 kn ship, CPA in 12 min)
the learned turn alone passes at 434 m; planned, at 1,075 m. Where the teacher's Rule 13(d)
reading holds that ship as overtaking (``overtaken_hold = "beam"``) the teacher does not act
as give-way, and the plan is never asked for: the two go together
(:data:`smasv_mj.tasks.colregs_teacher.OVERTAKEN_HOLDS`).

It is stateful: one instance per ship and episode (:meth:`Rule17Manoeuvre.reset` at the start
of each, :meth:`fresh` for another ship). A policy file with ``"rule_17_manoeuvre": true``
applies it in :class:`smasv_mj.agents.policy.Policy` (``policy.reset()`` between episodes:
``smasv_mj.evaluation.run_episode`` calls it). ``python -m smasv_mj.agents.stand_on_gate IN OUT
--rule-17-manoeuvre`` writes a copy of a policy file with it.
"""

from __future__ import annotations

import math
from collections.abc import Sequence

import numpy as np

from smasv_mj.colregs import SAFE_DISTANCE_M
from smasv_mj.tasks.config import TaskConfig
from smasv_mj.units import NAUTICAL_MILE_M, deg_to_rad, wrap_to_pi

MANOEUVRE_KEY = "rule_17_manoeuvre"
"""Policy-file key: true when the file's policy acts through this layer."""
GIVE_WAY_PLAN_KEY = "give_way_plan"
"""Policy-file key: true when the layer also plans the give-way turn where the learned one falls
short (module docstring)."""
REQUIRED_KEYS = ("target", "velocity", "lidar", "traffic")
TURN_RATE_RAD_S = deg_to_rad(1.12)
"""Steady yaw rate of the paper hull at 12 kn with the rudder at 20 deg (the action's limit)."""
TURN_LAG_S = 25.0
"""Time constant of the yaw rate's approach to it, s (63 % at 25-30 s in the simulator)."""
TURN_SPEED_RATIO = 0.78
"""Speed in the steady turn / service speed (4.84 of 6.17 m/s in the simulator)."""
SPEED_LAG_S = 40.0
"""Time constant of the speed's change in the model, s."""
PREDICT_STEP_S = 10.0
"""The prediction's time step, s."""
HORIZON_S = 300.0
"""How long each turn is simulated, s (a 180 deg turn takes about 190 s); after it the own ship
holds the course at its service speed and the closest approach is computed exactly."""
ALTERATIONS_RAD = deg_to_rad(np.arange(15.0, 180.0 + 1e-9, 5.0))
"""Candidate alterations from the route's bearing, rad."""
PASS_WITHIN_S = 900.0
"""Of the courses that clear, prefer those whose closest approach comes within this, s: a
course beside the other ship that clears it for half an hour is no way out."""
CLEAR_FACTOR = 1.3
"""Resume the route once it is predicted to pass at this times the safe distance (the
teacher's ``clear_factor``)."""
RESUMED_DEG = 15.0
GIVE_WAY_ALTERATIONS_RAD = ALTERATIONS_RAD[ALTERATIONS_RAD >= deg_to_rad(30.0) - 1e-9]
"""The give-way plan's candidate alterations: 30 deg (readily apparent, Rule 8(b)) to 180."""
GIVE_WAY_PLAN_RANGE_M = 2.0 * NAUTICAL_MILE_M
"""The give-way plan takes over only from this range in, m."""
OBSTACLE_CLEARANCE_M = SAFE_DISTANCE_M
MAX_MANOEUVRE_S = 1800.0
CONTROL_TIMESTEP_S = TaskConfig().control_timestep_s
"""The tasks' control step (2 s): the heading integration's step; a task run at another
``control_timestep_s`` needs ``Rule17Manoeuvre(..., dt_s=...)``."""
_MATCH_COURSE_RAD = deg_to_rad(15.0)
_MATCH_SPEED_MS = 1.5


def layer_teacher(keys, sizes, overtaken_hold: str = "beam"):
    """The COLREGs teacher the rule layers read with: Rule 13(d) / 17(b) readings, lidar-aware
    at :data:`OBSTACLE_CLEARANCE_M` (this layer, the ship-free switch, ``bench policy``)."""
    from smasv_mj.tasks.colregs_teacher import ColregsTeacher

    return ColregsTeacher(
        keys,
        sizes,
        rules_13d_17b=True,
        obstacle_clearance_m=OBSTACLE_CLEARANCE_M,
        overtaken_hold=overtaken_hold,
    )


def predicted_closest_range(
    px, py, vx, vy, speed_ms, service_ms, yaw_rate, courses, *, with_time: bool = False
):
    """The closest range (m) to any of the ships at own-frame positions ``px, py`` (m, x ahead,
    y to starboard) moving at ``vx, vy`` (m/s), ever (the turn simulated for :data:`HORIZON_S`,
    then constant velocities), for each course of
    ``courses`` (rad from the present heading, + to starboard) that the own ship (speed
    ``speed_ms``, yaw rate ``yaw_rate`` rad/s now) turns onto and holds (module docstring's
    turning model; ``service_ms``: the speed it holds out of a turn). ``with_time``: also when
    that closest approach comes, s from now."""
    courses = np.asarray(courses, dtype=np.float64)
    px, py = np.asarray(px, np.float64), np.asarray(py, np.float64)
    vx, vy = np.asarray(vx, np.float64), np.asarray(vy, np.float64)
    n, dt = courses.shape[0], PREDICT_STEP_S
    steps = int(round(HORIZON_S / dt))
    xs, ys = np.zeros((steps + 1, n)), np.zeros((steps + 1, n))
    psi_end = np.zeros(n)
    band = deg_to_rad(8.0)  # the heading error inside which the turn eases off
    gain, r_max = TURN_RATE_RAD_S / band, TURN_RATE_RAD_S
    slow = (1.0 - TURN_SPEED_RATIO) / TURN_RATE_RAD_S
    a_r, a_u = dt / TURN_LAG_S, dt / SPEED_LAG_S
    for i, course in enumerate(courses.tolist()):  # plain floats: ~50x numpy on 1-element arrays
        x = y = psi = 0.0
        r, u = float(yaw_rate), float(speed_ms)
        col_x, col_y = [0.0], [0.0]
        for _ in range(steps):
            r_cmd = min(r_max, max(-r_max, (course - psi) * gain))
            r += (r_cmd - r) * a_r
            psi += r * dt
            u += (service_ms * (1.0 - slow * abs(r)) - u) * a_u
            x += u * math.cos(psi) * dt
            y += u * math.sin(psi) * dt
            col_x.append(x)
            col_y.append(y)
        xs[:, i], ys[:, i] = col_x, col_y
        psi_end[i] = psi
    if px.size == 0:
        return (np.full(n, np.inf), np.full(n, np.inf)) if with_time else np.full(n, np.inf)
    t = np.arange(steps + 1)[:, None, None] * dt  # (steps + 1, 1, ships)
    dx = px[None, None, :] + vx[None, None, :] * t - xs[:, :, None]
    dy = py[None, None, :] + vy[None, None, :] * t - ys[:, :, None]
    closest = np.hypot(dx, dy).min(axis=0)  # (courses, ships) during the turn
    # Then both hold course and speed: the closest approach of the straight legs, exactly.
    ex, ey = dx[-1], dy[-1]  # relative position at the turn's end, (courses, ships)
    wx = vx[None, :] - service_ms * np.cos(psi_end)[:, None]
    wy = vy[None, :] - service_ms * np.sin(psi_end)[:, None]
    w2 = wx * wx + wy * wy
    tc = np.where(w2 > 1e-12, -(ex * wx + ey * wy) / np.where(w2 > 1e-12, w2, 1.0), 0.0)
    tc = np.maximum(tc, 0.0)
    after = np.hypot(ex + wx * tc, ey + wy * tc)
    both = np.minimum(closest, after)  # (courses, ships)
    if not with_time:
        return both.min(axis=1)
    # When the closest approach to the nearest-passing ship comes, s from now.
    t_turn = np.arange(steps + 1)[np.hypot(dx, dy).argmin(axis=0)] * dt
    when = np.where(after < closest, steps * dt + tc, t_turn)
    k = both.argmin(axis=1)
    rows = np.arange(n)
    return both[rows, k], when[rows, k]


class Rule17Manoeuvre:
    """``layer(obs) -> action or None`` for one flat observation of one ship (module
    docstring): the rudder (shape (1,), in [-1, 1]) while a Rule 17(a)(ii) manoeuvre is under
    way, else None (the policy steers).

    Raises:
        ValueError: ``keys`` lacks one of :data:`REQUIRED_KEYS`, or ``sizes`` does not match.
    """

    def __init__(
        self,
        keys: Sequence[str],
        sizes: Sequence[int],
        *,
        dt_s: float = CONTROL_TIMESTEP_S,
        overtaken_hold: str = "beam",
        give_way_plan: bool = False,
    ):
        from smasv_mj.agents.stand_on_gate import checked_layout, entry_index

        keys, sizes = checked_layout(keys, sizes, REQUIRED_KEYS, "the Rule 17 manoeuvre")
        self.keys, self.sizes, self.dt_s = keys, sizes, float(dt_s)
        self.teacher = layer_teacher(keys, sizes, overtaken_hold)
        self._traffic = entry_index(keys, sizes, ["traffic"])
        self.give_way_plan = bool(give_way_plan)
        self.obs_dim = int(sum(sizes))
        self.plans = 0  # manoeuvres begun since construction (for tests and reports)
        self.give_way_plans = 0  # ... of them, give-way plans (give_way_plan)
        self.reset()

    def fresh(self) -> Rule17Manoeuvre:
        """A new layer for another ship (same observation layout and options, no state)."""
        return Rule17Manoeuvre(
            self.keys,
            self.sizes,
            dt_s=self.dt_s,
            overtaken_hold=self.teacher.overtaken_hold,
            give_way_plan=self.give_way_plan,
        )

    def reset(self) -> None:
        """Forget any manoeuvre under way (call at every episode's start)."""
        self.phase: str | None = None
        self.course = 0.0  # the held course, rad from the present heading
        self.side = 1.0  # the side it turned to (+1 starboard)
        self.turned = 0.0  # own heading change since the plan, rad
        self.elapsed_s = 0.0
        self._r_prev = 0.0
        self._ship: tuple[float, float] | None = None  # its course (plan frame) and speed
        self.stand_on: bool | None = None  # the last observation's stand-on reading, if read
        self.acts: bool | None = None  # ... and whether the teacher acts there, if read

    # ------------------------------------------------------------------ reading
    def _geometry(self, x: np.ndarray):
        return self.teacher.reading(x[None])

    def _yaw_rate(self, g) -> float:
        return float(g["vel"][0, 2]) * self.teacher.speed_ms / self.teacher.length_m

    def _ships(self, g, rows=None):
        """Own-frame positions (m) and velocities (m/s) of the observed ships (``rows``)."""
        sel = g["present"][0] if rows is None else rows
        s = self.teacher.speed_ms
        return (g["px"][0][sel], g["py"][0][sel], g["vtx"][0][sel] * s, g["vty"][0][sel] * s)

    def _predict(self, g, courses, rows=None, with_time: bool = False):
        t = self.teacher
        speed = float(g["s_own"][0, 0]) * t.speed_ms
        return predicted_closest_range(
            *self._ships(g, rows), speed, t.speed_ms, self._yaw_rate(g), courses,
            with_time=with_time,
        )  # fmt: skip

    def _ship_course_speed(self, g):
        """Each observed ship's course (rad, in the plan's frame) and speed (m/s)."""
        tr = g["tr"][0]
        dpsi = np.arctan2(tr[:, 4], tr[:, 5])
        speed = np.hypot(g["vtx"][0], g["vty"][0]) * self.teacher.speed_ms
        return self.turned + dpsi, speed

    def _find(self, g) -> int | None:
        """The slot of the ship the manoeuvre is for, by its course and speed (None: lost)."""
        present = g["present"][0]
        if self._ship is None or not present.any():
            return None
        course, speed = self._ship_course_speed(g)
        dc = np.abs(wrap_to_pi(course - self._ship[0]))
        ds = np.abs(speed - self._ship[1])
        ok = present & (dc < _MATCH_COURSE_RAD) & (ds < _MATCH_SPEED_MS)
        if not ok.any():
            return None
        return int(np.argmin(np.where(ok, dc / _MATCH_COURSE_RAD + ds / _MATCH_SPEED_MS, np.inf)))

    def _bow_blocked(self, x: np.ndarray, g) -> bool:
        return bool(self.teacher.blocked(x[None], g, np.zeros((1, 1)))[0, 0])

    def _steer(self, course_rad: float, g) -> np.ndarray:
        t = self.teacher
        delta = t.kp * float(wrap_to_pi(course_rad)) - t.kd * self._yaw_rate(g)
        return np.array([np.clip(delta / t.max_rudder_rad, -1.0, 1.0)], dtype=np.float32)

    # ------------------------------------------------------------------ acting
    def _choose(
        self, x: np.ndarray, g, side: float, alterations=ALTERATIONS_RAD
    ) -> tuple[float, float] | None:
        """(course from the present heading, its predicted closest range): the smallest
        alteration (of ``alterations``) to ``side`` of the route predicted to pass every
        observed ship at CLEAR_FACTOR * S1, else the one passing farthest; None where the lidar
        sees every one blocked."""
        chi_r = float(g["chi_r"][0, 0])
        courses = chi_r + side * alterations
        closest, when = self._predict(g, courses, with_time=True)
        blocked = self.teacher.blocked(x[None], g, courses[None, :])[0]
        if blocked.all():
            return None
        score = np.where(blocked, -np.inf, closest)
        enough = score >= CLEAR_FACTOR * self.teacher.s1
        soon = enough & (when <= PASS_WITHIN_S)
        if soon.any():  # the smallest alteration that clears and lets the ship pass soon
            i = int(np.argmax(soon))
        elif enough.any():  # clears, but beside the ship for long: the one passing soonest
            i = int(np.argmin(np.where(enough, when, np.inf)))
        else:
            i = int(np.argmax(score))
        return float(courses[i]), float(score[i])

    def plan(self, x: np.ndarray, g, threat, give_way: bool = False) -> bool:
        """Begin a manoeuvre for the nearest ship the teacher acts for (module docstring;
        ``give_way``: the give-way plan, to starboard, alterations of 30 deg or more); False
        where every candidate course is blocked."""
        k = int(np.argmin(np.where(threat[0], g["d"][0], np.inf)))
        port = bool(g["overtaken"][0, k] and g["beta_r"][0, k] < math.pi) and not give_way
        side = -1.0 if port else 1.0
        best = self._choose(x, g, side, GIVE_WAY_ALTERATIONS_RAD if give_way else ALTERATIONS_RAD)
        if best is None:
            return False
        course, closest_i = best
        others = threat[0].copy()
        others[k] = False
        if others.any() and closest_i < self.teacher.s1:
            return False  # conflicting duties no course of this side clears: the policy's call
        self.reset()
        self.phase, self.course, self.side = "avoid", course, side
        self._r_prev = self._yaw_rate(g)
        course, speed = self._ship_course_speed(g)
        self._ship = (float(course[k]), float(speed[k]))
        self.plans += 1
        self.give_way_plans += int(give_way)
        return True

    def _ship_within(self, x: np.ndarray, range_m: float) -> bool:
        """Some observed ship within ``range_m`` (read off the traffic rows, no geometry)."""
        t = self.teacher
        rows = x[self._traffic].reshape(t.slots, t.features)
        return bool(((rows[:, 0] > 0.5) & (rows[:, 1] * t.radar_m <= range_m)).any())

    def falls_short(self, g, threat) -> bool:
        """The give-way plan's trigger (``give_way_plan``): the nearest ship the teacher acts
        for is one the own ship gives way to in a head-on or crossing situation (Rules 14, 15),
        within :data:`GIVE_WAY_PLAN_RANGE_M`, and the present heading (the turn under way
        eased off) is predicted to pass it, or another observed ship, under the safe
        distance."""
        k = int(np.argmin(np.where(threat[0], g["d"][0], np.inf)))
        if not (g["head_on"][0, k] or g["give_way_cross"][0, k]):
            return False
        if g["d"][0, k] > GIVE_WAY_PLAN_RANGE_M:
            return False
        return bool(self._predict(g, np.array([0.0]))[0] < self.teacher.s1)

    def __call__(self, obs) -> np.ndarray | None:
        x = np.asarray(obs, dtype=np.float64)
        if x.ndim != 1 or x.shape[0] != self.obs_dim:
            raise ValueError(
                f"the Rule 17 manoeuvre reads one observation of {self.obs_dim} numbers at a "
                f"time (it is stateful), got shape {x.shape}"
            )
        self.stand_on = self.acts = None
        if self.phase is None:
            _, acts, stand_on, late = self.teacher.label(x[None])
            # The teacher's stand-on reading of this observation, for the gate behind (it does
            # not depend on the lidar clearance this teacher has), and whether it acts, for a
            # ship-free actor that steers where it does not: one reading per step.
            self.stand_on, self.acts = bool(stand_on[0]), bool(acts[0])
            if late[0]:
                g, (_, _, threat, _) = self._geometry(x)
                if not self.plan(x, g, threat):
                    return None
                return self._steer(self.course, g)
            if not (self.give_way_plan and acts[0] and self._ship_within(x, GIVE_WAY_PLAN_RANGE_M)):
                return None  # the common case: no ship to act for as the stand-on vessel
            g, (_, _, threat, _) = self._geometry(x)
            if not (self.falls_short(g, threat) and self.plan(x, g, threat, give_way=True)):
                return None
            return self._steer(self.course, g)
        g, (_, _, threat, _) = self._geometry(x)
        r = self._yaw_rate(g)
        step = 0.5 * (r + self._r_prev) * self.dt_s
        self._r_prev = r
        self.turned += step
        self.course -= step
        self.elapsed_s += self.dt_s
        j = self._find(g)
        others = threat[0].copy()
        if j is not None:
            others[j] = False
        if (
            j is None
            or self.elapsed_s > MAX_MANOEUVRE_S
            or self._bow_blocked(x, g)
            or (others.any() and self._predict(g, np.array([self.course]))[0] < self.teacher.s1)
        ):
            self.reset()
            return None
        chi_r = float(g["chi_r"][0, 0])
        only = np.zeros_like(g["present"][0])
        only[j] = True
        s1 = self.teacher.s1
        d_j = float(g["d"][0, j])
        opening = g["tr"][0, j, 9] <= 0.0 and d_j > s1
        if self.phase == "avoid":
            # Back to the route only once the ship is past (opening) and the turn back is
            # predicted never to close on it again (Rule 17(c): no turn to port for a ship on
            # the own port side while the ships still close; the compliance score reads a port
            # excursion before the closest approach the same way).
            back = self._predict(g, np.array([chi_r]), only)[0]
            if not opening or back < max(CLEAR_FACTOR * s1, min(d_j, 2.0 * s1)):
                if self._predict(g, np.array([self.course]))[0] < s1:
                    # The held course no longer clears (near-parallel courses close slowly, and
                    # the turn never ends exactly where it was predicted): choose again.
                    best = self._choose(x, g, self.side)
                    if best is not None:
                        self.course = best[0]
                return self._steer(self.course, g)
            self.phase = "resume"
        if opening and abs(chi_r) < deg_to_rad(RESUMED_DEG):
            self.reset()
            return None
        if self._predict(g, np.array([chi_r]), only)[0] < s1:
            self.phase, self.course = "avoid", 0.0  # hold the present heading
            return self._steer(self.course, g)
        return self._steer(chi_r, g)


def manoeuvre_for(meta: dict, where: str = "policy file") -> Rule17Manoeuvre | None:
    """The layer a policy file's metadata asks for (None when ``rule_17_manoeuvre`` is absent
    or false: then ``give_way_plan``, an option of the layer, plans nothing), with its
    ``overtaken_hold`` and ``give_way_plan`` entries; errors as
    :func:`smasv_mj.agents.stand_on_gate.layer_from_meta`."""
    from smasv_mj.agents.stand_on_gate import layer_from_meta, teacher_options

    opts = teacher_options(meta, where)
    plan = meta.get(GIVE_WAY_PLAN_KEY, False)
    if not isinstance(plan, bool):
        raise ValueError(f"{where}: {GIVE_WAY_PLAN_KEY} must be true or false, got {plan!r}")

    def make(keys, sizes):
        return Rule17Manoeuvre(keys, sizes, give_way_plan=plan, **opts)

    return layer_from_meta(meta, MANOEUVRE_KEY, make, where)
