"""The COLREG evaluation battery: encounters drawn from a seed, run, and read per type.

``python -m smasv_mj.evaluate --battery colregs [--per-type N] [--seed S]``.

**Episodes.** Every episode is a scenario file (written out, loaded by ``smasv_mj.load``): open
sea, the own ship from (0, 0) heading north at 12 kn for a goal ``GOAL_NM`` (6 nm) ahead, time
limit ``TIME_LIMIT_MIN`` (45 min, 1.5 times the straight run), no unknown obstacle, and 1-3
target ships that hold their course and speed (``constant_course``: the give-way target never
gives way, so a stand-on own ship must eventually act). Episode types, ``per_type`` episodes
each (:data:`EPISODE_TYPES`):

* one target of each kind of :data:`KINDS`: ``head_on``, ``crossing_give_way`` (target on the
  starboard side), ``crossing_stand_on`` (port side), ``overtaking`` (own ship overtakes),
  ``overtaken``;
* ``two_ships`` and ``three_ships``: 2 and 3 targets of different kinds drawn at random;
* ``conflicting_duties``: one target the own ship must keep clear of (head-on, crossing
  give-way or overtaking) and one it stands on for (crossing stand-on, overtaken), meeting
  it at most 2 min apart.

**A target** of kind ``k`` is drawn by the training traffic's own sampler,
:func:`smasv_mj.traffic.encounters.sample_encounter` (its docstring has the geometry): a
meeting point on the own ship's route ``MEET_MIN`` (9-15 min) ahead, the target's course and
speed from the kind's ranges (5-20 kn), a miss distance under 0.4 times the safe distance
(always a risk of collision), kept when the COLREGs classifier sees kind ``k`` when the
target comes within radar range; every battery target holds course and speed. Further
targets of an episode meet the own ship within ``MEET_SPREAD_S`` (2 min) of the first: duties
that may conflict, as the training traffic draws them. Target ships pass through each other
(the task option ``traffic_contacts = False``): **traffic-to-traffic contacts are left out**,
and every contact the own ship has is its own.

**Seeds.** Type ``i``'s episodes come from a ``RandomState`` on an MT19937 state made by
``numpy.random.SeedSequence([BATTERY_ENTROPY, seed, i])``: streams of their own, apart from
every training and evaluation stream (the tasks' ``RandomState(episode seed)``), so no battery
episode is a training episode; another ``seed`` gives other geometries.

**Readings** per episode: the own ship's outcome; per target the realised CPA, the encounter
and its compliance score (:mod:`smasv_mj.evaluation.encounters`); the first avoidance
manoeuvre against the same episode with no target (:mod:`smasv_mj.evaluation.counterfactual`;
every battery episode has the same own ship and no random obstacle, so one twin run serves
them all); and for stand-on targets whether course and speed were held until action was
permitted (Rule 17(a)). :func:`summarise` aggregates per episode type and per encounter kind.
"""

from __future__ import annotations

import math
import tempfile
import time
from pathlib import Path

import numpy as np

from smasv_mj.colregs import SAFE_DISTANCE_M, ShipState
from smasv_mj.traffic.encounters import ENCOUNTER_KINDS
from smasv_mj.units import NAUTICAL_MILE_M, kn_to_ms, ms_to_kn

KINDS = ENCOUNTER_KINDS
"""Encounter kinds (the values of :class:`smasv_mj.colregs.Encounter`) the sampler draws."""
GIVE_WAY_KINDS = ("head_on", "crossing_give_way", "overtaking")
STAND_ON_KINDS = ("crossing_stand_on", "overtaken")
EPISODE_TYPES = (*KINDS, "two_ships", "three_ships", "conflicting_duties")
BATTERY_ENTROPY = 0x5EA7_C01E
"""Entropy word of the battery's seed streams (``SeedSequence([BATTERY_ENTROPY, seed, i])``)."""

