"""The room left to a stand-on ship when Rule 17(a)(ii) lets it act.

Rule 17(a)(i) asks the stand-on vessel to keep its course and speed; 17(a)(ii) lets it act
once the give-way vessel plainly fails to, and the battery reads that moment as the first
sample after risk appears with range <= 1 nm or TCPA <= 4 min
(:func:`~smasv_mj.evaluation.counterfactual.critical_index`, the thresholds of
:class:`~smasv_mj.colregs.ComplianceParams` that the compliance score and the stand-on hold
share). Against a give-way ship that never gives way (every battery target holds course and
speed), how much can the own ship still gain from there? This module measures it, so that a
CPA under the safe distance can be told apart: the policy's doing, or the geometry's and the
hull's once the ship has held as the Rules ask.

For one stand-on target of a battery episode (:func:`room_left`):

1. **The held run.** The episode with that target alone (the others left out), the own ship
   replaying its no-target twin's actions step by step: it sails exactly the twin's track,
   i.e. it holds its course and speed as Rule 17(a)(i) asks (the simulation is deterministic;
   a test checks the track is the twin's to 1e-9 m). Its CPA is ``held_cpa_m`` (no action at
   all) and its Rule 17(a)(ii) sample ``k`` is read on it.
2. **The manoeuvres.** The same run, replaying the twin's actions up to ``k`` and from there
   one of :data:`MANOEUVRES` for at most :data:`HORIZON_S` (15 min): rudder hard over or half
   either side, held; or a turn with the rudder hard over onto a course 45, 90 or 135 deg to
   either side of the heading at ``k``, then held there (the PD heading autopilot of
   :mod:`smasv_mj.traffic.autopilot`, saturated at the action range). Rudder only, the
   paper's action; no speed change.
3. ``best_cpa_m``: the largest CPA (closest centre-to-centre range over the run) any of them
   reaches; ``reachable``: ``best_cpa_m >= S1`` (0.5 nm).

``reachable = False`` says that none of these ten manoeuvres, begun at the moment the
battery permits action, keeps the safe distance: a policy that holds as the battery asks and
then acts as best it can cannot be expected to either (the set is not every manoeuvre there
is, so this is a reading, not a proof). The battery's ``cpa_safe_within_reach_share`` counts
every encounter except those: the CPA share that holding and then acting could reach.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from smasv_mj.tasks import MAX_RUDDER_COMMAND_RAD
from smasv_mj.tasks.world import OWN_SHIP
from smasv_mj.units import deg_to_rad, wrap_to_pi

HORIZON_S = 900.0
"""How long each manoeuvre is sailed after the Rule 17(a)(ii) point, s."""
MANOEUVRES: tuple[tuple[str, float], ...] = (
    *(("rudder", c) for c in (1.0, 0.5, -0.5, -1.0)),
    *(("turn", deg_to_rad(d)) for d in (45.0, 90.0, 135.0, -45.0, -90.0, -135.0)),
)
"""(kind, value): ``("rudder", c)`` holds action ``c`` (starboard positive); ``("turn", d)``
steers onto the heading at the Rule 17(a)(ii) point plus ``d`` rad and holds it."""


def manoeuvre_label(kind: str, value: float) -> str:
    if kind == "rudder":
        return f"rudder {value:+.1f}"
    return f"turn {math.degrees(value):+.0f} deg"


@dataclass(frozen=True)
class RoomLeft:
    """What the own ship could still do for one stand-on target (module docstring)."""

    target: str
    t_critical_s: float | None  # the Rule 17(a)(ii) point on the held track (None: never)
    range_at_critical_m: float | None
    held_cpa_m: float  # CPA with no action at all
    best_cpa_m: float
    best_manoeuvre: str  # "hold" where the point is never reached
    cpa_m: dict[str, float] = field(default_factory=dict)  # per manoeuvre
    safe_distance_m: float = 0.0

    @property
    def reachable(self) -> bool:
        return self.best_cpa_m >= self.safe_distance_m

    def as_dict(self) -> dict:
        return {
            "t_critical_s": self.t_critical_s,
            "range_at_critical_m": self.range_at_critical_m,
            "held_cpa_m": self.held_cpa_m,
            "best_cpa_m": self.best_cpa_m,
            "best_manoeuvre": self.best_manoeuvre,
            "reachable": self.reachable,
            "cpa_m": dict(self.cpa_m),
        }


class _Replay:
    """Replays ``actions[1:]`` (an :class:`~smasv_mj.evaluation.EpisodeRecord`'s ``action``
    column: row k is the action that led to sample k) for its first ``until`` steps, then
    flies ``manoeuvre`` (or, with none, keeps replaying and then holds the last action)."""

    def __init__(self, env, actions, until: int, manoeuvre: tuple[str, float] | None):
        from smasv_mj.traffic.autopilot import pd_gains

        self.env = env
        self.actions = np.asarray(actions, dtype=np.float64)[1:]
        self.until = int(until)
        self.manoeuvre = manoeuvre
        self.kp, self.kd = pd_gains()
        self.reset()

    def reset(self) -> None:
        self.k = 0
        self.course = None

    def __call__(self, observation=None) -> np.ndarray:
        k = self.k
        self.k += 1
        if self.manoeuvre is None or k < self.until:
            a = self.actions[min(k, len(self.actions) - 1)] if len(self.actions) else 0.0
            return np.array([a])
        kind, value = self.manoeuvre
        if kind == "rudder":
            return np.array([value])
        ph = self.env.physics
        psi = ph.heading(OWN_SHIP)
        if self.course is None:
            self.course = psi + value
        delta = self.kp * wrap_to_pi(self.course - psi) - self.kd * ph.nu(OWN_SHIP)[2]
        return np.array([max(-1.0, min(1.0, delta / MAX_RUDDER_COMMAND_RAD))])


def _cpa_with(rec, target: str, start: int = 0) -> float:
    mask = rec.sailing_or_last(target) & rec.sailing_or_last(OWN_SHIP)
    mask[:start] = False
    if not mask.any():
        return math.inf
    o, g = rec.ships[OWN_SHIP][mask], rec.ships[target][mask]
    return float(np.min(np.hypot(g[:, 0] - o[:, 0], g[:, 1] - o[:, 1])))


def held_track(data: dict, target: str, free, folder: Path, seed, task_options=None):
    """The held run (module docstring, step 1): the scenario ``data`` with ``target`` alone,
    the own ship replaying ``free``'s actions. Returns ``(record, env_and)``: its record, and
    ``env_and(manoeuvre, until) -> (env, controller)`` for the manoeuvre runs of the same file."""
    import smasv_mj
    from smasv_mj.evaluation.episode import run_episode
    from smasv_mj.evaluation.scenario_files import write_scenario

    alone = {**data, "targets": [t for t in data["targets"] if t["name"] == target]}
    if not alone["targets"]:
        raise KeyError(f"no target named {target!r} in scenario {data.get('name')!r}")
    path = write_scenario(alone, folder, f"{data['name']}_{target}_alone")
    opts = dict(task_options or {})

    def env_and(manoeuvre, until):
        env = smasv_mj.load(str(path), seed=seed, **opts)
        return env, _Replay(env, free.action, until, manoeuvre)

    env, ctl = env_and(None, 0)
    return run_episode(env, ctl, seed=seed, policy_label="held"), env_and


def room_left(
    data: dict, target: str, free, *, folder: Path, seed=None, task_options=None, params=None
) -> RoomLeft:
    """The room left to the own ship against ``target`` of scenario table ``data`` when
    Rule 17(a)(ii) lets it act, having held its no-target twin ``free``'s track until then
    (module docstring)."""
    from smasv_mj.colregs import ComplianceParams
    from smasv_mj.evaluation.counterfactual import critical_index
    from smasv_mj.evaluation.episode import run_episode

    p = params or ComplianceParams()
    held, env_and = held_track(data, target, free, Path(folder), seed, task_options)
    mask = held.sailing_or_last(target) & held.sailing_or_last(OWN_SHIP)
    _, k = critical_index(held.ships[OWN_SHIP], held.ships[target], mask, p)
    held_cpa = _cpa_with(held, target)
    if k is None:
        return RoomLeft(target, None, None, held_cpa, held_cpa, "hold", {}, p.safe_distance_m)
    o, g = held.ships[OWN_SHIP][k], held.ships[target][k]
    rng_k = float(math.hypot(g[0] - o[0], g[1] - o[1]))
    steps = k + int(math.ceil(HORIZON_S / held.dt_s))
    cpas = {}
    for m in MANOEUVRES:
        env, ctl = env_and(m, k)
        rec = run_episode(env, ctl, seed=seed, policy_label=manoeuvre_label(*m), max_steps=steps)
        cpas[manoeuvre_label(*m)] = _cpa_with(rec, target)
    best = max(cpas, key=cpas.get)
    return RoomLeft(
        target, float(held.t_s[k]), rng_k, held_cpa, cpas[best], best, cpas, p.safe_distance_m
    )
