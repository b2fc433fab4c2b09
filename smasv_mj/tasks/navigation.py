"""The navigation task: follow the A* route, avoid what the chart does not show, obey COLREGs.

dm_control's task contract (``initialize_episode``, ``before_step``, ``after_step``,
``get_observation``, ``get_reward``, ``get_termination``) on a :class:`ShipPhysics`.

* **Action**: one number in [-1, 1], the rudder command as a fraction of 20 deg (the paper's
  action space); positive turns the ship to starboard. It passes through the steering gear
  (rate limit, saturation) inside the hull adapter. NaN or inf raise ``ValueError``;
  out-of-range values are clipped, as the spec says.
* **Virtual target**: the next waypoint of the pruned A* route. It switches when the ship is
  inside the circle of acceptance, or has passed the waypoint (its along-track position is
  beyond it), so a missed waypoint is not punished (as in the paper).
* **Termination**: collision (land, charted hazard, unknown obstacle, another ship) or leaving
  the chart → discount 0 with the collision reward; the final goal reached → discount 0 with the
  reach reward; the time limit is a truncation (discount 1), handled by ``control.Environment``.
"""

from __future__ import annotations

import collections
import math

import numpy as np
from dm_control.suite import base

from smasv_mj import colregs
from smasv_mj.inputs import InputError
from smasv_mj.scene.hull import beam_hull_extent_m
from smasv_mj.tasks import reward as rw
from smasv_mj.tasks.colregs_reward import ColregsReward
from smasv_mj.tasks.config import TaskConfig
from smasv_mj.tasks.layout import SHIP_LENGTH_M, EpisodeSampler
from smasv_mj.tasks.world import (
    OWN_SHIP,
    PARKED_SHIP_XY_M,
    PARKED_XY_M,
    UNKNOWN_PREFIX,
    World,
)
from smasv_mj.units import wrap_to_pi

MAX_RUDDER_COMMAND_RAD = math.radians(20.0)
"""The paper's action range, +-20 deg of rudder."""
HULL_OUTLINE_BODY_M = (
    (58.0, 0.0),
    (-58.0, 0.0),
    (40.0, 9.0),
    (40.0, -9.0),
    (0.0, 9.0),
    (0.0, -9.0),
    (-58.0, 9.0),
    (-58.0, -9.0),
)
"""Points of the 116 m x 18 m hull (forward, starboard) checked against the chart for grounding."""
HULL_REACH_M = max(math.hypot(f, b) for f, b in HULL_OUTLINE_BODY_M)
"""Farthest outline point from the body origin, m."""

BEAM_HULL_EXTENT_M = beam_hull_extent_m()
"""(24,) beam origin to the collision box's edge along each beam, m: range minus it = hull gap."""
PROXIMITY_SCALE_M = SHIP_LENGTH_M
"""Length scale of the ``proximity`` observation, one ship length: exp(-gap / L)."""

TARGET_DISTANCE_CAP = 1.5
"""Where the ``relative`` observation's target distance saturates, in ``position_scale_m``
(radar radii, 3.5 nm): ``env_train``'s legs reach at most 1.41, so a longer leg (a sea area's,
a COLREG scenario's 26+ km) reads as the farthest target training has seen rather than a value
it never saw (it was 4.0 until 2026-12-15: the policy circled or left such legs)."""

OUTCOMES = ("sailing", "arrived", "collision", "grounding", "left_chart")
PARKED = "parked"
"""Outcome of a random-traffic slot not used this episode (never sails)."""

TRAFFIC_SLOTS_OBSERVED = 3
"""Other ships the ``traffic`` observation describes: the nearest ones inside radar range."""
TRAFFIC_FEATURES = 10
"""Numbers per observed ship (``Navigation.traffic_observation``)."""
TCPA_SCALE_S = 600.0
"""TCPA scale of the ``traffic`` observation (10 min), s."""
MIN_SPEED_COMMAND_FRACTION = 0.0
"""With ``speed_action``, an action of -1 commands this fraction of the planned speed."""