OWN_SPEED_KN = 12.0
GOAL_NM = 6.0
TIME_LIMIT_MIN = 45.0
BOUNDS_NM = {"north_min_nm": -7.0, "north_max_nm": 14.0, "east_min_nm": -10.0, "east_max_nm": 10.0}
MEET_MIN = (9.0, 15.0)
"""When the own ship reaches the meeting point of a drawn target, minutes from the start."""
MEET_SPREAD_S = 120.0
"""Further targets of an episode meet the own ship within this of the first, s."""
MAX_DRAWS = 200
TASK_OPTIONS = {"traffic_contacts": False}
"""Task options of every battery episode: target ships pass through each other."""


class BatteryError(RuntimeError):
    """No geometry of the asked type fits after ``MAX_DRAWS`` draws."""


def own_start() -> ShipState:
    return ShipState(0.0, 0.0, 0.0, kn_to_ms(OWN_SPEED_KN))


def own_route_xy() -> np.ndarray:
    """The own ship's route, world (x east, y north) metres: straight north to the goal."""
    return np.array([(0.0, 0.0), (0.0, GOAL_NM * NAUTICAL_MILE_M)])


def draw_target(random: np.random.RandomState, kind: str, meet_s_m: float | None = None):
    """One constant-course target of ``kind`` meeting the own ship on its route: an
    :class:`~smasv_mj.traffic.encounters.EncounterSpec`."""
    from smasv_mj.traffic.encounters import EncounterError, sample_encounter

    if kind not in KINDS:
        raise ValueError(f"unknown encounter kind {kind!r}; kinds: {', '.join(KINDS)}")
    route = own_route_xy()
    speed = kn_to_ms(OWN_SPEED_KN)
    total_s = GOAL_NM * NAUTICAL_MILE_M / speed
    try:
        return sample_encounter(
            random,
            kind,
            route,
            speed,
            meet_fraction=(60.0 * MEET_MIN[0] / total_s, 60.0 * MEET_MIN[1] / total_s),
            meet_s_m=meet_s_m,
            behaviour_weights=(1.0, 0.0, 0.0),  # constant course
            max_tries=MAX_DRAWS,
        )
    except EncounterError as exc:
        raise BatteryError(str(exc)) from None


def episode_kinds(rng: np.random.RandomState, episode_type: str) -> list[str]:
    """The encounter kinds of one episode of ``episode_type``."""
    if episode_type in KINDS:
        return [episode_type]
    if episode_type == "two_ships":
        return [str(k) for k in rng.choice(KINDS, size=2, replace=False)]
    if episode_type == "three_ships":
        return [str(k) for k in rng.choice(KINDS, size=3, replace=False)]
    if episode_type == "conflicting_duties":
        return [str(rng.choice(GIVE_WAY_KINDS)), str(rng.choice(STAND_ON_KINDS))]
    raise ValueError(f"unknown episode type {episode_type!r}; types: {', '.join(EPISODE_TYPES)}")


def draw_episode(random: np.random.RandomState, episode_type: str, name: str) -> dict:
    """One battery episode of ``episode_type`` as a scenario table (module docstring)."""
    speed = kn_to_ms(OWN_SPEED_KN)
    drawn = []
    for kind in episode_kinds(random, episode_type):
        meet_s = None
        if drawn:
            meet_s = speed * (drawn[0].meet_time_s + random.uniform(-MEET_SPREAD_S, MEET_SPREAD_S))
        drawn.append(draw_target(random, kind, meet_s))
    return _scenario(name, episode_type, drawn)


def _scenario(name: str, episode_type: str, drawn) -> dict:
    own = own_start()
    targets = []
    for i, spec in enumerate(drawn):
        g = spec.start
        targets.append(
            {
                "name": f"ts{i + 1:02d}",
                "label": spec.kind,
                "behaviour": "constant_course",
                "speed_kn": round(ms_to_kn(g.speed), 4),
                "position": {"north_m": round(g.north, 2), "east_m": round(g.east, 2)},
                "course_deg": round(math.degrees(g.heading) % 360.0, 4),
            }
        )
    what = ", ".join(
        f"{d.kind} (meets at {d.meet_time_s / 60:.1f} min, miss {d.miss_distance_m:+.0f} m)"
        for d in drawn
    )
    return {
        "name": name,
        "description": f"COLREG battery, {episode_type}: {what}; targets hold course and speed.",
        "chart": "open_sea",
        "time_limit_min": TIME_LIMIT_MIN,
        "bounds": dict(BOUNDS_NM),
        "own": {
            "start": {"north_m": own.north, "east_m": own.east},
            "goal": {"north_nm": GOAL_NM, "east_m": 0.0},
            "speed_kn": OWN_SPEED_KN,
        },
        "targets": targets,
    }


