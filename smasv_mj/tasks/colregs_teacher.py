"""A COLREGs teacher for training: the rudder a rule-following mariner would give, from the
observation alone.

Training with ships (``env_train_traffic``) meets an encounter needing a give-way
alteration every few episodes, and the per-step R_c says "starboard" only through the critic.
This teacher says it directly, as a supervised target for the actor on the states where the
Rules ask the own ship to act (``SACConfig.teacher_weight``: a TD3+BC-style term, the paper's
SAC unchanged when it is 0). Everything is read from the flat observation vector of the
``navigation`` observation (keys ``target``, ``velocity`` and ``traffic``), so the term is
computed on replay batches: every state the learner ever visited gets the teacher's label
(DAgger's relabelling, Ross et al. 2011), and no extra field travels with the transitions.

The reading, per observed ship (one ``traffic`` row), all in the own ship's frame:

* **Reference course** ``chi_r``: the bearing of the virtual target (the route), not the
  present heading. The encounter is classified and its risk judged as if the own ship were on
  its route (:func:`smasv_mj.colregs.encounter_geometry`, :func:`~smasv_mj.colregs.cpa`
  thresholds), so a starboard alteration already under way does not change the verdict, and
  the own ship resumes its route once the route itself is clear (past: TCPA <= 0, or DCPA on
  the route >= ``clear_factor * S1``).
* **Who must act**: give way in head-on (Rule 14), crossing with the other ship to starboard
  (Rules 15-16) and overtaking (Rule 13), when there is risk (range inside the radar, DCPA on
  the route < ``clear_factor * S1`` with 0 <= TCPA <= the horizon). As stand-on (crossing with
  the other ship to port, being overtaken) the teacher says nothing (the actor's own, route-
  keeping action stands: Rule 17(a)(i)) until Rule 17(a)(ii): DCPA still < S1 and the other
  ship within 1 nm or 4 min of the CPA; then it acts as give-way (Rule 17(c): not to port for
  a vessel on the own port side).
* **Rule 13(d)** (``rules_13d_17b``): a ship coming up from abaft the own beam *on the
  present heading* and gaining on it stays an overtaking ship (the own ship stands on for it)
  until it is past the beam, whatever the route-frame reading says: once the own ship turns
  away from a ship overtaking on its starboard quarter, the route bearing swings to starboard
  and the same ship reads "crossing from starboard", and a route-frame teacher turned back
  into it. With ``overtaken_hold="rule_13b"`` only a ship more than 22.5 deg abaft the beam on
  the present heading is held so (:data:`OVERTAKEN_HOLDS`: a ship crossing from just abaft the
  starboard beam is a crossing, Rule 15).
* **The alteration** ``dchi``: the smallest of 30, 35, ..., 90 deg (30 deg: readily apparent,
  Rule 8(b)) to starboard of ``chi_r`` whose predicted DCPA (own ship on the new course at its
  present speed, every observed ship at its present velocity, so that turning away from one
  does not close on another) is at least ``clear_factor * S1``, else the one whose closest
  CPA is largest; with ``rules_13d_17b``, acting as the stand-on vessel (Rule 17(a)(ii),
  (b): the give-way vessel did not act), always the one whose closest CPA is largest ("such
  action as will best aid to avoid collision"); to port only when being overtaken by a ship
  on the own starboard quarter (turn away from it). With several ships the side is the
  nearest one's.
* **The rudder**: the PD heading autopilot's law (:mod:`smasv_mj.traffic.autopilot` gains)
  towards ``chi_r + side * dchi``, the yaw rate from the ``velocity`` row, limited to the
  action range.

By default it ignores the lidar: where a charted or unknown obstacle lies on the alteration
side, the rest of the reward (collision, proximity) must teach the trade-off. Driving
``env_train_traffic`` episodes with one constant-course ship to stand on for (20 episodes),
that teacher with ``pretrained-static`` where it is silent collided with unknown cylinders in
6 (the ship never within 955 m), 4 of them while the teacher was steering. With
``obstacle_clearance_m`` set, an alteration is not a candidate where the lidar sees the arc
the bow sweeps to reach it blocked (a beam from the bow to the new course, one beam spacing
either side, shorter than ``obstacle_clearance_m``, the ships' own returns removed as in
:meth:`without_traffic`), and where every candidate on the chosen side is blocked the
teacher falls silent: avoiding the obstacle comes first (Rule 2(b):
departing from the Rules to avoid immediate danger), and the policy that steers where the
teacher is silent is the obstacle-avoiding one. At 926 m the same 20 episodes end in 2
collisions (40 episodes of the task's own traffic mix: 5 against 8); the open-sea COLREG
battery, where only ships return, reads exactly as without it.
"""