def _heading_error(psi: float, pos: np.ndarray, target: np.ndarray) -> float:
    """Heading minus the NED bearing from ``pos`` to ``target`` (world x east, y north), rad."""
    bearing = math.atan2(target[0] - pos[0], target[1] - pos[1])  # clockwise from north
    return wrap_to_pi(psi - bearing)


class Navigation(base.Task):
    """Sail a :class:`World`'s route to its final goal. See the module docstring."""

    def __init__(
        self,
        world: World,
        config: TaskConfig | None = None,
        random=None,
        target_policy=None,
    ):
        """Args:
        world: chart, ships, obstacles (smasv_mj.tasks.world).
        config: the task's TaskConfig.
        random: seed or RandomState for everything random in an episode.
        target_policy: for policy-driven target ships (multi-ship runs): a callable from
            an observation (this task's layout) to an action in [-1, 1], or a source for
            ``smasv_mj.agents.load_policy`` ("pretrained", a path); loaded on first use.
        """
        super().__init__(random=random)
        self._target_policy_source = target_policy
        self._target_policies: dict = {}
        self.world = world
        self.config = config or TaskConfig()
        self._w = self.config.reward
        self._terms = collections.OrderedDict((name, 0.0) for name in rw.TERM_NAMES)
        self._wp_index: dict[str, int] = {p.name: 1 for p in world.ships}
        self._outcome: dict[str, str] = {p.name: "sailing" for p in world.ships}
        self._unknown_xyr = np.zeros((0, 3))
        self._d_prev = 0.0
        self._target_prev = np.zeros(2)
        self._trackers: dict[str, colregs.EncounterTracker] = {}
        self._time_limit_s = math.inf
        self._command = 0.0
        self._colregs = ColregsReward(self.config.reward)
        self._sampler = EpisodeSampler(world, self.config)
        self._traffic: list = []  # this episode's drawn encounters (EncounterSpec)

    # ------------------------------------------------------------------ episode set-up
    def initialize_episode(self, physics):
        cfg = self.config
        layout = self._sampler.sample(self.random)
        self.world.apply_layout(layout)
        own = self.world.own
        length = float(np.sum(np.linalg.norm(np.diff(own.waypoints, axis=0), axis=1)))
        self._time_limit_s = max(
            cfg.time_limit_min_s, cfg.time_limit_factor * length / max(own.speed, 0.5)
        )
        scenario = self.world.scenario
        if scenario is not None and scenario.time_limit_s is not None:
            self._time_limit_s = float(scenario.time_limit_s)
        for plan in self.world.ships:
            psi = layout.own_heading if plan.name == OWN_SHIP else plan.heading
            physics.set_ship_state(plan.name, plan.start_xy[0], plan.start_xy[1], psi, plan.speed)
            physics.set_rudder_command(plan.name, 0.0)
            self._wp_index[plan.name] = 1
            self._outcome[plan.name] = "sailing"
        self._place_unknown_obstacles(physics, layout.unknown)
        self._place_traffic(physics, layout.traffic)
        self._trackers = {t.name: colregs.EncounterTracker() for t in self.world.targets}
        self._colregs.reset()
        for plan in self.world.targets:
            if hasattr(plan.behaviour, "reset"):
                plan.behaviour.reset()
        for controller in self._target_policies.values():
            if hasattr(controller, "reset"):
                controller.reset()
        physics.forward()
        for name in rw.TERM_NAMES:
            self._terms[name] = 0.0
        self._d_prev = self._distance_to_target(physics, OWN_SHIP)
        super().initialize_episode(physics)

    def _place_unknown_obstacles(self, physics, placed: np.ndarray):
        """Put this episode's unknown cylinders in their slots; park the unused slots."""
        rmin = self.config.unknown_obstacle_radius_m[0]
        for i in range(self.world.unknown_slots):
            name = f"{UNKNOWN_PREFIX}{i:02d}"
            if i < len(placed):
                x, y, r = placed[i]
            else:
                (x, y), r = PARKED_XY_M, rmin
            physics.place_cylinder(name, x, y, r)
        self._unknown_xyr = np.asarray(placed, dtype=float).reshape(-1, 3)

    def _place_traffic(self, physics, ships):
        """Sail this episode's drawn target ships from the traffic slots; park the rest."""
        slots = self.world.targets[len(self.world.targets) - self.world.traffic_slots :]
        self._traffic = [t.spec for t in ships]
        if not slots:
            return
        from smasv_mj.traffic import ConstantCourse, LateTurn, RuleFollowing
        from smasv_mj.traffic.encounters import BEHAVIOURS

        parked_x, parked_y = PARKED_SHIP_XY_M
        for k, plan in enumerate(slots):
            if k >= len(ships):
                physics.set_ship_state(plan.name, parked_x + 1000.0 * (k + 20), parked_y, 0.0, 0.0)
                self._outcome[plan.name] = PARKED
                continue
            spec = ships[k].spec
            st = spec.start
            start = (st.east, st.north)
            end = (
                st.east + 2.0 * (spec.meet_xy[0] - st.east),
                st.north + 2.0 * (spec.meet_xy[1] - st.north),
            )
            base = ConstantCourse(st.heading)
            if spec.behaviour == BEHAVIOURS[1]:
                behaviour = RuleFollowing(base, safe_distance_m=self._w.safe_distance_m)
            elif spec.behaviour == BEHAVIOURS[2]:
                behaviour = LateTurn(base, trigger_range_m=ships[k].trigger_range_m)
            else:
                behaviour = base
            plan.start_xy, plan.heading, plan.speed = start, st.heading, st.speed
            plan.waypoints = np.array([start, end], dtype=float)
            plan.behaviour = behaviour
            physics.set_ship_state(plan.name, start[0], start[1], st.heading, st.speed)
            self._outcome[plan.name] = "sailing"

    @property
    def traffic(self) -> list:
        """This episode's random target ships as drawn (``traffic.encounters.EncounterSpec``)."""
        return list(self._traffic)

    # ------------------------------------------------------------------ stepping
    def before_step(self, action, physics):
        action = np.asarray(action, dtype=float).reshape(-1)
        n_act = 2 if self.config.speed_action else 1
        if action.shape != (n_act,):
            raise InputError(f"action must have shape ({n_act},), got {action.shape}")
        a0 = float(action[0])
        if not (math.isfinite(a0) and (n_act == 1 or math.isfinite(float(action[1])))):
            raise InputError(f"action must be finite (a rudder command in [-1, 1]); got {action}")
        command = min(1.0, max(-1.0, a0)) * MAX_RUDDER_COMMAND_RAD
        if self._outcome.get(OWN_SHIP, "sailing") != "sailing":
            command = 0.0  # finished and out of the scene (a multi-ship run sails on)
        physics.set_rudder_command(OWN_SHIP, command)
        if n_act == 2 and self._outcome.get(OWN_SHIP, "sailing") == "sailing":
            # Speed: -1 -> MIN_SPEED_COMMAND_FRACTION of the planned speed, +1 -> all of it.
            frac = MIN_SPEED_COMMAND_FRACTION + (1.0 - MIN_SPEED_COMMAND_FRACTION) * 0.5 * (
                1.0 + float(np.clip(action[1], -1.0, 1.0))
            )
            physics.set_speed_command(OWN_SHIP, frac * self.world.own.speed)
        self._command = command
        self._drive_targets(physics)
        self._target_prev = self.virtual_target(OWN_SHIP).copy()
        self._d_prev = self._distance_to_target(physics, OWN_SHIP)

    def _drive_targets(self, physics):
        if not self.world.targets:
            return
        states = {p.name: physics.ship_state(p.name) for p in self.world.ships}
        t = physics.time()
        for plan in self.world.targets:
            if self._outcome[plan.name] != "sailing":
                continue
            others = [s for n, s in states.items() if n != plan.name]
            if plan.behaviour is None:  # policy-driven: the same observation as the own ship
                policy = self._target_policy(plan.name)
                action = np.asarray(policy(self.observation_for(physics, plan.name)))
                a = float(action.reshape(-1)[0])
                if not math.isfinite(a):
                    raise ValueError(f"target policy gave a non-finite action for {plan.name}")
                command = max(-1.0, min(1.0, a)) * MAX_RUDDER_COMMAND_RAD
            else:
                command = plan.behaviour.rudder_command(t, states[plan.name], others)
            physics.set_rudder_command(plan.name, float(command))

    def _policy_ships_sailing(self) -> bool:
        """Whether a policy-driven target ship (a ship of a multi-ship run) still sails."""

        def runs_policy(b) -> bool:  # the task's own policy (None) or a behaviour that says so
            return b is None or getattr(b, "runs_policy", False)

        return any(
            runs_policy(p.behaviour) and self._outcome[p.name] == "sailing"
            for p in self.world.targets
        )

    def _park(self, physics, plan) -> None:
        """Take a finished ship out of the scene (far away, stopped)."""
        k = [p.name for p in self.world.ships].index(plan.name)
        x, y = PARKED_SHIP_XY_M
        physics.set_ship_state(plan.name, x + 1000.0 * k, y, plan.heading, 0.0)

    def _advance_ships(self, physics) -> None:
        for plan in self.world.ships:
            if self._outcome[plan.name] == "sailing":
                self._advance_waypoint(physics, plan.name)
                self._outcome[plan.name] = self._check_outcome(physics, plan.name)
                if plan.name != OWN_SHIP and self._outcome[plan.name] != "sailing":
                    self._park(physics, plan)  # a target ship that arrived or failed leaves

    def after_step(self, physics):
        if self._outcome[OWN_SHIP] != "sailing":
            # A multi-ship run goes on after the own ship finished (get_termination): the
            # policy-driven ships sail on; the own ship has left the scene and earns nothing.
            self._advance_ships(physics)
            self._terms = dict.fromkeys(rw.TERM_NAMES, 0.0)
            return
        own_xy = physics.position_xy(OWN_SHIP)
        ranges = physics.lidar_ranges(OWN_SHIP)
        # R_c reads the target ships before any of them leaves the scene below.
        colregs_term = self._colregs_reward(physics)
        self._advance_ships(physics)
        outcome = self._outcome[OWN_SHIP]
        # Progress is measured against the target that was active during the step.
        d_now = float(np.hypot(*(self._target_prev - own_xy)))
        step = rw.StepInputs(
            d_prev_m=self._d_prev,
            d_now_m=d_now,
            yaw_error_rad=_heading_error(physics.heading(OWN_SHIP), own_xy, self._target_prev),
            nearest_return_m=float(ranges.min()),
            hull_gap_m=float(np.min(ranges - BEAM_HULL_EXTENT_M)),
            colregs=colregs_term,
            reached=outcome == "arrived",
            collided=outcome not in ("sailing", "arrived"),
        )
        self._terms.update(rw.reward_terms(self._w, step))
        if outcome != "sailing" and self._policy_ships_sailing():
            self._park(physics, self.world.own)

    def _advance_waypoint(self, physics, name):
        plan = self._plan(name)
        wps = plan.waypoints
        xy = physics.position_xy(name)
        i = self._wp_index[name]
        while i < len(wps) - 1:
            leg = wps[i] - wps[i - 1]
            passed = float(np.dot(xy - wps[i], leg)) > 0.0
            near = float(np.hypot(*(xy - wps[i]))) < self.config.waypoint_acceptance_m
            if not (near or passed):
                break
            i += 1
        self._wp_index[name] = i

    def _check_outcome(self, physics, name) -> str:
        xy = physics.position_xy(name)
        plan = self._plan(name)
        if float(np.hypot(*(xy - plan.waypoints[-1]))) < self.config.goal_radius_m:
            return "arrived"
        chart = self.world.chart
        (xmin, ymin, xmax, ymax) = chart.bounds_xy
        if not (xmin <= xy[0] <= xmax and ymin <= xy[1] <= ymax):
            return "left_chart"
        # The outline is checked only where land is within the hull's reach: the chart's
        # clearance is a lower bound, so skipping the check far from land changes nothing.
        if chart.land_clearance_m(float(xy[0]), float(xy[1])) <= HULL_REACH_M:
            psi = physics.heading(name)
            c, s = math.cos(psi), math.sin(psi)
            # body (forward, starboard) -> world (east, north): forward = (sin psi, cos psi),
            # starboard = (cos psi, -sin psi).
            pts = np.array(
                [(xy[0] + f * s + b * c, xy[1] + f * c - b * s) for f, b in HULL_OUTLINE_BODY_M]
            )
            if np.any(chart.land_mask_xy(pts[:, 0], pts[:, 1])):
                return "grounding"
        if physics.in_contact(name):
            return "collision"
        return "sailing"

    def _colregs_reward(self, physics) -> float:
        """R_c over the targets in radar range (``tasks.colregs_reward``): the largest term."""
        if not self.world.targets:
            return 0.0
        own = physics.ship_state(OWN_SHIP)
        t = physics.time()
        best = 0.0
        for plan in self.world.targets:
            if self._outcome[plan.name] != "sailing":
                continue
            target = physics.ship_state(plan.name)
            encounter = self._trackers[plan.name].update(own, target, t)
            term = self._colregs.term(plan.name, encounter, own, target)
            if abs(term) > abs(best):
                best = term
        return best

    def _policy(self):
        source = self._target_policy_source
        if source is None:
            source = "pretrained"
        if not callable(source):
            from smasv_mj.agents import load_policy  # torch only for policy-driven ships

            source = load_policy(source)
        self._target_policy_source = source
        return source

    def _target_policy(self, name: str):
        """The policy steering target ship ``name``: one instance per ship where the policy
        keeps state (``fresh``: a Rule 17 manoeuvre under way belongs to one ship)."""
        if name not in self._target_policies:
            source = self._policy()
            fresh = getattr(source, "fresh", None)
            self._target_policies[name] = fresh() if callable(fresh) else source
        return self._target_policies[name]

    # ------------------------------------------------------------------ reading
    def _plan(self, name):
        for plan in self.world.ships:
            if plan.name == name:
                return plan
        raise KeyError(name)

    def virtual_target(self, name: str = OWN_SHIP) -> np.ndarray:
        """The active waypoint of ship ``name``, world metres."""
        return self._plan(name).waypoints[self._wp_index[name]]

    def _distance_to_target(self, physics, name) -> float:
        return float(np.hypot(*(self.virtual_target(name) - physics.position_xy(name))))

    def observation_for(self, physics, name: str):
        """The observation of ship ``name`` (the own ship's, or a policy-driven target's)."""
        cfg = self.config
        obs = collections.OrderedDict()
        xy = np.asarray(physics.position_xy(name))
        target = self.virtual_target(name)
        ranges = physics.lidar_ranges(name)
        lidar = ranges / self._w.radar_radius_m
        if cfg.observation == "paper":
            obs["position"] = (xy / cfg.position_scale_m).astype(np.float64)
            obs["target"] = (target / cfg.position_scale_m).astype(np.float64)
            obs["lidar"] = lidar
            return obs
        psi = physics.heading(name)
        d = float(np.hypot(*(target - xy)))
        err = _heading_error(psi, xy, target)  # heading minus bearing: the target lies at -err
        u, v, r = physics.nu(name)
        speed = self._plan(name).speed or 1.0
        obs["target"] = np.array(
            [min(d / cfg.position_scale_m, TARGET_DISTANCE_CAP), math.sin(-err), math.cos(err)]
        )
        obs["lidar"] = lidar
        gap = np.maximum(ranges - BEAM_HULL_EXTENT_M, 0.0)
        obs["proximity"] = np.exp(-gap / PROXIMITY_SCALE_M)
        obs["velocity"] = np.array([u / speed, v / speed, r * SHIP_LENGTH_M / speed])
        obs["rudder"] = np.array([physics.rudder_angle(name) / MAX_RUDDER_COMMAND_RAD])
        obs["traffic"] = self.traffic_observation(physics, name)
        return obs

    def traffic_observation(self, physics, name: str) -> np.ndarray:
        """What an ARPA/AIS display tells ship ``name`` about the nearest other ships.

        ``TRAFFIC_SLOTS_OBSERVED`` rows, nearest first, of the sailing ships inside radar
        range (zeros beyond): present (1), range / radar radius, sin and cos of the relative
        bearing (clockwise from the bow), sin and cos of the other ship's heading minus this
        one's, the relative velocity (other minus this) along and across this ship's heading
        over its planned speed (clipped to +-4), DCPA / (4 S1) (clipped to 1) and
        TCPA / 10 min (clipped to +-1). The lidar sees a ship as an obstacle; this says where
        it is going, which the Rules need (head-on, crossing, overtaking)."""
        out = np.zeros((TRAFFIC_SLOTS_OBSERVED, TRAFFIC_FEATURES))
        if not self.world.targets:
            return out.ravel()
        me = physics.ship_state(name)
        radar = self._w.radar_radius_m
        rows = []
        for plan in self.world.ships:
            if plan.name == name or self._outcome[plan.name] != "sailing":
                continue
            other = physics.ship_state(plan.name)
            d = math.hypot(other.north - me.north, other.east - me.east)
            if d <= radar:
                rows.append((d, other))
        rows.sort(key=lambda r: r[0])
        speed = self._plan(name).speed or 1.0
        s1 = self._w.safe_distance_m
        cpsi, spsi = math.cos(me.heading), math.sin(me.heading)
        for k, (d, other) in enumerate(rows[:TRAFFIC_SLOTS_OBSERVED]):
            beta = colregs.relative_bearing(me, other)
            dpsi = other.heading - me.heading
            vn = other.speed * math.cos(other.heading) - me.speed * cpsi
            ve = other.speed * math.sin(other.heading) - me.speed * spsi
            along = (vn * cpsi + ve * spsi) / speed
            across = (-vn * spsi + ve * cpsi) / speed
            dcpa, tcpa = colregs.cpa(me, other)
            out[k] = (
                1.0,
                d / radar,
                math.sin(beta),
                math.cos(beta),
                math.sin(dpsi),
                math.cos(dpsi),
                min(4.0, max(-4.0, along)),
                min(4.0, max(-4.0, across)),
                min(1.0, dcpa / (4.0 * s1)),
                min(1.0, max(-1.0, tcpa / TCPA_SCALE_S)),
            )
        return out.ravel()

    def get_observation(self, physics):
        return self.observation_for(physics, OWN_SHIP)

    def get_reward(self, physics):
        return float(sum(self._terms.values()))

    @property
    def reward_terms(self) -> dict[str, float]:
        """The terms of the last step's reward by name (``reward.TERMS``; their sum is the
        reward)."""
        return dict(self._terms)

    @property
    def outcome(self) -> str:
        """The own ship's state: sailing, arrived, collision, grounding or left_chart."""
        return self._outcome.get(OWN_SHIP, "sailing")

    @property
    def outcomes(self) -> dict[str, str]:
        """Every ship's state (multi-ship runs)."""
        return dict(self._outcome)

    @property
    def unknown_obstacles(self) -> np.ndarray:
        """(k, 3) array of this episode's unknown cylinders: x_m, y_m, radius_m."""
        return self._unknown_xyr.copy()

    @property
    def cylinders(self) -> np.ndarray:
        """(k, 3) array of every cylinder of this episode (charted point hazards, scenario
        obstacles, then the unknown ones): x_m, y_m, radius_m."""
        world = self.world
        cyl = [(h.x_m, h.y_m, h.radius_m) for h in getattr(world.chart, "hazards", ())]
        cyl += [(o.x_m, o.y_m, o.radius_m) for o in world.obstacles]
        cyl += [tuple(u) for u in self._unknown_xyr]
        return np.asarray(cyl, dtype=float).reshape(-1, 3)

    def get_termination(self, physics):
        # The episode ends when the own ship has finished, or in a multi-ship run (targets
        # driven by the policy) when every ship running the policy has: "every ship arrives".
        if self._outcome.get(OWN_SHIP, "sailing") != "sailing" and not self._policy_ships_sailing():
            return 0.0
        if physics.time() >= self._time_limit_s:
            return 1.0  # the time limit truncates: discount 1, the return is bootstrapped
        return None

    @property
    def time_limit_s(self) -> float:
        """This episode's time limit (route length / speed x factor), seconds."""
        return self._time_limit_s

    def action_spec(self, physics):
        from dm_env import specs

        if self.config.speed_action:
            return specs.BoundedArray((2,), np.float64, -1.0, 1.0, name="rudder_and_speed_command")
        return specs.BoundedArray((1,), np.float64, -1.0, 1.0, name="rudder_command")