def battery_episodes(
    per_type: int, seed: int, types: tuple[str, ...] = EPISODE_TYPES
) -> list[tuple[str, dict]]:
    """``per_type`` episodes of every type, drawn from the battery stream of ``seed``:
    [(episode type, scenario table)], types in :data:`EPISODE_TYPES` order. Every type has
    its own stream (``SeedSequence([BATTERY_ENTROPY, seed, type index])``), so a subset of
    types draws the same episodes as the full battery."""
    if per_type < 1:
        raise ValueError(f"--per-type must be >= 1, got {per_type}")
    if int(seed) < 0:
        raise ValueError(f"--seed must be >= 0 (a battery seed), got {seed}")
    unknown = [t for t in types if t not in EPISODE_TYPES]
    if unknown:
        raise ValueError(f"unknown episode type(s) {unknown}; types: {', '.join(EPISODE_TYPES)}")
    out = []
    for episode_type in [t for t in EPISODE_TYPES if t in types]:
        index = EPISODE_TYPES.index(episode_type)
        seq = np.random.SeedSequence([BATTERY_ENTROPY, int(seed), index])
        rng = np.random.RandomState(np.random.MT19937(seq))
        for i in range(per_type):
            name = f"battery_{episode_type}_{i:03d}"
            out.append((episode_type, draw_episode(rng, episode_type, name)))
    return out


# --------------------------------------------------------------------------- running
def run_battery(
    source,
    per_type: int,
    seed: int,
    log=print,
    folder: Path | None = None,
    types: tuple[str, ...] = EPISODE_TYPES,
    room_left: bool = False,
) -> dict:
    """Run the battery with ``source`` (a :class:`~smasv_mj.evaluation.PolicySource`), all
    of :data:`EPISODE_TYPES` or the subset ``types``; with ``room_left``, also read every
    stand-on encounter's :func:`smasv_mj.evaluation.room_left.room_left` (11 more runs each,
    each stand-on row gets a ``room_left`` entry).

    Returns ``{"episodes": [...], "by_type": {...}, "by_kind": {...}, ...}``; scenario files
    go to ``folder`` (default: a temporary folder)."""
    import smasv_mj
    from smasv_mj.evaluation.counterfactual import MANOEUVRE_THRESHOLD_RAD, read_against_twin
    from smasv_mj.evaluation.episode import run_episode
    from smasv_mj.evaluation.scenario_files import to_toml, without_targets, write_scenario

    t0 = time.perf_counter()
    folder = Path(folder) if folder is not None else Path(tempfile.mkdtemp(prefix="smasv_battery_"))
    twins: dict[str, object] = {}
    episodes = []
    for episode_type, data in battery_episodes(per_type, seed, types):
        name = data["name"]
        env = smasv_mj.load(str(write_scenario(data, folder, name)), seed=seed, **TASK_OPTIONS)
        rec = run_episode(env, source.make(env, "own"), seed=seed, policy_label=source.label)
        free_data = without_targets(data)
        key = to_toml(
            {
                k: v
                for k, v in free_data.items()
                if k not in ("name", "description", "counterfactual_of")
            }
        )
        if key not in twins:
            twin_env = smasv_mj.load(
                str(write_scenario(free_data, folder, f"{name}_no_targets")),
                seed=seed,
                **TASK_OPTIONS,
            )
            twins[key] = run_episode(
                twin_env, source.make(twin_env, "own"), seed=seed, policy_label=source.label
            )
        free = twins[key]
        fm, targets = read_against_twin(rec, free)
        for row, spec in zip(targets, data["targets"], strict=True):
            row["kind"] = spec["label"]
            if room_left and "stand_on" in row:
                from smasv_mj.evaluation.room_left import room_left as read_room

                row["room_left"] = read_room(
                    data, row["target"], free, folder=folder, seed=seed, task_options=TASK_OPTIONS
                ).as_dict()
        episodes.append(
            {
                "name": name,
                "type": episode_type,
                "outcome": rec.outcome,
                "ended_by": rec.ended_by,
                "steps": rec.steps,
                "sim_time_s": float(rec.t_s[-1]),
                "collision": rec.outcome == "collision",
                "traffic_contact": _traffic_contact(rec),
                "first_manoeuvre": fm,
                "targets": targets,
                "scenario": data,
                "wall_s": rec.wall_s,
            }
        )
        log(
            f"  {name}: {rec.outcome} ({rec.ended_by}), CPA "
            + ", ".join(f"{t['cpa_m']:.0f} m" for t in targets)
            + f", first manoeuvre {fm['side']}"
            + ("" if fm["t_s"] is None else f" at {fm['t_s'] / 60:.1f} min")
            + "".join(
                f", room left for {t['target']} {t['room_left']['best_cpa_m']:.0f} m"
                for t in targets
                if "room_left" in t
            )
            + f", {rec.wall_s:.1f} s"
        )
    return {
        "battery": "colregs",
        "policy": source.label,
        "seed": seed,
        "per_type": per_type,
        "types": [t for t in EPISODE_TYPES if t in types],
        "manoeuvre_threshold_deg": math.degrees(MANOEUVRE_THRESHOLD_RAD),
        "safe_distance_m": SAFE_DISTANCE_M,
        "room_left": bool(room_left),
        "twin_runs": len(twins),
        "episodes": episodes,
        "by_type": summarise(episodes, "type"),
        "by_kind": summarise(episodes, "kind"),
        "overall": summarise(episodes, None)["all"],
        "wall_s": time.perf_counter() - t0,
    }