from __future__ import annotations

import math

import numpy as np

from smasv_mj.colregs import RADAR_RANGE_M, RISK_HORIZON_S, SAFE_DISTANCE_M
from smasv_mj.colregs.encounter import ABAFT_BEAM, HEAD_ON_COURSE_TOLERANCE, HEAD_ON_SECTOR
from smasv_mj.traffic.autopilot import HeadingAutopilot
from smasv_mj.units import nm_to_m

KEYS_NEEDED = ("target", "velocity", "traffic")
"""Observation keys the teacher reads (the ``navigation`` observation with traffic)."""

_TWO_PI = 2.0 * math.pi

OVERTAKEN_HOLDS = {"beam": 0.5 * math.pi, "rule_13b": ABAFT_BEAM}
"""``overtaken_hold``: from how far aft (relative bearing on the present heading, rad) the Rule
13(d) reading holds a gaining ship as overtaking. ``"beam"`` (the default; every shipped actor
was trained with it): anywhere abaft the beam. ``"rule_13b"``: only more than 22.5 deg abaft
it, Rule 13(b)'s sector. The reading is stateless, so it cannot tell a ship that came up from
astern and has drawn forward of that sector from one crossing from just abaft the starboard
beam; with ``"beam"`` a faster ship crossing from 90-112.5 deg (Rule 15: the own ship gives
way) reads as overtaking (the own ship stands on), with ``"rule_13b"`` as the crossing it is,
and the port turn away from an overtaker on the starboard quarter that the reading was made
for still keeps it overtaking (turning away moves it further aft on the present heading)."""


def _wrap_pi(a):
    return (a + math.pi) % _TWO_PI - math.pi


def _wrap_2pi(a):
    return a % _TWO_PI


