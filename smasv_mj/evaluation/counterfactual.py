"""The first avoidance manoeuvre, read against the same episode with no target ship.

A policy's heading wanders for reasons of its own (its first minute's swing onto the route,
unknown obstacles, the route's turns), so a heading change since risk appeared is not an
avoidance manoeuvre. The counterfactual reading: run the same episode (same seed, so the same
route and unknown obstacles, same policy) in a world with the target ships left out, and
compare the own ship's headings at equal times:

    dev(t) = wrap(psi_with_targets(t) - psi_without(t))          (starboard positive)

* **first manoeuvre**: the first sample with ``|dev| > MANOEUVRE_THRESHOLD_RAD`` (5 deg, far
  below Rule 8(b)'s "readily apparent" 30 deg; the two runs agree exactly, ``dev = 0``, until
  the lidar first sees a target: measured on a battery crossing with the shipped policy);
  its *side* is the sign of ``dev`` there (starboard > 0), with its time and the range to
  every target then. None if the two headings never part by more than the threshold.
* **per encounter** (:func:`manoeuvre_after`): for each target with which risk appeared, the
  first manoeuvre made after that moment (the deviation's change since then beyond the
  threshold), and its side: in a multi-ship episode the episode's first manoeuvre may be for
  another ship.
* **stand-on hold** (Rule 17(a)(i): the stand-on vessel keeps her course and speed until the
  give-way vessel plainly fails to act): for a target the own ship stands on for, the largest
  ``|dev|`` and speed difference before the give-way vessel's CPA becomes critical: the first
  sample after risk appears where range <= ``r_stand_on_act_m`` (1 nm) or TCPA <=
  ``t_stand_on_act_s`` (4 min), the same moment :func:`smasv_mj.colregs.score_encounter`
  permits action from. *Held* means ``|dev|`` stayed within the manoeuvre threshold.
  *Held since risk* (``held_since_risk``) reads the same window from the moment risk with
  that ship appeared, as the change of ``dev`` since then: Rule 17(a)(i) binds from then on,
  and an own ship still off its twin's track after giving way to another ship earlier keeps
  the course it has. Both are reported; ``held`` is the stricter.
  A stand-on encounter is *conflicting* (``with_give_way_duty``) when the own ship also had
  to keep out of the way of another target during it (that target's encounter has the
  give-way role, risk with it began before this one's action became permitted and its CPA
  came after risk with this one began): Rule 17(a)(i) and Rules 13-16 then ask for
  opposite things, so the held share is also reported over the encounters without one.
  The give-way duty is read twice: on the episode, and on the situation as it stood before
  the own ship acted (:func:`twin_situation`: the no-target twin's own track against the
  target's; Rule 7 judges risk on that situation). A ship given way to early, at radar
  range, never comes into risk in the episode's reading, yet the own ship had the duty, and
  the alteration it made for it is no failure to stand on for the ship beside it. Each row
  carries its ``twin`` reading (role, risk from, CPA).

The twin world (:func:`twin_environment`) of a scenario is its file without the
``[[targets]]`` (:func:`~smasv_mj.evaluation.scenario_files.without_targets`): target
placements are resolved against the own ship, so its start, route and time limit are the
same, and the task draws the same unknown obstacles from the same seed. The twin of a task
with random traffic is the same task with ``traffic = (0, 0)``.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

from smasv_mj.tasks.world import OWN_SHIP
from smasv_mj.units import deg_to_rad, wrap_to_pi

MANOEUVRE_THRESHOLD_RAD = deg_to_rad(5.0)
"""|heading with targets - heading without| that counts as a manoeuvre: 5 deg."""


def heading_deviation(rec, free) -> tuple[np.ndarray, np.ndarray]:
    """(t_s, dev_rad) over the samples both records have: the own ship's heading with the
    targets minus without (wrapped to [-pi, pi), starboard positive)."""
    n = min(len(rec.t_s), len(free.t_s))
    if n and not np.allclose(rec.t_s[:n], free.t_s[:n]):
        raise ValueError("the two records are not sampled at the same times")
    psi = rec.ships[OWN_SHIP][:n, 2]
    psi0 = free.ships[OWN_SHIP][:n, 2]
    dev = wrap_to_pi(psi - psi0)
    return rec.t_s[:n], dev


@dataclass(frozen=True)
class FirstManoeuvre:
    """The first time the own ship's heading parts from its no-target twin's."""

    t_s: float | None
    side: str  # "starboard", "port" or "none"
    threshold_rad: float
    range_m: dict[str, float] = field(default_factory=dict)  # to each target in the scene
    max_starboard_rad: float = 0.0  # largest dev over the episode
    max_port_rad: float = 0.0  # largest -dev over the episode

    def as_dict(self) -> dict:
        return {
            "t_s": self.t_s,
            "side": self.side,
            "threshold_deg": math.degrees(self.threshold_rad),
            "range_m": dict(self.range_m),
            "max_starboard_deg": math.degrees(self.max_starboard_rad),
            "max_port_deg": math.degrees(self.max_port_rad),
        }


def first_manoeuvre(rec, free, threshold_rad: float = MANOEUVRE_THRESHOLD_RAD) -> FirstManoeuvre:
    """The first manoeuvre of ``rec`` against its no-target twin ``free`` (module docstring)."""
    t, dev = heading_deviation(rec, free)
    big = np.flatnonzero(np.abs(dev) > threshold_rad)
    stbd = float(max(dev.max(), 0.0)) if dev.size else 0.0
    port = float(max(-dev.min(), 0.0)) if dev.size else 0.0
    if big.size == 0:
        return FirstManoeuvre(None, "none", threshold_rad, {}, stbd, port)
    k = int(big[0])
    own = rec.ships[OWN_SHIP][k]
    ranges = {}
    for name in rec.ships:
        if name == OWN_SHIP or not rec.sailing_or_last(name)[k]:
            continue
        s = rec.ships[name][k]
        ranges[name] = float(math.hypot(s[0] - own[0], s[1] - own[1]))
    side = "starboard" if dev[k] > 0 else "port"
    return FirstManoeuvre(float(t[k]), side, threshold_rad, ranges, stbd, port)


@dataclass(frozen=True)
class StandOnHold:
    """How the own ship stood on for one target before the give-way vessel plainly failed."""

    target: str
    t_risk_s: float | None  # when risk with the target first appeared (None: never)
    t_critical_s: float | None  # when action became permitted (None: never before CPA)
    max_deviation_rad: float  # largest |dev| before then
    max_speed_change: float  # largest |u / u_twin - 1| before then
    held: bool  # max_deviation_rad <= the manoeuvre threshold
    # From the moment risk appeared: the largest change of dev since then (the course the own
    # ship had when the stand-on situation began, whatever it did before for other ships).
    max_deviation_since_risk_rad: float = 0.0
    held_since_risk: bool = True

    def as_dict(self) -> dict:
        return {
            "target": self.target,
            "t_risk_s": self.t_risk_s,
            "t_critical_s": self.t_critical_s,
            "max_deviation_deg": math.degrees(self.max_deviation_rad),
            "max_speed_change": self.max_speed_change,
            "held": self.held,
            "max_deviation_since_risk_deg": math.degrees(self.max_deviation_since_risk_rad),
            "held_since_risk": self.held_since_risk,
        }


def critical_index(own, tgt, mask, params) -> tuple[int | None, int | None]:
    """``(k_risk, k_critical)``: the first sample of the tracks ``own``, ``tgt`` ((n, 4)
    north, east, heading, speed) where ``mask`` is true and risk of collision appears, and
    the first one from there where the stand-on vessel may act (range <=
    ``params.r_stand_on_act_m`` or TCPA <= ``params.t_stand_on_act_s``: Rule 17(a)(ii)).
    ``None`` where it never happens."""
    from smasv_mj.colregs import ShipState, collision_risk, cpa

    k_risk = None
    for k in np.flatnonzero(mask):
        o, g = ShipState(*own[k]), ShipState(*tgt[k])
        if k_risk is None and collision_risk(
            o, g, safe_distance_m=params.safe_distance_m, horizon_s=params.horizon_s
        ):
            k_risk = int(k)
        if k_risk is None:
            continue
        _, tcpa = cpa(o, g)
        rng = math.hypot(g.north - o.north, g.east - o.east)
        if rng <= params.r_stand_on_act_m or tcpa <= params.t_stand_on_act_s:
            return k_risk, int(k)
    return k_risk, None


def stand_on_hold(
    rec, free, target: str, params=None, threshold_rad: float = MANOEUVRE_THRESHOLD_RAD
) -> StandOnHold:
    """The stand-on reading of ``target`` in ``rec`` against ``free`` (module docstring)."""

    from smasv_mj.colregs import ComplianceParams

    p = params or ComplianceParams()
    t, dev = heading_deviation(rec, free)
    n = len(t)
    mask = rec.sailing_or_last(target)[:n]
    own, tgt = rec.ships[OWN_SHIP][:n], rec.ships[target][:n]
    k_risk, k_crit = critical_index(own, tgt, mask, p)
    end = n if k_crit is None else k_crit
    before = slice(0, end)
    max_dev = float(np.abs(dev[before]).max()) if end > 0 else 0.0
    u = rec.ships[OWN_SHIP][:n, 3]
    u0 = np.maximum(free.ships[OWN_SHIP][:n, 3], 1e-9)
    max_du = float(np.abs(u[before] / u0[before] - 1.0).max()) if end > 0 else 0.0
    since = 0.0
    if k_risk is not None and end > k_risk:
        change = wrap_to_pi(dev[k_risk:end] - dev[k_risk])
        since = float(np.abs(change).max())
    return StandOnHold(
        target,
        None if k_risk is None else float(t[k_risk]),
        None if k_crit is None else float(t[k_crit]),
        max_dev,
        max_du,
        max_dev <= threshold_rad,
        since,
        since <= threshold_rad,
    )


def manoeuvre_after(rec, free, t_from_s: float, threshold_rad: float = MANOEUVRE_THRESHOLD_RAD):
    """The first manoeuvre *made after* ``t_from_s`` (s): the first later sample whose
    deviation from the twin has changed by more than ``threshold_rad`` since then, and its side
    (the sign of that change); ``{"t_s": None, "side": "none"}`` if none. What the episode's
    first manoeuvre cannot say in a multi-ship episode: whether the own ship, once risk with
    one ship appeared, altered to starboard *for it* (an earlier turn for another ship is
    already in the deviation at ``t_from_s`` and is taken out)."""
    t, dev = heading_deviation(rec, free)
    k0 = int(np.searchsorted(t, t_from_s - 1e-9))
    if k0 >= len(t):
        return {"t_s": None, "side": "none"}
    change = wrap_to_pi(dev[k0:] - dev[k0])
    big = np.flatnonzero(np.abs(change) > threshold_rad)
    if big.size == 0:
        return {"t_s": None, "side": "none"}
    k = int(big[0])
    return {"t_s": float(t[k0 + k]), "side": "starboard" if change[k] > 0 else "port"}


class _Situation:
    """The own ship's track from the no-target twin, the target ships' from the episode, over
    the samples both records have: the parts of an episode record the encounter reading uses."""

    def __init__(self, rec, free):
        n = min(len(rec.t_s), len(free.t_s))
        self.t_s = np.asarray(rec.t_s[:n])
        self.target_labels = getattr(rec, "target_labels", {})
        self.ships, self._masks = {}, {}
        for name in rec.ships:
            src = free if name == OWN_SHIP else rec
            self.ships[name] = src.ships[name][:n]
            self._masks[name] = np.asarray(src.sailing_or_last(name))[:n]

    def sailing_or_last(self, name: str) -> np.ndarray:
        return self._masks[name]


def twin_situation(rec, free) -> dict[str, dict]:
    """Per target: its encounter with the own ship as the situation stood had the own ship
    not acted (the twin's own track against the target's as sailed): ``{"role",
    "detected_at_s", "t_cpa_s", "cpa_m"}``. Exact for targets that hold their course; a target
    that reacted to the own ship is taken as it sailed."""
    from smasv_mj.evaluation.encounters import target_encounters

    out = {}
    for enc in target_encounters(_Situation(rec, free)):
        out[enc.target] = {
            "role": enc.role,
            "detected_at_s": enc.detected_at_s,
            "t_cpa_s": enc.t_cpa_s,
            "cpa_m": enc.cpa_m,
        }
    return out


def read_against_twin(rec, free) -> tuple[dict, list[dict]]:
    """Every COLREG reading of ``rec`` against its no-target twin ``free``: the first
    manoeuvre, and per target its encounter, CPA and compliance
    (:class:`~smasv_mj.evaluation.encounters.TargetEncounter`), the range to it at the first
    manoeuvre and, where the own ship stands on, :func:`stand_on_hold`. Plain dicts."""
    fm = first_manoeuvre(rec, free)
    rows = []
    for enc in rec.encounters:
        a = enc.as_dict()
        a["range_at_first_manoeuvre_m"] = fm.range_m.get(enc.target)
        if enc.detected_at_s is not None:  # once risk with this ship appeared
            a["manoeuvre_after_risk"] = manoeuvre_after(rec, free, enc.detected_at_s)
        if enc.role == "stand_on":
            a["stand_on"] = stand_on_hold(rec, free, enc.target).as_dict()
        rows.append(a)
    if any("stand_on" in a for a in rows):  # the twin's duties matter only beside a stand-on
        twin = twin_situation(rec, free)
        for a in rows:
            a["twin"] = twin.get(a["target"])
    for a in rows:
        if "stand_on" in a:
            a["stand_on"]["with_give_way_duty"] = give_way_duty_during(a, rows)
    return fm.as_dict(), rows


def give_way_duty_during(stand_on_row: dict, rows: list[dict]) -> bool:
    """Whether the own ship had to keep out of the way of another target while it stood on
    for ``stand_on_row``'s (module docstring: a *conflicting* stand-on encounter)."""
    so = stand_on_row["stand_on"]
    if so["t_risk_s"] is None:
        return False
    until = so["t_critical_s"] if so["t_critical_s"] is not None else stand_on_row["t_cpa_s"]
    for other in rows:
        if other is stand_on_row:
            continue
        # The episode's reading, then the situation before the own ship acted (module docstring).
        for reading in (other, other.get("twin") or {}):
            if reading.get("role") != "give_way":
                continue
            began = reading.get("detected_at_s")
            if began is not None and began <= until and reading["t_cpa_s"] >= so["t_risk_s"]:
                return True
    return False