def _traffic_contact(rec) -> bool:
    """Whether a target ship collided at a step where the own ship did not: a contact between
    target ships (``traffic_contacts = False`` should make it impossible)."""

    def ended_at(name: str) -> int | None:
        idx = np.flatnonzero(~rec.sailing[name])
        return int(idx[0]) if idx.size else None

    own_end = ended_at("own") if rec.outcomes.get("own") == "collision" else None
    for name in rec.ships:
        if name != "own" and rec.outcomes.get(name) == "collision":
            if ended_at(name) != own_end:
                return True
    return False


# --------------------------------------------------------------------------- reading
def _pct(xs, q):
    return float(np.percentile(xs, q)) if len(xs) else None


def _rate(flags):
    return float(np.mean(flags)) if len(flags) else None


def _group(episodes: list[dict], by: str | None) -> dict[str, tuple[list, list]]:
    """{group: (episodes, [(episode, target row)])}."""
    groups: dict[str, tuple[list, list]] = {}
    for ep in episodes:
        if by == "type":
            keys = [ep["type"]]
        elif by == "kind":
            keys = sorted({t["kind"] for t in ep["targets"]})
        else:
            keys = ["all"]
        for key in keys:
            eps, rows = groups.setdefault(key, ([], []))
            eps.append(ep)
            rows += [(ep, t) for t in ep["targets"] if by != "kind" or t["kind"] == key]
    return groups


