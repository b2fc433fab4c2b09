"""``python -m smasv_mj.evaluate``: the paper's three experiments, and the COLREG battery.

    python -m smasv_mj.evaluate --policy pretrained --out renders/eval
    python -m smasv_mj.evaluate --policy autopilot --quick
    python -m smasv_mj.evaluate --battery colregs [--per-type N] [--seed S] [--json F]

1. **Generalisation** (the paper's Sec. 4.3): the eight sea areas and ``chesapeake``, each
   with random unknown obstacles (1-3) near the A* route, ``--episodes`` episodes (default
   20; seeds ``--seed`` ...). ``--routes legs`` (default): a leg of ``--leg-nm`` (10-30 nm)
   drawn inside the area for every episode (:mod:`smasv_mj.evaluation.legs`: start and goal
   on water at least the safe distance from land, joined by an A* route); ``--routes
   default``: the area's full default route (20-1,276 km, hours of simulation each). Success
   (goal reached), collision, grounding, sailed length against the A* length, minimum distance
   to obstacles and to land.
2. **COLREG verification** (the paper's Table 4): ``env3_colregs``, ``env4_colregs``,
   ``env7_colregs``; per target ship the encounter detected (an
   :class:`~smasv_mj.colregs.EncounterTracker` over the recorded states), the minimum distance,
   the compliance score (:func:`smasv_mj.colregs.score_encounter`), and the own ship's first
   avoidance manoeuvre read against the same episode with no target ship
   (:mod:`smasv_mj.evaluation.counterfactual`: side, time, range to each target then), and for
   stand-on targets whether course was held until action was permitted (Rule 17(a)).
3. **Multi-ship** (``multi_ship_3``, ``multi_ship_4``): every ship whose scenario says
   ``behaviour = "policy"`` runs the same policy as the own ship: does every ship reach its
   goal, and the minimum separation of every pair.

Writes ``report.md``, ``results.json`` and ``figures/*.png`` under ``--out``. ``--quick``: one
episode per area and at most ``--max-steps`` (default 2000) control steps per sea-area
episode, so long routes end truncated (``max_steps``) and their success is not judged; every
section is still produced. A task that fails to load or to run is reported in its section with
the error; the evaluation goes on, and the command exits 1 at the end.

``--battery colregs`` runs the COLREG evaluation battery instead
(:mod:`smasv_mj.evaluation.battery`): ``--per-type`` (default 5) encounters of every type
drawn from ``--seed``'s held-out stream, printed as tables per episode type and per encounter
kind (``--json F`` keeps every episode). ``--room-left`` also reads, per stand-on encounter,
the best CPA still reachable by a ship that held its course until Rule 17(a)(ii) permitted
action (:mod:`smasv_mj.evaluation.room_left`), and the CPA share within reach.

``--ray [ADDRESS]`` runs each sea area, scenario and battery episode type as a Ray task
(:mod:`smasv_mj.parallel`; a local Ray instance without ADDRESS) with the same results.

Collision check: besides the task's own outcome, the report counts *geometric* contacts: the
hull centre came within the half beam of a cylinder's edge. The two should agree; a
difference points at the task's contact detection.

Learned policies run with one torch thread: a small MLP per decision gains nothing from more,
and on a loaded machine two threads made it ten times slower.
"""

from __future__ import annotations

import argparse
import enum
import json
import math
import os
import sys
import tempfile
import time
import traceback
from pathlib import Path

import numpy as np

from smasv_mj.cli import command_line, report
from smasv_mj.units import m_to_nm

COLREG_SCENARIOS = ("env3_colregs", "env4_colregs", "env7_colregs")
MULTI_SHIP_SCENARIOS = ("multi_ship_3", "multi_ship_4")
QUICK_MAX_STEPS = 2000
ROUTES = ("legs", "default")
BATTERIES = ("colregs",)