def twin_environment(task: str, seed: int | None = None, folder=None, **task_kwargs):
    """The no-target twin of ``task``, loaded with ``seed`` and the same task options.

    A scenario (a shipped name or a ``.toml`` path): the same file without its targets,
    written to ``folder`` (default: a temporary folder). Any other task (random traffic,
    ``TaskConfig.traffic``): the same task with ``traffic = (0, 0)``; the task draws its
    traffic after its route and unknown obstacles, so those stay the same for one seed."""
    import tempfile
    from pathlib import Path

    import smasv_mj
    from smasv_mj.evaluation.scenario_files import (
        read_scenario_table,
        without_targets,
        write_scenario,
    )
    from smasv_mj.traffic import list_scenarios

    if not (task.endswith(".toml") or task in list_scenarios()):
        return smasv_mj.load(task, seed=seed, **{**task_kwargs, "traffic": (0, 0)})
    data = without_targets(read_scenario_table(task))
    if "counterfactual_of" in data:
        data["counterfactual_of"] = str(data.get("name") or Path(task).stem)
    folder = Path(folder) if folder is not None else Path(tempfile.mkdtemp(prefix="smasv_twin_"))
    path = write_scenario(data, folder, f"{Path(task).stem}_no_targets")
    return smasv_mj.load(str(path), seed=seed, **task_kwargs)
