"""The one rollout: run an episode with a policy and record what every report needs.

:func:`run_episode` is the project's one episode loop: ``smasv_mj.evaluate`` and ``render`` run
their episodes through it, and it serves training's evaluations and the export as well (it
takes their gymnasium environments and flat observations). It returns an
:class:`EpisodeRecord`, taken once per control step (index 0 is the state after the reset):
every ship's state (north, east, heading, speed) and whether it is still sailing,
the own ship's rudder angle and command, the action, the reward and its terms, and the
nearest lidar return; the episode's cylinders, safe distance, outcome and how it ended; and
per target ship the realised CPA and the encounter (:mod:`smasv_mj.evaluation.encounters`).
Distances are computed afterwards from the track, vectorised:

* ``d_cylinder_m``: hull centre to the edge of the nearest cylinder (charted hazards, the
  scenario's obstacles and this episode's unknown obstacles), exact;
* ``d_land_m``: hull centre to the nearest land (or forbidden) cell of the chart raster, from
  a Euclidean distance transform of the grid, so within one cell (``chart.cell_m``); on a
  walled chart (Env-Train) the walls count as land;
* ``d_ship_m``: centre to centre to the nearest other ship still sailing.

A centre distance under about half the hull length to an edge is a hit (the hull is
``smasv_mj.tasks.navigation.SHIP_LENGTH_M`` long).
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass, field

import numpy as np

from smasv_mj.tasks.world import OWN_SHIP as OWN


@dataclass
class EpisodeRecord:
    """One recorded episode. Arrays have one row per control step, index 0 = after reset."""

    task: str
    seed: int | None
    policy: str
    dt_s: float
    t_s: np.ndarray
    ships: dict[str, np.ndarray]  # name -> (n, 4) north m, east m, heading rad, speed m/s
    sailing: dict[str, np.ndarray]  # name -> (n,) bool, still under way in the scene
    rudder_rad: np.ndarray
    rudder_command_rad: np.ndarray
    action: np.ndarray
    reward: np.ndarray
    terms: dict[str, np.ndarray]
    lidar_min_m: np.ndarray
    route_xy: np.ndarray  # the own ship's planned (A*) route, world x east, y north
    routes_xy: dict[str, np.ndarray]
    unknown_obstacles: np.ndarray  # (k, 3) x, y, r
    cylinders: np.ndarray  # (k, 3) every cylinder: hazards, scenario obstacles, unknown
    outcome: str
    outcomes: dict[str, str]
    ended_by: str  # "terminal", "time_limit" or "max_steps"
    time_limit_s: float
    d_cylinder_m: np.ndarray = field(default_factory=lambda: np.zeros(0))
    d_land_m: np.ndarray = field(default_factory=lambda: np.zeros(0))
    d_ship_m: np.ndarray = field(default_factory=lambda: np.zeros(0))
    chart: object | None = field(default=None, repr=False)
    wall_s: float = 0.0
    safe_distance_m: float = math.nan  # the task's S1
    target_labels: dict[str, str] = field(default_factory=dict)  # scenario labels
    encounters: list = field(default_factory=list)  # [TargetEncounter], one per target ship

    @property
    def success(self) -> bool:
        """The own ship reached its goal (the gymnasium adapter's ``info["success"]``)."""
        return self.outcome == "arrived"

    @property
    def collision(self) -> bool:
        """Collision, grounding or leaving the chart (``info["collision"]``)."""
        return self.outcome in ("collision", "grounding", "left_chart")

    @property
    def episode_return(self) -> float:
        """Sum of the rewards of the steps taken."""
        return float(self.reward[1:].sum())

    @property
    def closest_cylinder_m(self) -> float:
        """Closest approach of the hull centre to a cylinder's edge after any step, m (inf
        without cylinders)."""
        d = self.d_cylinder_m[1:]
        return float(d.min()) if d.size else math.inf

    @property
    def command_change(self) -> float:
        """Mean ``|a_t - a_(t-1)| / 2`` between decisions: the fraction of the action range
        the command moves per decision (a dithering policy scores high)."""
        a = self.action[1:]
        n = len(a)
        return float(np.abs(np.diff(a)).sum() / 2.0 / max(n - 1, 1)) if n else 0.0

    def encounter(self, target: str):
        """The :class:`~smasv_mj.evaluation.encounters.TargetEncounter` with ``target``."""
        for e in self.encounters:
            if e.target == target:
                return e
        raise KeyError(target)

    @property
    def steps(self) -> int:
        return len(self.t_s) - 1

    def xy(self, name: str = OWN) -> np.ndarray:
        """(n, 2) world track (x east, y north) of ship ``name``."""
        s = self.ships[name]
        return np.stack([s[:, 1], s[:, 0]], axis=1)

    def sailed_length_m(self, name: str = OWN) -> float:
        xy = self.xy(name)[self.sailing_or_last(name)]
        return float(np.sum(np.linalg.norm(np.diff(xy, axis=0), axis=1)))

    def sailing_or_last(self, name: str) -> np.ndarray:
        """Mask of the samples where ship ``name`` was in the scene: while sailing, and the
        step it arrived or failed unless the task had already parked it out of the scene."""
        m = self.sailing[name].copy()
        idx = np.flatnonzero(~m)
        if idx.size:
            k = idx[0]
            s = self.ships[name]
            # A ship moves metres per control step; a jump of kilometres is the task taking
            # a finished target ship out of the scene (parking it far away).
            parked = k > 0 and float(np.hypot(*(s[k, :2] - s[k - 1, :2]))) > 1000.0
            m[k] = not parked
            m[k + 1 :] = False
        return m

    @property
    def route_length_m(self) -> float:
        return float(np.sum(np.linalg.norm(np.diff(self.route_xy, axis=0), axis=1)))

    def summary(self) -> dict:
        """Plain numbers for JSON and tables (SI units)."""
        head = {
            "task": self.task,
            "seed": self.seed,
            "policy": self.policy,
            "outcome": self.outcome,
            "ended_by": self.ended_by,
            "steps": self.steps,
        }
        if OWN not in self.ships:
            return {**head, "return": self.episode_return, "wall_s": self.wall_s}
        sailed = self.sailed_length_m()
        route = self.route_length_m
        return {
            **head,
            "sim_time_s": float(self.t_s[-1]),
            "time_limit_s": float(self.time_limit_s),
            "route_length_m": route,
            "sailed_length_m": sailed,
            "sailed_over_route": sailed / route if route > 0 else float("nan"),
            "progress": self.progress(),
            "min_d_cylinder_m": _finite_min(self.d_cylinder_m),
            "min_d_land_m": _finite_min(self.d_land_m),
            "min_d_ship_m": _finite_min(self.d_ship_m),
            "min_lidar_m": _finite_min(self.lidar_min_m),
            "return": self.episode_return,
            "command_change": self.command_change,
            "unknown_obstacles": int(len(self.unknown_obstacles)),
            "outcomes": dict(self.outcomes),
            "cpa_m": {e.target: e.cpa_m for e in self.encounters},
            "wall_s": self.wall_s,
        }

    def progress(self) -> float:
        """Fraction of the route's straight-line start-goal distance made good, in [0, 1]."""
        start, goal = self.route_xy[0], self.route_xy[-1]
        total = float(np.hypot(*(goal - start)))
        if total <= 0:
            return 1.0
        left = float(np.hypot(*(goal - self.xy()[-1])))
        return float(np.clip(1.0 - left / total, 0.0, 1.0))


def _finite_min(a) -> float | None:
    a = np.asarray(a, float)
    a = a[np.isfinite(a)]
    return float(a.min()) if a.size else None


def estimated_steps(env) -> int:
    """Control steps the own ship needs for its route at its start speed (after reset)."""
    task = env.task
    wps = task.world.own.waypoints
    length = float(np.sum(np.linalg.norm(np.diff(wps, axis=0), axis=1)))
    speed = max(float(task.world.own.speed), 0.5)
    return int(math.ceil(length / speed / env.control_timestep()))


class _PolicyBehaviour:
    """A target ship steered by a policy: a traffic behaviour (``rudder_command``) that feeds
    the policy the task's observation of that ship (``task.observation_for``), the same
    layout the own ship's policy sees."""

    needs_observation = True
    runs_policy = True  # a ship of a multi-ship run (smasv_mj.traffic.behaviours)

    def __init__(self, controller, env, ship: str, max_rudder_rad: float):
        self.controller = controller
        self.env = env
        self.ship = ship
        self.max_rudder_rad = max_rudder_rad

    def reset(self):
        if hasattr(self.controller, "reset"):
            self.controller.reset()

    def rudder_command(self, t_s, me, others, observation=None):
        if observation is None:
            observation = self.env.task.observation_for(self.env.physics, self.ship)
        a = float(np.asarray(self.controller(observation), float).reshape(-1)[0])
        if not math.isfinite(a):
            raise ValueError(f"policy returned a non-finite action {a}")
        return max(-1.0, min(1.0, a)) * self.max_rudder_rad


def drive_targets_with(env, source, only_policy_targets: bool = True) -> list[str]:
    """Let ``source`` (a :class:`~smasv_mj.evaluation.PolicySource`) steer target ships.

    By default only the targets whose scenario says ``behaviour = "policy"`` (the multi-ship
    scenarios: "every ship runs the policy"). Returns the names of the ships it took over.
    """
    from smasv_mj.tasks import MAX_RUDDER_COMMAND_RAD

    taken = []
    scenario = env.task.world.scenario
    wanted = None
    if only_policy_targets and scenario is not None:
        wanted = {t.name for t in scenario.targets if getattr(t, "behaviour", "") == "policy"}
    for plan in env.task.world.targets:
        if wanted is not None and plan.name not in wanted:
            continue
        plan.behaviour = _PolicyBehaviour(
            source.make(env, plan.name), env, plan.name, MAX_RUDDER_COMMAND_RAD
        )
        taken.append(plan.name)
    return taken


def _unwrap(env):
    """(dm_control env or None, gymnasium env or None) behind ``env``."""
    if hasattr(env, "physics") and hasattr(env, "task") and hasattr(env, "control_timestep"):
        return env, None
    inner = getattr(getattr(env, "unwrapped", None), "dm_env", None)
    return inner, env


def run_episode(
    env,
    controller,
    *,
    seed: int | None = None,
    task: str = "",
    policy_label: str = "",
    max_steps: int | None = None,
    on_step: Callable[[int, object], None] | None = None,
) -> EpisodeRecord:
    """The one rollout: run one episode of ``env`` with ``controller`` and record it.

    Args:
        env: a ``smasv_mj.load`` dm_control environment, a gymnasium environment of one of
            our tasks (``smasv_mj.tasks.gym.make``, ``smasv_mj.agents.make_env``), or any
            other gymnasium environment (then only the action, reward, steps and end are
            recorded: no ships, no chart).
        controller: ``controller(observation) -> action``: the dm_env OrderedDict for a
            dm_control env, the flat float32 vector for a gymnasium env (a
            ``smasv_mj.agents.load_policy`` policy takes either; ``agent.act`` takes the
            flat one). Its ``reset()``, if any, is called after the environment's reset.
        seed: the episode's seed: the task's random state is reseeded with it before the
            reset (``np.random.RandomState(seed)``, what ``gym_env.reset(seed=seed)`` does),
            so the same seed gives the same episode through either API. ``None``: the
            episode continues the task's random stream.
        task, policy_label: labels for the record (default: the world's name, the
            controller's ``name``).
        max_steps: stop after this many control steps (``ended_by = "max_steps"``).
        on_step: ``on_step(k, env)`` after the reset (k = 0) and after every step k, with the
            dm_control environment where there is one (the video recorder renders here).
    """
    import time

    dm, gym_env = _unwrap(env)
    t0 = time.perf_counter()
    if gym_env is not None:
        obs, _ = gym_env.reset(seed=seed)
    else:
        if seed is not None:
            # dm_control tasks draw everything random from this RandomState (as the gymnasium
            # adapter's reset(seed=...) does).
            dm.task._random = np.random.RandomState(seed)
        obs = dm.reset().observation
    if hasattr(controller, "reset"):
        controller.reset()
    rows = _Rows(dm)
    rows.record(0.0, 0.0)
    if on_step is not None:
        on_step(0, dm if dm is not None else env)
    k = 0
    ended_by = None
    info: dict = {}
    while ended_by is None:
        if max_steps is not None and k >= max_steps:
            ended_by = "max_steps"
            break
        a = np.asarray(controller(obs), float).reshape(-1)
        if gym_env is not None:
            obs, r, terminated, truncated, info = gym_env.step(a)
            last = terminated or truncated
        else:
            ts = dm.step(a)
            obs, r, last = ts.observation, ts.reward, ts.last()
            terminated = last and ts.discount == 0.0
        k += 1
        rows.record(float(a[0]), float(r or 0.0))
        if on_step is not None:
            on_step(k, dm if dm is not None else env)
        if last:
            ended_by = "terminal" if terminated else "time_limit"
    rec = rows.finish(
        task=task,
        seed=seed,
        policy=policy_label or getattr(controller, "name", type(controller).__name__),
        ended_by=ended_by,
        info=info,
    )
    rec.wall_s = time.perf_counter() - t0
    return rec


class _Rows:
    """What :func:`run_episode` records each control step, then the record it makes."""

    def __init__(self, dm):
        self.dm = dm
        self.t, self.rud, self.cmd, self.act, self.rew, self.lid = [], [], [], [], [], []
        if dm is None:
            self.names, self.terms = [], {}
        else:
            from smasv_mj.tasks import TERM_NAMES

            self.names = list(dm.physics.ship_names())
            self.terms = {k: [] for k in TERM_NAMES}
        self.ship = {n: [] for n in self.names}
        self.sail = {n: [] for n in self.names}

    def record(self, action: float, reward: float) -> None:
        self.act.append(action)
        self.rew.append(reward)
        if self.dm is None:
            self.t.append(float(len(self.t)))
            return
        ph, tk = self.dm.physics, self.dm.task
        self.t.append(ph.time())
        outcomes = tk.outcomes
        for n in self.names:
            s = ph.ship_state(n)
            self.ship[n].append((s.north, s.east, s.heading, s.speed))
            self.sail[n].append(outcomes.get(n, "sailing") == "sailing")
        self.rud.append(ph.rudder_angle(OWN))
        self.cmd.append(ph.rudder_command(OWN))
        rt = tk.reward_terms
        for k in self.terms:
            self.terms[k].append(rt.get(k, 0.0))
        self.lid.append(float(ph.lidar_ranges(OWN).min()))

    def finish(self, *, task, seed, policy, ended_by, info) -> EpisodeRecord:
        n = len(self.t)
        arr = np.asarray
        common = dict(
            seed=seed,
            policy=policy,
            t_s=arr(self.t, float),
            action=arr(self.act, float),
            reward=arr(self.rew, float),
            ended_by=ended_by,
        )
        if self.dm is None:
            outcome = str(info.get("outcome", "terminated" if ended_by == "terminal" else ""))
            return EpisodeRecord(
                task=task or "gym",
                dt_s=1.0,
                ships={},
                sailing={},
                rudder_rad=np.zeros(n),
                rudder_command_rad=np.zeros(n),
                terms={},
                lidar_min_m=np.full(n, np.inf),
                route_xy=np.zeros((0, 2)),
                routes_xy={},
                unknown_obstacles=np.zeros((0, 3)),
                cylinders=np.zeros((0, 3)),
                outcome=outcome,
                outcomes={},
                time_limit_s=math.inf,
                **common,
            )
        tk = self.dm.task
        world = tk.world
        scenario = world.scenario
        labels = {}
        if scenario is not None:
            labels = {t.name: getattr(t.label, "value", "") or "" for t in scenario.targets}
        if ended_by == "time_limit" and tk.outcome != "sailing":
            ended_by = "terminal"
        common["ended_by"] = ended_by
        rec = EpisodeRecord(
            task=task or world.name,
            dt_s=float(self.dm.control_timestep()),
            ships={k: arr(v, float) for k, v in self.ship.items()},
            sailing={k: arr(v, bool) for k, v in self.sail.items()},
            rudder_rad=arr(self.rud, float),
            rudder_command_rad=arr(self.cmd, float),
            terms={k: arr(v, float) for k, v in self.terms.items()},
            lidar_min_m=arr(self.lid, float),
            route_xy=np.asarray(world.own.waypoints, float).copy(),
            routes_xy={p.name: np.asarray(p.waypoints, float).copy() for p in world.ships},
            unknown_obstacles=np.asarray(tk.unknown_obstacles, float).reshape(-1, 3),
            cylinders=tk.cylinders,
            outcome=tk.outcome,
            outcomes=dict(tk.outcomes),
            time_limit_s=float(tk.time_limit_s),
            chart=world.chart,
            safe_distance_m=float(tk.config.reward.safe_distance_m),
            target_labels=labels,
            **common,
        )
        _distances(rec)
        from smasv_mj.evaluation.encounters import target_encounters

        rec.encounters = target_encounters(rec)
        return rec


_LAND_DT: dict[int, np.ndarray] = {}


def land_distance_field(chart) -> np.ndarray | None:
    """Distance (m) from every cell centre to the nearest land cell; None if no land."""
    key = id(chart)
    if key in _LAND_DT:
        return _LAND_DT[key]
    import cv2

    water = (np.asarray(chart.grid) == 0).astype(np.uint8)
    if water.all():
        field_m = None
    else:
        field_m = cv2.distanceTransform(water, cv2.DIST_L2, 5).astype(float) * chart.cell_m
    _LAND_DT[key] = field_m
    return field_m


def _distances(rec: EpisodeRecord) -> None:
    xy = rec.xy(OWN)
    n = len(xy)
    if len(rec.cylinders):
        c = rec.cylinders
        d = np.hypot(xy[:, None, 0] - c[None, :, 0], xy[:, None, 1] - c[None, :, 1]) - c[None, :, 2]
        rec.d_cylinder_m = d.min(axis=1)
    else:
        rec.d_cylinder_m = np.full(n, np.inf)
    chart = rec.chart
    d_land = np.full(n, np.inf)
    if chart is not None:
        field_m = land_distance_field(chart)
        if field_m is not None:
            row, col = chart.cell_of(xy[:, 0], xy[:, 1])
            ny, nx = field_m.shape
            inside = (row >= 0) & (row < ny) & (col >= 0) & (col < nx)
            d_land[inside] = field_m[row[inside], col[inside]]
            d_land[~inside] = 0.0
        if getattr(chart, "walled", False):
            x0, y0, x1, y1 = chart.bounds_xy
            walls = np.minimum.reduce([xy[:, 0] - x0, x1 - xy[:, 0], xy[:, 1] - y0, y1 - xy[:, 1]])
            d_land = np.minimum(d_land, walls)
    rec.d_land_m = d_land
    others = [m for m in rec.ships if m != OWN]
    d_ship = np.full(n, np.inf)
    for m in others:
        s = rec.ships[m]
        d = np.hypot(s[:, 0] - rec.ships[OWN][:, 0], s[:, 1] - rec.ships[OWN][:, 1])
        d[~rec.sailing_or_last(m)] = np.inf
        d_ship = np.minimum(d_ship, d)
    rec.d_ship_m = d_ship