def summarise(episodes: list[dict], by: str | None) -> dict:
    """Per group (episode type, encounter kind, or all): collision rate, CPA distribution
    (median, 10th percentile, share >= the safe distance), first manoeuvre (share to
    starboard / port / none, median time and range to the target then), mean compliance,
    stand-on hold (share held, median deviation before action was permitted)."""
    out = {}
    order = list(EPISODE_TYPES) if by == "type" else list(KINDS) if by == "kind" else ["all"]
    groups = _group(episodes, by)
    for key in [k for k in order if k in groups]:
        eps, rows = groups[key]
        cpas = [t["cpa_m"] for _, t in rows]
        sides = [e["first_manoeuvre"]["side"] for e in eps]
        t_fm = [e["first_manoeuvre"]["t_s"] for e in eps]
        t_fm = [t for t in t_fm if t is not None]
        r_fm = [t.get("range_at_first_manoeuvre_m") for _, t in rows]
        r_fm = [r for r in r_fm if r is not None]
        comp = [t["compliance"] for _, t in rows if t["compliance"] is not None]
        so = [t["stand_on"] for _, t in rows if "stand_on" in t]
        alone = [s for s in so if not s.get("with_give_way_duty", False)]
        room = [t["room_left"] for _, t in rows if "room_left" in t]
        after = [t["manoeuvre_after_risk"]["side"] for _, t in rows if "manoeuvre_after_risk" in t]
        out[key] = {
            "episodes": len(eps),
            "encounters": len(rows),
            "collision_rate": _rate([e["collision"] for e in eps]),
            "arrived_rate": _rate([e["outcome"] == "arrived" for e in eps]),
            "traffic_contacts": int(sum(e["traffic_contact"] for e in eps)),
            "cpa_median_m": _pct(cpas, 50),
            "cpa_p10_m": _pct(cpas, 10),
            "cpa_safe_share": _rate([c >= SAFE_DISTANCE_M for c in cpas]),
            "first_starboard_share": _rate([s == "starboard" for s in sides]),
            "first_port_share": _rate([s == "port" for s in sides]),
            "first_none_share": _rate([s == "none" for s in sides]),
            # Per encounter: the first manoeuvre after risk with that ship appeared.
            "after_risk_encounters": len(after),
            "after_risk_starboard_share": _rate([s == "starboard" for s in after]),
            "first_time_median_s": _pct(t_fm, 50),
            "first_range_median_m": _pct(r_fm, 50),
            "compliance_mean": float(np.mean(comp)) if comp else None,
            "stand_on_encounters": len(so),
            "stand_on_held_share": _rate([s["held"] for s in so]),
            # From the moment risk appeared (counterfactual.stand_on_hold): absent in older files.
            "stand_on_held_since_risk_share": _rate(
                [s["held_since_risk"] for s in so if "held_since_risk" in s]
            ),
            "stand_on_deviation_median_deg": _pct([s["max_deviation_deg"] for s in so], 50),
            "stand_on_only_encounters": len(alone),
            "stand_on_only_held_share": _rate([s["held"] for s in alone]),
            **(
                {
                    "room_left_encounters": len(room),
                    "room_left_reachable_share": _rate([r["reachable"] for r in room]),
                    "room_left_best_cpa_median_m": _pct([r["best_cpa_m"] for r in room], 50),
                    "cpa_safe_within_reach_share": _rate(
                        [t.get("room_left", {}).get("reachable", True) for _, t in rows]
                    ),
                }
                if room
                else {}
            ),
        }
    return out