def half_beam_m() -> float:
    """Half the hull's beam, from the hull model (a centre this close to an edge touches)."""
    from smasv_mj.tasks.navigation import BEAM_HULL_EXTENT_M

    return float(BEAM_HULL_EXTENT_M[len(BEAM_HULL_EXTENT_M) // 4])


def sea_areas() -> list[str]:
    """The eight sea areas and chesapeake: every named chart except the training sea."""
    from smasv_mj.chart import list_charts

    return [c for c in list_charts() if c != "env_train"]


def add_arguments(p: argparse.ArgumentParser) -> None:
    p.add_argument(
        "--policy",
        default="pretrained",
        help="pretrained | pretrained-static | autopilot | random | teacher | teacher-13d-17b | "
        "teacher-13d-17b-obstacles | PATH (policy.pt, checkpoint.pt or run folder)",
    )
    p.add_argument("--episodes", type=int, help="episodes per sea area (default 20; --quick 1)")
    p.add_argument("--seed", type=int, default=0, help="first episode seed (battery: its seed)")
    p.add_argument("--out", type=Path, default=Path("renders/eval"))
    p.add_argument("--quick", action="store_true", help="small budget; every section still runs")
    p.add_argument(
        "--max-steps",
        type=int,
        help=f"control steps per episode at most (default: none; --quick: {QUICK_MAX_STEPS} for "
        "sea areas)",
    )
    p.add_argument("--areas", help="comma-separated subset of the sea areas ('none': skip them)")
    p.add_argument(
        "--routes",
        choices=ROUTES,
        default="legs",
        help="sea areas: a leg drawn inside the area per episode (default) or its default route",
    )
    p.add_argument(
        "--leg-nm",
        default="10,30",
        help="MIN,MAX straight-line start-goal distance of a leg, nm (default 10,30)",
    )
    p.add_argument(
        "--colregs", help="comma-separated COLREG scenarios (default env3,env4,env7; 'none': skip)"
    )
    p.add_argument(
        "--multi", help="comma-separated multi-ship scenarios (default both; 'none': skip)"
    )
    p.add_argument("--no-figures", action="store_true", help="skip the PNG figures")
    p.add_argument(
        "--battery",
        choices=BATTERIES,
        help="run this evaluation battery instead of the three experiments",
    )
    p.add_argument(
        "--per-type", type=int, default=5, help="battery: episodes per encounter type (default 5)"
    )
    p.add_argument("--json", type=Path, help="battery: write every episode's readings here")
    p.add_argument(
        "--room-left",
        action="store_true",
        help="battery: also read, per stand-on encounter, the best CPA a ship that held until "
        "Rule 17(a)(ii) could still reach (smasv_mj.evaluation.room_left; 11 more runs each)",
    )
    from smasv_mj.parallel import add_ray_argument

    add_ray_argument(p)  # one Ray task per sea area, scenario or battery episode type


def _err(exc: BaseException) -> str:
    return f"{type(exc).__name__}: {exc}"


def _attempt(res: dict, what: str, log, fn):
    """``fn()``, or None with the error recorded in ``res`` and logged: a task that fails to
    load or run is reported in its section and the evaluation goes on."""
    try:
        return fn()
    except Exception as exc:  # noqa: BLE001 - reported, the evaluation goes on
        res["error"] = _err(exc)
        res["traceback"] = traceback.format_exc(limit=4)
        log(f"  {what}: FAILED {_err(exc)}")
        return None


def _leg_range_m(spec: str) -> tuple[float, float]:
    from smasv_mj.units import nm_to_m

    try:
        lo, hi = (float(v) for v in spec.split(","))
    except ValueError:
        raise ValueError(f"--leg-nm must be MIN,MAX in nm (e.g. 10,30), got {spec!r}") from None
    if not (math.isfinite(lo) and math.isfinite(hi) and 0 < lo <= hi):
        raise ValueError(f"--leg-nm must satisfy 0 < MIN <= MAX, got {spec!r}")
    return nm_to_m(lo), nm_to_m(hi)


# --------------------------------------------------------------------------- section 1
def _run(source, env, task: str, seed: int, max_steps):
    """One episode of ``source``'s own-ship controller through the one rollout."""
    from smasv_mj.evaluation import run_episode

    return run_episode(
        env,
        source.make(env, "own"),
        task=task,
        seed=seed,
        policy_label=source.label,
        max_steps=max_steps,
    )


def _area_env(area: str, seed: int, routes: str, leg_range_m, folder: Path):
    """The episode's environment: the area's default route, or a leg drawn from ``seed``."""
    import smasv_mj

    if routes == "default":
        return smasv_mj.load(area, seed=seed)
    from smasv_mj.chart import load as load_chart
    from smasv_mj.evaluation.legs import leg_scenario, sample_leg
    from smasv_mj.evaluation.scenario_files import write_scenario

    rng = np.random.default_rng([LEG_ENTROPY, seed])
    leg = sample_leg(load_chart(area), rng, leg_range_m)
    name = f"{area}_leg_{seed}"
    path = write_scenario(leg_scenario(area, leg, name), folder, name)
    return smasv_mj.load(str(path), seed=seed, unknown_obstacles=LEG_UNKNOWN_OBSTACLES)


LEG_ENTROPY = 0x1E65
"""Entropy word of the leg draws: ``default_rng([LEG_ENTROPY, episode seed])``."""
LEG_UNKNOWN_OBSTACLES = (1, 3)
"""Unknown obstacles per leg episode, (min, max): what the sea-area tasks place."""


def run_areas(source, areas, episodes, seed, max_steps, fig_dir, log, routes, leg_range_m, folder):

    hb = half_beam_m()
    out = {}
    for area in areas:
        res = {"episodes": [], "error": None}
        out[area] = res
        for i in range(episodes):
            s = seed + i

            def one(s=s, area=area):
                env = _area_env(area, s, routes, leg_range_m, folder)
                return _run(source, env, area, s, max_steps)

            rec = _attempt(res, f"{area} seed {s}", log, one)
            if rec is None:
                break
            summ = rec.summary()
            summ["geometric_contact"] = bool(
                summ["min_d_cylinder_m"] is not None and summ["min_d_cylinder_m"] < hb
            )
            res["episodes"].append(summ)
            log(
                f"  {area} seed {s}: {rec.outcome} ({rec.ended_by}) after {rec.steps} steps, "
                f"A* {m_to_nm(rec.route_length_m):.1f} nm, sailed/A* "
                f"{summ['sailed_over_route']:.3f}, {rec.wall_s:.1f} s"
            )
            if i == 0 and fig_dir is not None:
                from smasv_mj.viz import plots

                res["figure"] = str(plots.plot_episode(rec, fig_dir / f"area_{area}.png"))
        res["aggregate"] = _aggregate(res["episodes"])
    return out


def _aggregate(eps: list[dict]) -> dict:
    n = len(eps)
    if n == 0:
        return {"n": 0}
    judged = [e for e in eps if e["ended_by"] != "max_steps"]

    def rate(pred, pool):
        return sum(1 for e in pool if pred(e)) / len(pool) if pool else None

    mins = [e["min_d_cylinder_m"] for e in eps if e["min_d_cylinder_m"] is not None]
    lands = [e["min_d_land_m"] for e in eps if e["min_d_land_m"] is not None]
    finished = [e for e in eps if e["outcome"] == "arrived"]
    return {
        "n": n,
        "n_judged": len(judged),
        "success": rate(lambda e: e["outcome"] == "arrived", judged),
        "collision": rate(lambda e: e["outcome"] == "collision", judged),
        "grounding": rate(lambda e: e["outcome"] == "grounding", judged),
        "left_chart": rate(lambda e: e["outcome"] == "left_chart", judged),
        "time_limit": rate(lambda e: e["ended_by"] == "time_limit", judged),
        "truncated_by_budget": sum(1 for e in eps if e["ended_by"] == "max_steps"),
        "geometric_contact": rate(lambda e: e["geometric_contact"], eps),
        "sailed_over_route_arrived": (
            float(np.mean([e["sailed_over_route"] for e in finished])) if finished else None
        ),
        "progress_mean": float(np.mean([e["progress"] for e in eps])),
        "route_length_m": float(np.mean([e["route_length_m"] for e in eps])),
        "sailed_length_m": float(np.mean([e["sailed_length_m"] for e in eps])),
        "min_d_cylinder_m": min(mins) if mins else None,
        "min_d_land_m": min(lands) if lands else None,
    }


# --------------------------------------------------------------------------- section 2
def run_scenarios(source, names, seed, max_steps, fig_dir, log, *, multi: bool, folder) -> dict:
    import smasv_mj
    from smasv_mj.evaluation import drive_targets_with
    from smasv_mj.evaluation.counterfactual import read_against_twin, twin_environment

    def episode(env, name):
        return _run(source, env, name, seed, max_steps)

    out = {}
    for name in names:
        res = {"error": None}
        out[name] = res

        def one(name=name):
            env = smasv_mj.load(name, seed=seed)
            taken = drive_targets_with(env, source)
            return episode(env, name), taken

        got = _attempt(res, name, log, one)
        if got is None:
            continue
        rec, taken = got
        res["episode"] = rec.summary()
        res["policy_ships"] = ["own", *taken]
        if multi:
            names_ = list(rec.ships)
            pairs = {}
            for i, a in enumerate(names_):
                for b in names_[i + 1 :]:
                    m = rec.sailing_or_last(a) & rec.sailing_or_last(b)
                    d = np.hypot(*(rec.ships[a][m, :2] - rec.ships[b][m, :2]).T)
                    pairs[f"{a}-{b}"] = float(d.min()) if d.size else None
            res["outcomes"] = dict(rec.outcomes)
            res["all_arrived"] = all(v == "arrived" for v in rec.outcomes.values())
            res["min_separation_m"] = pairs
            res["min_separation_all_m"] = min(
                (v for v in pairs.values() if v is not None), default=None
            )
            log(
                f"  {name}: outcomes {rec.outcomes}, min separation "
                f"{res['min_separation_all_m']:.0f} m"
            )
        else:
            free = _attempt(
                res,
                f"{name} (no-target twin)",
                log,
                lambda name=name: episode(twin_environment(name, seed, folder), name),
            )
            if free is None:
                continue
            res["first_manoeuvre"], res["targets"] = read_against_twin(rec, free)
            fm = res["first_manoeuvre"]
            log(
                f"  {name}: own {rec.outcome}; first manoeuvre {fm['side']}"
                + ("" if fm["t_s"] is None else f" at {fm['t_s'] / 60:.1f} min")
                + "; "
                + ", ".join(
                    f"{a['target']} {a['encounter_detected']} CPA {a['cpa_m']:.0f} m"
                    + ("" if a["compliance"] is None else f" score {a['compliance']:.2f}")
                    for a in res["targets"]
                )
            )
        if fig_dir is not None:
            from smasv_mj.viz import plots

            res["figure"] = str(plots.plot_episode(rec, fig_dir / f"{name}.png", zoom="tracks"))
    return out


# --------------------------------------------------------------------------- report
def _fmt_rate(x):
    return "–" if x is None else f"{100 * x:.0f} %"


def _fmt_m(x):
    return "–" if x is None else f"{x:,.0f}"


def write_report(results: dict, out: Path) -> Path:
    md = [
        f"# Evaluation of `{results['policy']}`",
        "",
        f"{results['date']}; {'quick budget' if results['quick'] else 'full run'}: "
        f"{results['episodes']} episode(s) per sea area, seeds from {results['seed']}, "
        f"max steps per sea-area episode: {results['max_steps_areas'] or 'none (time limit)'}; "
        f"wall time {results['wall_s']:.0f} s. Command: `{results['command']}`",
        "",
        f"Sea-area routes: {results['routes_text']}.",
        "",
        "Distances are from the hull centre (midships): to a cylinder's edge, to the nearest "
        "land or forbidden cell of the chart raster (within one cell), centre to centre between "
        f"ships. *Geometric contact*: the centre came within the half beam "
        f"({half_beam_m():.0f} m) "
        "of a cylinder's edge. Success, collision and grounding rates are over the episodes "
        "that ended on their own (not cut by the step budget).",
        "",
        "## 1. Generalisation: sea areas with unknown obstacles",
        "",
        "| area | episodes | success | collision | grounding | time limit | cut by budget "
        "| geometric contact | A* route, km | sailed, km | sailed / A* (arrived) | progress "
        "| min d obstacle, m | min d land, m |",
        "|---|---|---|---|---|---|---|---|---|---|---|---|---|---|",
    ]
    if not results["areas"]:
        md[-2:] = ["Skipped (`--areas none`)."]
    errors = []
    for area, res in results["areas"].items():
        a = res.get("aggregate", {"n": 0})
        if res.get("error"):
            errors.append(f"- `{area}`: {res['error']}")
        if a.get("n", 0) == 0:
            md.append(f"| {area} | 0 | – | – | – | – | – | – | – | – | – | – | – | – |")
            continue
        ratio = a["sailed_over_route_arrived"]
        md.append(
            f"| {area} | {a['n']} | {_fmt_rate(a['success'])} | {_fmt_rate(a['collision'])} | "
            f"{_fmt_rate(a['grounding'])} | {_fmt_rate(a['time_limit'])} | "
            f"{a['truncated_by_budget']} | {_fmt_rate(a['geometric_contact'])} | "
            f"{a['route_length_m'] / 1000:.1f} | {a['sailed_length_m'] / 1000:.1f} | "
            f"{'–' if ratio is None else f'{ratio:.3f}'} | {100 * a['progress_mean']:.0f} % | "
            f"{_fmt_m(a['min_d_cylinder_m'])} | {_fmt_m(a['min_d_land_m'])} |"
        )
    if errors:
        md += ["", "Errors:", *errors]
    n_geo = sum(
        1 for r in results["areas"].values() for e in r["episodes"] if e["geometric_contact"]
    )
    n_col = sum(
        1 for r in results["areas"].values() for e in r["episodes"] if e["outcome"] == "collision"
    )
    if n_geo > n_col:
        md += [
            "",
            f"**Check the task's contact detection:** {n_geo} episode(s) had a geometric "
            f"contact with a cylinder but only {n_col} ended in a collision; the success rate "
            "above counts the others as successes.",
        ]
    figs = [(k, r["figure"]) for k, r in results["areas"].items() if r.get("figure")]
    if figs:
        md += ["", "Figures (first episode of each area: track on the chart, rudder, distances):"]
        md += [f"- [{k}]({Path(f).relative_to(out)})" for k, f in figs]

    md += [
        "",
        "## 2. COLREG verification scenarios (paper Table 4)",
        "",
        "Per target ship: the scenario's label, the encounter an `EncounterTracker` detected on "
        "the recorded states (and the range then), the own ship's first avoidance manoeuvre "
        "(the first time its heading parts by more than "
        f"{results.get('manoeuvre_threshold_deg', 5):.0f} deg from the same episode's with no "
        "target ship, starboard positive: side, minutes from the start, range to this target "
        "then), the closest approach (CPA), the compliance score "
        "(`smasv_mj.colregs.score_encounter`, 0–1) and, where the own ship stands on (Rule "
        "17(a)), the largest heading deviation from the no-target run before action was "
        "permitted (range <= 1 nm or TCPA <= 4 min).",
        "",
        "| scenario | own outcome (ended by) | target | label | detected | at range, m "
        "| first manoeuvre | range then, m | CPA, m | compliance | stand-on deviation "
        "| penalties |",
        "|---|---|---|---|---|---|---|---|---|---|---|---|",
    ]
    if not results["colregs"]:
        md[-4:] = ["Skipped (`--colregs none`)."]
    notes = []
    for name, res in results["colregs"].items():
        if res.get("error") or "targets" not in res:
            md.append(f"| {name} | failed | – | – | – | – | – | – | – | – | – | – |")
            notes.append(f"- `{name}` did not run: {res.get('error')}")
            continue
        fm = res["first_manoeuvre"]
        first = "none" if fm["t_s"] is None else f"{fm['side']} at {fm['t_s'] / 60:.1f} min"
        for a in res["targets"]:
            pen = ", ".join(f"{k} {v:.2f}" for k, v in (a.get("penalties") or {}).items() if v)
            comp = a.get("compliance")
            comp_s = "–" if comp is None else f"{comp:.2f}"
            if a.get("scored_encounter") == "none":
                comp_s = f"no risk ({comp_s})"
            so = a.get("stand_on")
            so_s = (
                "–"
                if so is None
                else f"{so['max_deviation_deg']:.1f}° ({'held' if so['held'] else 'not held'})"
            )
            md.append(
                f"| {name} | {res['episode']['outcome']} ({res['episode']['ended_by']}) | "
                f"{a['target']} | {a['label']} | "
                f"{a['encounter_detected']} | {_fmt_m(a['detected_at_range_m'])} | {first} | "
                f"{_fmt_m(a.get('range_at_first_manoeuvre_m'))} | {_fmt_m(a['cpa_m'])} | "
                f"{comp_s} | {so_s} | {pen or '–'} |"
            )
    if notes:
        md += ["", *notes]

    md += [
        "",
        "## 3. Multi-ship encounters (every ship runs the policy)",
        "",
        "| scenario | ships on the policy | ended by | outcomes | all reached their goals | "
        "min separation, m | per pair, m |",
        "|---|---|---|---|---|---|---|",
    ]
    if not results["multi_ship"]:
        md[-2:] = ["Skipped (`--multi none`)."]
    notes = []
    for name, res in results["multi_ship"].items():
        if res.get("error"):
            md.append(f"| {name} | – | – | failed | – | – | – |")
            notes.append(f"- `{name}` did not run: {res['error']}")
            continue
        outc = ", ".join(f"{k} {v}" for k, v in res["outcomes"].items())
        pairs = ", ".join(f"{k} {_fmt_m(v)}" for k, v in res["min_separation_m"].items())
        md.append(
            f"| {name} | {', '.join(res['policy_ships'])} | {res['episode']['ended_by']} | "
            f"{outc} | "
            f"{'yes' if res['all_arrived'] else 'no'} | {_fmt_m(res['min_separation_all_m'])} | "
            f"{pairs} |"
        )
    if notes:
        md += ["", *notes]
    path = out / "report.md"
    path.write_text("\n".join(md) + "\n")
    return path


def _jsonable(x):
    if isinstance(x, enum.Enum):
        return x.value
    if isinstance(x, dict):
        return {str(k): _jsonable(v) for k, v in x.items()}
    if isinstance(x, (list, tuple)):
        return [_jsonable(v) for v in x]
    if isinstance(x, (np.floating, float)):
        return None if not math.isfinite(float(x)) else float(x)
    if isinstance(x, (np.integer,)):
        return int(x)
    if isinstance(x, np.bool_):
        return bool(x)
    return x


def _subset(spec: str | None, default) -> tuple[str, ...]:
    """``--areas`` / ``--colregs`` / ``--multi``: unset or empty = every default one,
    ``none`` = skip the section, else the comma-separated names."""
    if spec is None or not spec.strip():
        return tuple(default)
    if spec.strip().lower() == "none":
        return ()
    return tuple(name.strip() for name in spec.split(",") if name.strip())


def check_output_path(path: Path, flag: str, *, folder: bool) -> None:
    """ValueError naming ``flag`` unless ``path`` can be written (a folder with ``folder``, else
    a file): checked before any episode runs, so that a long evaluation is never lost to an
    output path that cannot take it."""
    if folder:
        if path.exists() and not path.is_dir():
            raise ValueError(f"{flag} {path}: is an existing file; give a folder")
        return
    if path.is_dir():
        raise ValueError(f"{flag} {path}: is a folder; give a file name")
    parent = next((p for p in (path.parent, *path.parent.parents) if p.exists()), Path("."))
    if not parent.is_dir():
        raise ValueError(f"{flag} {path}: {parent} is an existing file, not a folder")
    if not os.access(parent, os.W_OK | os.X_OK):
        raise ValueError(f"{flag} {path}: the folder {parent} is not writable")


def evaluate(args, log=print) -> dict:
    from smasv_mj.evaluation import policy_source

    t0 = time.perf_counter()
    episodes = args.episodes if args.episodes is not None else (1 if args.quick else 20)
    if episodes < 1:
        raise ValueError(f"--episodes must be >= 1, got {episodes}")
    if args.max_steps is not None and args.max_steps < 1:
        raise ValueError(f"--max-steps must be >= 1, got {args.max_steps}")
    if args.seed < 0:
        raise ValueError(f"--seed must be >= 0 (episode seeds are non-negative), got {args.seed}")
    leg_range_m = _leg_range_m(args.leg_nm)
    max_areas = (
        args.max_steps if args.max_steps is not None else (QUICK_MAX_STEPS if args.quick else None)
    )
    all_areas = sea_areas()
    areas = list(_subset(args.areas, all_areas))
    unknown = [a for a in areas if a not in all_areas]
    if unknown:
        raise ValueError(f"unknown sea area(s) {unknown}; known: {all_areas}")
    colregs = _subset(args.colregs, COLREG_SCENARIOS)
    multi = _subset(args.multi, MULTI_SHIP_SCENARIOS)
    if not (areas or colregs or multi):
        raise ValueError("--areas, --colregs and --multi are all 'none': nothing to evaluate")
    check_output_path(args.out, "--out", folder=True)
    source = policy_source(args.policy, seed=args.seed)
    _one_torch_thread()
    out: Path = args.out
    fig_dir = None if args.no_figures else out / "figures"
    out.mkdir(parents=True, exist_ok=True)
    folder = Path(tempfile.mkdtemp(prefix="smasv_eval_"))

    routes_text = (
        "each area's default start, goal and A* route"
        if args.routes == "default"
        else f"a leg drawn per episode, {m_to_nm(leg_range_m[0]):g}-{m_to_nm(leg_range_m[1]):g} nm "
        "start to goal on water at least the safe distance from land, its A* route "
        "(smasv_mj.evaluation.legs)"
    )
    log(f"1. generalisation: {len(areas)} sea areas x {episodes} episode(s), {args.routes}")
    if args.ray is None:
        res_areas = run_areas(
            source, areas, episodes, args.seed, max_areas, fig_dir, log, args.routes, leg_range_m,
            folder,
        )  # fmt: skip
    else:
        res_areas = _on_ray(
            args, "areas", areas, episodes, args.seed, max_areas, fig_dir, args.routes, leg_range_m
        )
    log("2. COLREG verification scenarios")
    if args.ray is None:
        res_colregs = run_scenarios(
            source, colregs, args.seed, args.max_steps, fig_dir, log, multi=False, folder=folder
        )
    else:
        res_colregs = _on_ray(args, "colregs", colregs, args.seed, args.max_steps, fig_dir)
    log("3. multi-ship scenarios")
    if args.ray is None:
        res_multi = run_scenarios(
            source, multi, args.seed, args.max_steps, fig_dir, log, multi=True, folder=folder
        )
    else:
        res_multi = _on_ray(args, "multi", multi, args.seed, args.max_steps, fig_dir)
    from smasv_mj.evaluation.counterfactual import MANOEUVRE_THRESHOLD_RAD

    results = {
        "policy": source.label,
        "policy_spec": args.policy,
        "quick": bool(args.quick),
        "episodes": episodes,
        "seed": args.seed,
        "routes": args.routes,
        "routes_text": routes_text,
        "leg_range_m": list(leg_range_m),
        "max_steps_areas": max_areas,
        "max_steps_scenarios": args.max_steps,
        "manoeuvre_threshold_deg": math.degrees(MANOEUVRE_THRESHOLD_RAD),
        "date": time.strftime("%Y-%m-%d %H:%M UTC", time.gmtime()),
        "command": "python -m smasv_mj.evaluate " + " ".join(sys.argv[1:]),
        "areas": res_areas,
        "colregs": res_colregs,
        "multi_ship": res_multi,
    }
    results["wall_s"] = time.perf_counter() - t0
    results["failed"] = [
        name
        for section in (res_areas, res_colregs, res_multi)
        for name, r in section.items()
        if r.get("error")
    ]
    report = write_report(results, out)
    (out / "results.json").write_text(json.dumps(_jsonable(results), indent=1) + "\n")
    log(f"wrote {report}, {out / 'results.json'}" + ("" if fig_dir is None else f", {fig_dir}/"))
    return results


def battery(args, log=print) -> dict:
    """``--battery colregs``: run the battery, print its tables, write ``--json``."""
    from smasv_mj.evaluation import policy_source
    from smasv_mj.evaluation.battery import battery_episodes, report_markdown, run_battery

    battery_episodes(args.per_type, args.seed)  # a bad --per-type fails before the policy loads
    if args.json is not None:
        check_output_path(args.json, "--json", folder=False)
    source = policy_source(args.policy, seed=args.seed)
    _one_torch_thread()
    log(f"COLREG battery: {args.per_type} episode(s) per type, seed {args.seed}, {source.label}")
    if args.ray is None:
        res = run_battery(source, args.per_type, args.seed, log=log, room_left=args.room_left)
    else:
        res = _battery_on_ray(args)
    res["command"] = "python -m smasv_mj.evaluate " + " ".join(sys.argv[1:])
    log("")
    log(report_markdown(res))
    if args.json is not None:
        args.json.parent.mkdir(parents=True, exist_ok=True)
        args.json.write_text(json.dumps(_jsonable(res), indent=1) + "\n")
        log(f"wrote {args.json}")
    return res


def section_task(section: str, policy: str, seed: int, names: list, *rest) -> dict:
    """One part of an evaluation (``areas``, ``colregs``, ``multi`` or ``battery`` for the
    names given), with the policy loaded here: what ``--ray`` runs as one Ray task. The
    arguments after ``names`` are those of ``run_areas`` / ``run_scenarios`` / ``run_battery``
    after their names, less the log and the scratch folder."""
    from smasv_mj.evaluation import policy_source

    source = policy_source(policy, seed=seed)
    _one_torch_thread()
    folder = Path(tempfile.mkdtemp(prefix="smasv_eval_"))
    if section == "areas":
        episodes, first, max_steps, fig_dir, routes, leg_range_m = rest
        return run_areas(
            source, names, episodes, first, max_steps, fig_dir, print, routes, leg_range_m, folder
        )
    if section in ("colregs", "multi"):
        first, max_steps, fig_dir = rest
        multi = section == "multi"
        return run_scenarios(
            source, names, first, max_steps, fig_dir, print, multi=multi, folder=folder
        )
    if section == "battery":
        from smasv_mj.evaluation.battery import run_battery

        per_type, room_left = rest
        return run_battery(
            source, per_type, seed, log=print, folder=folder, types=tuple(names),
            room_left=room_left,
        )  # fmt: skip
    raise ValueError(f"unknown evaluation section {section!r}")


def _on_ray(args, section: str, names, *rest) -> dict:
    """``section`` with one Ray task per name; the results in the serial order."""
    from smasv_mj.parallel import map_runs

    rest = tuple(Path(r).resolve() if isinstance(r, Path) else r for r in rest)
    jobs = [(section, args.policy, args.seed, [name], *rest) for name in names]
    out: dict = {}
    for part in map_runs(section_task, jobs, ray_address=args.ray):
        out.update(part)
    return out


def _battery_on_ray(args) -> dict:
    """The COLREG battery with one Ray task per episode type, merged as ``run_battery``
    returns it (each type draws the same episodes as in the full battery; a no-target twin run
    shared by several types is run once per type)."""
    from smasv_mj.evaluation.battery import EPISODE_TYPES, summarise
    from smasv_mj.parallel import map_runs

    t0 = time.perf_counter()
    jobs = [
        ("battery", args.policy, args.seed, [t], args.per_type, args.room_left)
        for t in EPISODE_TYPES
    ]
    parts = map_runs(section_task, jobs, ray_address=args.ray)
    res = dict(parts[0])
    res["episodes"] = [e for part in parts for e in part["episodes"]]
    res["types"] = list(EPISODE_TYPES)
    res["twin_runs"] = sum(part["twin_runs"] for part in parts)
    res["by_type"] = summarise(res["episodes"], "type")
    res["by_kind"] = summarise(res["episodes"], "kind")
    res["overall"] = summarise(res["episodes"], None)["all"]
    res["wall_s"] = time.perf_counter() - t0
    return res


def _one_torch_thread() -> None:
    """One torch thread for a learned policy (module docstring); torch only if it is loaded."""
    torch = sys.modules.get("torch")
    if torch is not None:
        torch.set_num_threads(1)


@command_line
def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(
        prog="python -m smasv_mj.evaluate",
        description=__doc__,
        formatter_class=argparse.RawDescriptionHelpFormatter,
    )
    add_arguments(parser)
    args = parser.parse_args(argv)
    try:
        if args.battery:
            battery(args)
            return 0
        results = evaluate(args)
    except ValueError as exc:  # a bad option (the project's InputError is a ValueError too)
        return report(exc, "evaluate")
    if results["failed"]:
        print(
            f"evaluate: {len(results['failed'])} task(s) failed: {', '.join(results['failed'])} "
            "(errors in the report)",
            file=sys.stderr,
        )
        return 1
    return 0


if __name__ == "__main__":
    sys.exit(main())