class ColregsTeacher:
    """``teacher(obs) -> (action, acts)`` for a batch of flat observations (module docstring).

    Args:
        keys, sizes: the observation's key order and sizes (``env.unwrapped.observation_keys``
            and ``observation_sizes``); must include :data:`KEYS_NEEDED`.
        speed_ms: the own ship's planned speed, m/s (the observation's velocity unit;
            default: the training sea's service speed, ``tasks.worlds.SERVICE_SPEED_MS``).
        ship_length_m, max_rudder_rad, radar_radius_m, tcpa_scale_s, slots, features: the
            observation's scales (defaults: :mod:`smasv_mj.tasks.navigation`'s).
        rules_13d_17b: also apply the Rule 13(d) and Rule 17(b) readings of the module
            docstring (added 2026-12-21; the shipped ``pretrained``, run 12, was trained with
            them); off: the teacher run 3 was trained with.
        obstacle_clearance_m: with a ``lidar`` observation, leave out alterations whose new
            course the lidar sees blocked closer than this (m), and fall silent where every
            one is (module docstring); None: the lidar is ignored.
        overtaken_hold: where the Rule 13(d) reading holds a gaining ship as overtaking
            (:data:`OVERTAKEN_HOLDS`; only with ``rules_13d_17b``).
    """

    def __init__(
        self,
        keys,
        sizes,
        *,
        speed_ms: float | None = None,
        safe_distance_m: float = SAFE_DISTANCE_M,
        radar_radius_m: float = RADAR_RANGE_M,
        horizon_s: float = RISK_HORIZON_S,
        clear_factor: float = 1.3,
        stand_on_act_range_m: float = nm_to_m(1.0),
        stand_on_act_tcpa_s: float = 240.0,
        min_alteration_deg: float = 30.0,
        max_alteration_deg: float = 90.0,
        alteration_step_deg: float = 5.0,
        rules_13d_17b: bool = False,
        obstacle_clearance_m: float | None = None,
        overtaken_hold: str = "beam",
    ) -> None:
        from smasv_mj.tasks.layout import SHIP_LENGTH_M
        from smasv_mj.tasks.navigation import (
            MAX_RUDDER_COMMAND_RAD,
            TCPA_SCALE_S,
            TRAFFIC_FEATURES,
            TRAFFIC_SLOTS_OBSERVED,
        )
        from smasv_mj.tasks.worlds import SERVICE_SPEED_MS

        speed_ms = SERVICE_SPEED_MS if speed_ms is None else speed_ms
        keys, sizes = list(keys), [int(n) for n in sizes]
        missing = [k for k in KEYS_NEEDED if k not in keys]
        if missing:
            raise ValueError(f"ColregsTeacher needs observation key(s) {missing}; got {keys}")
        offsets = np.concatenate([[0], np.cumsum(sizes)])
        self._slice = {k: slice(int(offsets[i]), int(offsets[i + 1])) for i, k in enumerate(keys)}
        self.obs_dim = int(offsets[-1])
        self.slots, self.features = TRAFFIC_SLOTS_OBSERVED, TRAFFIC_FEATURES
        if sizes[keys.index("traffic")] != self.slots * self.features:
            raise ValueError("ColregsTeacher: the traffic observation's size changed")
        if not (speed_ms > 0 and safe_distance_m > 0 and clear_factor >= 1.0):
            raise ValueError(
                "ColregsTeacher: need speed_ms > 0, safe_distance_m > 0, clear_factor >= 1"
            )
        self.speed_ms = float(speed_ms)
        self.s1 = float(safe_distance_m)
        self.radar_m = float(radar_radius_m)
        self.horizon_s = float(horizon_s)
        self.clear_m = clear_factor * self.s1
        self.rules_13d_17b = bool(rules_13d_17b)
        self.act_range_m = float(stand_on_act_range_m)
        self.act_tcpa_s = float(stand_on_act_tcpa_s)
        self.tcpa_scale_s = TCPA_SCALE_S
        self.length_m = SHIP_LENGTH_M
        self.max_rudder_rad = MAX_RUDDER_COMMAND_RAD
        pilot = HeadingAutopilot()
        self.kp, self.kd = pilot.kp, pilot.kd
        self.alterations = np.deg2rad(
            np.arange(min_alteration_deg, max_alteration_deg + 1e-9, alteration_step_deg)
        )
        if obstacle_clearance_m is not None:
            if not obstacle_clearance_m > 0:
                raise ValueError(
                    f"ColregsTeacher: obstacle_clearance_m must be > 0, got {obstacle_clearance_m}"
                )
            if "lidar" not in self._slice:
                raise ValueError(
                    "ColregsTeacher: obstacle_clearance_m needs the 'lidar' observation"
                )
        self.obstacle_clearance_m = obstacle_clearance_m
        if overtaken_hold not in OVERTAKEN_HOLDS:
            raise ValueError(
                f"ColregsTeacher: overtaken_hold must be one of {list(OVERTAKEN_HOLDS)}, "
                f"got {overtaken_hold!r}"
            )
        self.overtaken_hold = overtaken_hold
        self._hold_from = OVERTAKEN_HOLDS[overtaken_hold]

    def _cpa(self, px, py, wx, wy):
        """DCPA (m) and TCPA (s) from relative position (m) and velocity (planned-speed units)."""
        w2 = wx * wx + wy * wy
        safe = np.where(w2 < 1e-12, 1.0, w2)
        t = np.where(w2 < 1e-12, 0.0, -(px * wx + py * wy) / safe)  # m / (speed unit)
        dcpa = np.hypot(px + wx * t, py + wy * t)
        return dcpa, t / self.speed_ms

    def _geometry(self, obs: np.ndarray) -> dict[str, np.ndarray]:
        """Each observed ship of a batch of observations (n, obs_dim) in the own ship's frame,
        and its encounter type judged as if the own ship were on its route (masks, (n, slots);
        the vectorised twin of :func:`smasv_mj.colregs.encounter_geometry`)."""
        n = obs.shape[0]
        tr = obs[:, self._slice["traffic"]].reshape(n, self.slots, self.features)
        present = tr[:, :, 0] > 0.5
        tgt = obs[:, self._slice["target"]]
        vel = obs[:, self._slice["velocity"]]
        chi_r = np.arctan2(tgt[:, 1], tgt[:, 2])[:, None]  # route bearing from the bow, + stbd
        s_own = np.hypot(vel[:, 0], vel[:, 1])[:, None]
        d = tr[:, :, 1] * self.radar_m
        beta = np.arctan2(tr[:, :, 2], tr[:, :, 3])  # target's bearing from the bow
        dpsi = np.arctan2(tr[:, :, 4], tr[:, :, 5])  # target heading minus own
        px, py = d * np.cos(beta), d * np.sin(beta)  # own frame: x ahead, y to starboard
        vtx, vty = tr[:, :, 6] + s_own, tr[:, :, 7]  # target velocity, planned-speed units
        # As if on the route: own velocity along chi_r.
        wx, wy = vtx - s_own * np.cos(chi_r), vty - s_own * np.sin(chi_r)
        dcpa, tcpa = self._cpa(px, py, wx, wy)
        closing = tcpa > 0.0
        beta_r = _wrap_2pi(beta - chi_r)
        beta_t = _wrap_2pi(np.arctan2(-py, -px) - dpsi)  # own ship seen from the target's bow
        dpsi_r = _wrap_pi(dpsi - chi_r)
        overtaking = closing & (beta_t >= ABAFT_BEAM) & (beta_t <= _TWO_PI - ABAFT_BEAM)
        overtaken = closing & ~overtaking & (beta_r > ABAFT_BEAM) & (beta_r < _TWO_PI - ABAFT_BEAM)
        rest = closing & ~overtaking & ~overtaken
        head_on = (  # Rule 14(c): either ship seeing the other ahead (encounter_geometry)
            rest
            & (
                (np.abs(_wrap_pi(beta_r)) <= HEAD_ON_SECTOR)
                | (np.abs(_wrap_pi(beta_t)) <= HEAD_ON_SECTOR)
            )
            & (np.abs(_wrap_pi(dpsi_r - math.pi)) <= HEAD_ON_COURSE_TOLERANCE)
        )
        give_way_cross = rest & ~head_on & (beta_r <= ABAFT_BEAM)
        stand_on_cross = rest & ~head_on & ~give_way_cross
        return {
            "tr": tr, "present": present, "vel": vel, "chi_r": chi_r, "s_own": s_own, "d": d,
            "px": px, "py": py, "vtx": vtx, "vty": vty, "dcpa": dcpa, "tcpa": tcpa,
            "beta_r": beta_r, "overtaking": overtaking, "overtaken": overtaken,
            "head_on": head_on, "give_way_cross": give_way_cross, "stand_on_cross": stand_on_cross,
        }  # fmt: skip

    def encounters(self, obs) -> np.ndarray:
        """The encounter type of each observed ship (``(n, slots)`` array of
        :class:`~smasv_mj.colregs.Encounter`), as if the own ship were on its route, without
        the risk gate: what the teacher reads (``Encounter.NONE``: absent or opening)."""
        from smasv_mj.colregs import Encounter

        g = self._geometry(np.atleast_2d(np.asarray(obs, dtype=np.float64)))
        out = np.full(g["present"].shape, Encounter.NONE, dtype=object)
        for name, kind in (
            ("overtaking", Encounter.OVERTAKING),
            ("overtaken", Encounter.OVERTAKEN),
            ("head_on", Encounter.HEAD_ON),
            ("give_way_cross", Encounter.CROSSING_GIVE_WAY),
            ("stand_on_cross", Encounter.CROSSING_STAND_ON),
        ):
            out[g[name] & g["present"]] = kind
        return out

    def _still_overtaken(self, g: dict[str, np.ndarray]) -> dict[str, np.ndarray]:
        """``g`` with Rule 13(d) applied: a ship abaft the own beam *on the present heading* and
        gaining on the own ship (closing, faster along the own heading) stays an overtaking
        ship until it is past the beam, whatever the route-frame reading says.

        Judging on the route alone flips an encounter as the own ship alters for it: turning
        to port away from a ship overtaking on the starboard quarter swings the route bearing
        to starboard, the ship then reads forward of the route's beam, a "crossing from
        starboard", and the teacher would turn back into it."""
        tr = g["tr"]
        beta_h = _wrap_2pi(np.arctan2(g["py"], g["px"]))
        gaining = (tr[:, :, 6] > 0.0) & (tr[:, :, 9] > 0.0)  # along-heading closing, TCPA > 0
        lo = self._hold_from  # abaft the beam, or (rule_13b) more than 22.5 deg abaft it
        abaft = (beta_h > lo) & (beta_h < _TWO_PI - lo)
        held = g["present"] & gaining & abaft & ~g["overtaking"]
        out = dict(g)
        out["overtaken"] = g["overtaken"] | held
        for k in ("head_on", "give_way_cross", "stand_on_cross"):
            out[k] = g[k] & ~held
        return out

    def _duties(self, g: dict[str, np.ndarray]):
        """Per observed ship (masks, (n, slots)): ``risk`` of collision (judged on the route),
        ``must_act`` (Rule 17(a)(ii) reached), ``threat`` (a ship the own ship must act for
        now) and ``hold`` (one it stands on for, Rule 17(a)(i))."""
        tr, present, d, dcpa, tcpa = g["tr"], g["present"], g["d"], g["dcpa"], g["tcpa"]
        overtaking, overtaken, head_on = g["overtaking"], g["overtaken"], g["head_on"]
        give_way_cross, stand_on_cross = g["give_way_cross"], g["stand_on_cross"]
        risk = (
            present
            & (d <= self.radar_m)
            & ((d < self.s1) | ((dcpa < self.clear_m) & (tcpa >= 0.0) & (tcpa <= self.horizon_s)))
        )
        # Rule 17(a)(ii) on the present track's TCPA (the observation's), as evaluation reads it.
        tcpa_now = tr[:, :, 9] * self.tcpa_scale_s
        must_act = (dcpa < self.s1) & ((d <= self.act_range_m) | (tcpa_now <= self.act_tcpa_s))
        stand_on = stand_on_cross | overtaken
        threat = risk & (
            overtaking | head_on | give_way_cross | ((stand_on_cross | overtaken) & must_act)
        )
        hold = risk & stand_on & ~must_act
        return risk, must_act, threat, hold

    def reading(self, obs):
        """``(g, (risk, must_act, threat, hold))`` for a batch of observations: the geometry
        of every observed ship as :meth:`label` reads it (Rule 13(d) applied with
        ``rules_13d_17b``) and its duty masks, ``(n, slots)`` each: for layers that act on the
        same reading (:mod:`smasv_mj.agents.rule_17_manoeuvre`)."""
        g = self._geometry(np.atleast_2d(np.asarray(obs, dtype=np.float64)))
        if self.rules_13d_17b:
            g = self._still_overtaken(g)
        return g, self._duties(g)

    def blocked(self, obs, g, desired) -> np.ndarray:
        """``(n, candidates)`` bool: the courses ``desired`` (rad from the bow) the lidar sees
        blocked closer than ``obstacle_clearance_m`` on the arc the bow sweeps to reach them
        (the test :meth:`label` applies; needs ``obstacle_clearance_m``)."""
        return self._blocked(np.atleast_2d(np.asarray(obs, dtype=np.float64)), g, desired)

    def stand_on(self, obs) -> np.ndarray:
        """``(N,)`` bool: states where the own ship stands on (Rule 17(a)(i): risk with a ship
        that must keep out of its way, Rule 17(a)(ii) not reached) and no observed ship asks
        it to act: the states where the Rules ask it to behave as if that ship were not
        there (what evaluation's stand-on hold measures against the no-target twin)."""
        return self.label(obs)[2]

    def without_traffic(self, obs) -> np.ndarray:
        """The observations ``obs`` (N, obs_dim) as the own ship would see them with every
        observed ship left out: the traffic rows zeroed and each lidar beam that returns from
        one of them (its ray passes within half a ship length of the ship's position and its
        range ends there) reset to no hit, its ``proximity`` with it. An obstacle behind such
        a ship stays hidden: the reset reads open water."""
        from smasv_mj.tasks.navigation import BEAM_HULL_EXTENT_M, PROXIMITY_SCALE_M

        if "lidar" not in self._slice:
            raise ValueError("ColregsTeacher.without_traffic needs the 'lidar' observation")
        out = np.array(np.atleast_2d(obs), dtype=np.float64)
        g = self._geometry(out)
        lidar = out[:, self._slice["lidar"]]
        hit = self.ship_returns(lidar, g)
        lidar[hit] = 1.0
        out[:, self._slice["lidar"]] = lidar
        if "proximity" in self._slice:
            free = np.exp(-np.maximum(self.radar_m - BEAM_HULL_EXTENT_M, 0.0) / PROXIMITY_SCALE_M)
            prox = out[:, self._slice["proximity"]]
            prox[hit] = np.broadcast_to(free, prox.shape)[hit]
            out[:, self._slice["proximity"]] = prox
        out[:, self._slice["traffic"]] = 0.0
        return out

    def ship_returns(self, lidar: np.ndarray, g: dict[str, np.ndarray], extent: float = 1.0):
        """``(n, beams)`` bool: the beams of ``lidar`` (ranges / radar radius) that return from
        an observed ship of ``g`` (:meth:`reading`'s geometry): the ray passes within half a
        ship length of its position and its range ends there; ``extent`` scales that half
        length (a ray grazing a hull's end passes just beyond it)."""
        from smasv_mj.scene.hull import BEAM_SPACING_RAD, N_BEAMS

        theta = np.arange(N_BEAMS) * BEAM_SPACING_RAD  # clockwise from the bow
        ux, uy = np.cos(theta), np.sin(theta)  # own frame: x ahead, y to starboard
        px, py = g["px"][:, :, None], g["py"][:, :, None]  # (n, slots, 1)
        along = px * ux + py * uy
        across = np.abs(-px * uy + py * ux)
        half = 0.5 * self.length_m * float(extent)
        r = lidar * self.radar_m
        return (
            g["present"][:, :, None]
            & (along > 0.0)
            & (across <= half)
            & (r[:, None, :] >= along - 2.0 * half)
            & (r[:, None, :] <= along + half)
        ).any(axis=1)

    def _blocked(self, obs: np.ndarray, g: dict[str, np.ndarray], desired: np.ndarray):
        """``(m, candidates)`` bool: candidate courses ``desired`` (rad from the bow) the lidar
        sees blocked closer than ``obstacle_clearance_m`` (ships' own returns left out) on the
        arc the bow sweeps to reach them, one beam spacing either side."""
        from smasv_mj.scene.hull import BEAM_SPACING_RAD, N_BEAMS

        lidar = np.array(obs[:, self._slice["lidar"]], dtype=np.float64)
        lidar[self.ship_returns(lidar, g)] = 1.0
        r = lidar * self.radar_m  # (m, beams)
        theta = _wrap_pi(np.arange(N_BEAMS) * BEAM_SPACING_RAD)[None, None, :]
        to = _wrap_pi(desired)[:, :, None]
        lo, hi = np.minimum(to, 0.0), np.maximum(to, 0.0)  # the arc the bow sweeps, turning
        swept = (theta >= lo - BEAM_SPACING_RAD) & (theta <= hi + BEAM_SPACING_RAD)
        clearance = np.where(swept, r[:, None, :], np.inf).min(axis=2)
        return clearance < self.obstacle_clearance_m

    def __call__(self, obs) -> tuple[np.ndarray, np.ndarray]:
        """``(action (N, 1) in [-1, 1], acts (N,) bool)``: the teacher's rudder and whether
        the Rules ask the own ship to act in that state (elsewhere the action is 0 and
        meaningless)."""
        obs = np.asarray(obs, dtype=np.float64)
        action, acts, _, _ = self.label(obs)
        return (action[0], acts[0]) if obs.ndim == 1 else (action, acts)

    def label(self, obs) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
        """``(action (N, 1), acts (N,), stand_on (N,), late (N,))`` for a batch: :meth:`__call__`'s
        two, :meth:`stand_on`'s mask and ``late``: the acting states in which the ship the
        teacher acts for (the nearest threat) is one the own ship stands on for and Rule
        17(a)(ii) has been reached, so it acts because the give-way vessel has not (the rarest
        of the teacher's labels); all from one reading of the geometry (what a learner that
        uses them needs per replay batch)."""
        obs = np.atleast_2d(np.asarray(obs, dtype=np.float64))
        if obs.shape[1] != self.obs_dim:
            raise ValueError(f"ColregsTeacher: expected {self.obs_dim} inputs, got {obs.shape[1]}")
        n = obs.shape[0]
        tr = obs[:, self._slice["traffic"]].reshape(n, self.slots, self.features)
        action = np.zeros((n, 1))
        acts = np.zeros(n, dtype=bool)
        stand_on = np.zeros(n, dtype=bool)
        late_rows = np.zeros(n, dtype=bool)
        rows = np.flatnonzero((tr[:, :, 0] > 0.5).any(axis=1))
        if rows.size == 0:
            return action, acts, stand_on, late_rows
        g = self._geometry(obs[rows])
        if self.rules_13d_17b:
            g = self._still_overtaken(g)
        present, d, chi_r, s_own, vel = g["present"], g["d"], g["chi_r"], g["s_own"], g["vel"]
        px, py, vtx, vty, beta_r = g["px"], g["py"], g["vtx"], g["vty"], g["beta_r"]
        overtaken = g["overtaken"]
        _, must_act, threat, hold = self._duties(g)
        any_threat = threat.any(axis=1)
        stand_on[rows] = hold.any(axis=1) & ~any_threat
        if not any_threat.any():
            return action, acts, stand_on, late_rows
        # Side: the nearest threat's (port only when overtaken from the starboard quarter).
        d_threat = np.where(threat, d, np.inf)
        k = np.argmin(d_threat, axis=1)
        i = np.arange(len(k))
        port = overtaken[i, k] & (beta_r[i, k] < math.pi)
        side = np.where(port, -1.0, 1.0)[:, None]
        # Smallest alteration that clears every threat: (m, slots, candidates).
        chi = chi_r[:, :, None] + side[:, :, None] * self.alterations[None, None, :]
        cx, cy = (
            vtx[:, :, None] - s_own[:, :, None] * np.cos(chi),
            vty[:, :, None] - s_own[:, :, None] * np.sin(chi),
        )
        dc, tc = self._cpa(px[:, :, None], py[:, :, None], cx, cy)
        # Every ship in sight counts (turning away from one must not close on another).
        worst = np.where((tc < 0.0) | ~present[:, :, None], np.inf, dc).min(
            axis=1
        )  # (m, candidates): the closest predicted CPA on each course
        if self.obstacle_clearance_m is not None:
            blocked = self._blocked(obs[rows], g, chi_r + side * self.alterations[None, :])
            worst = np.where(blocked, -np.inf, worst)
            any_threat = any_threat & ~blocked.all(axis=1)  # all blocked: silent (Rule 2(b))
        ok = worst >= self.clear_m  # a blocked course reads -inf
        # Acting as the stand-on vessel (Rule 17(a)(ii), (b): the give-way vessel has not acted
        # and the CPA is close): the alteration that best aids, the largest closest CPA.
        acting_as_stand_on = (must_act & (g["stand_on_cross"] | overtaken))[i, k]
        late = acting_as_stand_on & self.rules_13d_17b
        first = np.where(ok.any(axis=1) & ~late, ok.argmax(axis=1), worst.argmax(axis=1))
        desired = chi_r[:, 0] + side[:, 0] * self.alterations[first]  # from the bow
        r = vel[:, 2] * self.speed_ms / self.length_m
        delta = self.kp * _wrap_pi(desired) - self.kd * r
        a = np.clip(delta / self.max_rudder_rad, -1.0, 1.0)
        action[rows, 0] = np.where(any_threat, a, 0.0)
        acts[rows] = any_threat
        late_rows[rows] = any_threat & acting_as_stand_on
        return action, acts, stand_on, late_rows