def report_markdown(res: dict) -> str:
    """The battery's tables (per episode type, per encounter kind) as markdown."""

    def pc(x):
        return "–" if x is None else f"{100 * x:.0f} %"

    def nm(x):
        return "–" if x is None else f"{x / NAUTICAL_MILE_M:.2f}"

    def mins(x):
        return "–" if x is None else f"{x / 60:.1f}"

    def f2(x):
        return "–" if x is None else f"{x:.2f}"

    head = (
        "| {g} | episodes | encounters | collision | arrived | CPA median, nm | CPA p10, nm "
        "| CPA >= 0.5 nm | 1st manoeuvre stbd / port / none | 1st at, min | range then, nm "
        "| stbd first after risk, per encounter (n) "
        "| compliance | stand-on held (n) | held, no give-way duty too (n) | held since risk "
        "| stand-on dev., deg |"
    )
    sep = "|---" * 17 + "|"

    def rows(table):
        for key, a in table.items():
            so = (
                "–"
                if not a["stand_on_encounters"]
                else f"{pc(a['stand_on_held_share'])} ({a['stand_on_encounters']})"
            )
            so_only = (
                "–"
                if not a["stand_on_only_encounters"]
                else f"{pc(a['stand_on_only_held_share'])} ({a['stand_on_only_encounters']})"
            )
            dev = a["stand_on_deviation_median_deg"]
            after = (
                "–"
                if not a["after_risk_encounters"]
                else f"{pc(a['after_risk_starboard_share'])} ({a['after_risk_encounters']})"
            )
            yield (
                f"| {key} | {a['episodes']} | {a['encounters']} | {pc(a['collision_rate'])} | "
                f"{pc(a['arrived_rate'])} | {nm(a['cpa_median_m'])} | {nm(a['cpa_p10_m'])} | "
                f"{pc(a['cpa_safe_share'])} | {pc(a['first_starboard_share'])} / "
                f"{pc(a['first_port_share'])} / {pc(a['first_none_share'])} | "
                f"{mins(a['first_time_median_s'])} | {nm(a['first_range_median_m'])} | "
                f"{after} | {f2(a['compliance_mean'])} | {so} | {so_only} | "
                f"{pc(a.get('stand_on_held_since_risk_share'))} | "
                f"{'–' if dev is None else f'{dev:.1f}'} |"
            )

    o = res["overall"]
    md = [
        f"# COLREG battery: `{res['policy']}`, seed {res['seed']}, {res['per_type']} per type",
        "",
        f"{o['episodes']} episodes, {o['encounters']} encounters, {res['wall_s']:.0f} s. "
        f"Collision {pc(o['collision_rate'])}; CPA >= 0.5 nm in {pc(o['cpa_safe_share'])}; "
        f"mean compliance {f2(o['compliance_mean'])}; traffic-to-traffic contacts "
        f"{o['traffic_contacts']}. First manoeuvre: the own ship's heading parts from the same "
        f"episode's with no target by more than {res['manoeuvre_threshold_deg']:.0f} deg "
        "(starboard positive), once per episode; per encounter: the first change of that "
        "deviation beyond the threshold after risk with that ship appeared (in a multi-ship "
        "episode the episode's first manoeuvre may be for another ship); stand-on held: that "
        "deviation stayed within the threshold until "
        'action was permitted (range <= 1 nm or TCPA <= 4 min); "no give-way duty too": '
        "over the stand-on encounters during which the own ship did not also have to keep out "
        "of the way of another target (Rule 17(a)(i) and Rules 13-16 then pull apart); "
        '"held since risk": the change of that deviation from the moment risk with that ship '
        "appeared stayed within the threshold (an earlier alteration for another ship left "
        "out).",
        "",
        "## Per episode type",
        "",
        head.format(g="type"),
        sep,
        *rows(res["by_type"]),
        "",
        "## Per encounter kind (every episode with a target of that kind)",
        "",
        head.format(g="kind"),
        sep,
        *rows(res["by_kind"]),
    ]
    if res.get("room_left") and o.get("room_left_encounters"):
        md += [
            "",
            "## Room left at Rule 17(a)(ii)",
            "",
            "Per stand-on encounter: the own ship holds its no-target twin's track with that "
            "target alone until action is permitted, then sails the best of ten rudder-only "
            "manoeuvres (hard or half rudder either side; hard-over turns of 45, 90, 135 deg "
            "either side, then held): `smasv_mj.evaluation.room_left`. *Reachable*: that "
            "best CPA >= 0.5 nm. *CPA >= 0.5 nm within reach*: every encounter except the "
            "stand-on ones where it is not (what holding and then acting could reach).",
            "",
            "| kind | stand-on encounters | reachable | best CPA median, nm "
            "| CPA >= 0.5 nm (policy) | CPA >= 0.5 nm within reach |",
            "|---|---|---|---|---|---|",
            *(
                f"| {key} | {a['room_left_encounters']} | {pc(a['room_left_reachable_share'])} "
                f"| {nm(a['room_left_best_cpa_median_m'])} | {pc(a['cpa_safe_share'])} "
                f"| {pc(a['cpa_safe_within_reach_share'])} |"
                for key, a in [*res["by_kind"].items(), ("all", o)]
                if a.get("room_left_encounters")
            ),
        ]
    return "\n".join(md) + "\n"
