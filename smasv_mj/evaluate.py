"""``python -m smasv_mj.evaluate``: the paper's three experiments for one policy.

    python -m smasv_mj.evaluate --policy pretrained --episodes 10 --out renders/eval
    python -m smasv_mj.evaluate --policy autopilot --quick

1. **Generalisation** (the paper's Sec. 4.3): the eight sea areas and ``chesapeake``, each
   with random unknown obstacles near the A* route, ``--episodes`` episodes (seeds
   ``--seed`` …): success (goal reached), collision, grounding, sailed length against the A*
   length, minimum distance to obstacles and to land.
2. **COLREG verification** (the paper's Table 4): ``env3_colregs``, ``env4_colregs``,
   ``env7_colregs``; per target ship the encounter detected (an
   :class:`~smasv_mj.colregs.EncounterTracker` over the recorded states), the action taken
   (side, degrees of course change, range when it began), the minimum distance and the
   compliance score (:func:`smasv_mj.colregs.score_encounter`).
3. **Multi-ship** (``multi_ship_3``, ``multi_ship_4``): every ship whose scenario says
   ``behaviour = "policy"`` runs the same policy as the own ship: does every ship reach its
   goal, and the minimum separation of every pair.

Writes ``report.md``, ``results.json`` and ``figures/*.png`` under ``--out``. ``--quick``: one
episode per area and at most ``--max-steps`` (default 2000) control steps per sea-area
episode, so long routes end truncated (``max_steps``) and their success is not judged; every
section is still produced. A task that fails to load or to run is reported in its section with
the error; the evaluation goes on.

Collision check: besides the task's own outcome, the report counts *geometric* contacts: the
hull centre came within the half beam (9 m) of a cylinder's edge. The two should agree; a
difference points at the task's contact detection.
"""

from __future__ import annotations

import argparse
import enum
import json
import math
import sys
import time
import traceback
from pathlib import Path

import numpy as np

from smasv_mj.cli import command_line

COLREG_SCENARIOS = ("env3_colregs", "env4_colregs", "env7_colregs")
MULTI_SHIP_SCENARIOS = ("multi_ship_3", "multi_ship_4")
HALF_BEAM_M = 9.0
QUICK_MAX_STEPS = 2000
NM = 1852.0


def sea_areas() -> list[str]:
    """The eight sea areas and chesapeake: every named chart except the training sea."""
    from smasv_mj.chart import list_charts

    return [c for c in list_charts() if c != "env_train"]


def add_arguments(p: argparse.ArgumentParser) -> None:
    p.add_argument(
        "--policy",
        default="pretrained",
        help="pretrained | autopilot | random | PATH (policy.pt, checkpoint.pt or run folder)",
    )
    p.add_argument("--episodes", type=int, help="episodes per sea area (default 5; --quick 1)")
    p.add_argument("--seed", type=int, default=0, help="first episode seed")
    p.add_argument("--out", type=Path, default=Path("renders/eval"))
    p.add_argument("--quick", action="store_true", help="small budget; every section still runs")
    p.add_argument(
        "--max-steps",
        type=int,
        help=f"control steps per episode at most (default: none; --quick: {QUICK_MAX_STEPS} for "
        "sea areas)",
    )
    p.add_argument("--areas", help="comma-separated subset of the sea areas")
    p.add_argument("--colregs", help="comma-separated COLREG scenarios (default env3,env4,env7)")
    p.add_argument("--multi", help="comma-separated multi-ship scenarios")
    p.add_argument("--no-figures", action="store_true", help="skip the PNG figures")


def _label(x) -> str:
    return str(x.value) if isinstance(x, enum.Enum) else str(x or "")


def _err(exc: BaseException) -> str:
    return f"{type(exc).__name__}: {exc}"


def _r(x, nd=1):
    return None if x is None or (isinstance(x, float) and not math.isfinite(x)) else round(x, nd)


# --------------------------------------------------------------------------- section 1
def run_areas(source, areas, episodes, seed, max_steps, fig_dir, log) -> dict:
    import smasv_mj
    from smasv_mj.evaluation import run_episode

    out = {}
    for area in areas:
        res = {"episodes": [], "error": None}
        out[area] = res
        for i in range(episodes):
            s = seed + i
            try:
                env = smasv_mj.load(area, seed=s)
                rec = run_episode(
                    env,
                    source.make(env, "own"),
                    task=area,
                    seed=s,
                    policy_label=source.label,
                    max_steps=max_steps,
                )
            except Exception as exc:  # noqa: BLE001 - reported, the evaluation goes on
                res["error"] = _err(exc)
                res["traceback"] = traceback.format_exc(limit=4)
                log(f"  {area} seed {s}: FAILED {_err(exc)}")
                break
            summ = rec.summary()
            summ["geometric_contact"] = bool(
                summ["min_d_cylinder_m"] is not None and summ["min_d_cylinder_m"] < HALF_BEAM_M
            )
            res["episodes"].append(summ)
            log(
                f"  {area} seed {s}: {rec.outcome} ({rec.ended_by}) after {rec.steps} steps, "
                f"sailed/A* {summ['sailed_over_route']:.3f}, {rec.wall_s:.1f} s"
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
def _states(arr):
    from smasv_mj.colregs import ShipState

    return [ShipState(*(float(v) for v in row)) for row in arr]


def analyse_encounter(rec, target: str) -> dict:
    """Encounter, action, minimum distance and compliance of the own ship against ``target``."""
    from smasv_mj.colregs import Encounter, EncounterTracker, score_encounter

    mask = rec.sailing_or_last(target)
    t = rec.t_s[mask]
    own = rec.ships["own"][mask]
    tgt = rec.ships[target][mask]
    rng = np.hypot(tgt[:, 0] - own[:, 0], tgt[:, 1] - own[:, 1])
    out = {"target": target, "samples": int(mask.sum()), "min_distance_m": float(rng.min())}
    tracker = EncounterTracker()
    detected = None
    for k, (o, g) in enumerate(zip(_states(own), _states(tgt), strict=True)):
        enc = tracker.update(o, g, float(t[k]))
        if enc is not Encounter.NONE and detected is None:
            detected = (enc.value, float(t[k]), float(rng[k]))
    out["encounter_detected"] = detected[0] if detected else "none"
    out["detected_at_s"] = detected[1] if detected else None
    out["detected_at_range_m"] = detected[2] if detected else None
    if len(t) < 2:
        out["compliance"] = None
        return out
    sc = score_encounter(t, own, tgt)
    f = sc.facts
    stbd = f.get("max_starboard_change_rad") or 0.0
    port = f.get("max_port_change_rad") or 0.0
    manoeuvre = f.get("t_manoeuvre_s")
    out.update(
        scored_encounter=sc.encounter.value,
        role=sc.role.value,
        compliance=float(sc.score),
        safety=float(sc.safety),
        penalties={k: float(v) for k, v in sc.penalties.items()},
        action_side=("none" if manoeuvre is None else ("starboard" if stbd >= port else "port")),
        action_deg=float(math.degrees(max(stbd, port))) if manoeuvre is not None else 0.0,
        starboard_deg=float(math.degrees(stbd)),
        port_deg=float(math.degrees(port)),
        action_at_s=manoeuvre,
        action_at_range_m=f.get("range_at_manoeuvre_m"),
        separation_at_cpa_m=f.get("separation_m"),
    )
    return out


def run_scenarios(source, names, seed, max_steps, fig_dir, log, *, multi: bool) -> dict:
    import smasv_mj
    from smasv_mj.evaluation import drive_targets_with, run_episode

    out = {}
    for name in names:
        res = {"error": None}
        out[name] = res
        try:
            env = smasv_mj.load(name, seed=seed)
            labels = {}
            scenario = env.task.world.scenario
            if scenario is not None:
                labels = {t.name: _label(getattr(t, "label", "")) for t in scenario.targets}
            taken = drive_targets_with(env, source)
            rec = run_episode(
                env,
                source.make(env, "own"),
                task=name,
                seed=seed,
                policy_label=source.label,
                max_steps=max_steps,
            )
        except Exception as exc:  # noqa: BLE001 - reported, the evaluation goes on
            res["error"] = _err(exc)
            res["traceback"] = traceback.format_exc(limit=4)
            log(f"  {name}: FAILED {_err(exc)}")
            continue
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
            res["targets"] = []
            for target in rec.ships:
                if target == "own":
                    continue
                a = analyse_encounter(rec, target)
                a["label"] = labels.get(target, "")
                res["targets"].append(a)
            log(
                f"  {name}: own {rec.outcome}; "
                + ", ".join(
                    f"{a['target']} {a['encounter_detected']} score {a['compliance']:.2f}"
                    if a.get("compliance") is not None
                    else f"{a['target']} -"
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
        "Distances are from the hull centre (midships): to a cylinder's edge, to the nearest "
        "land or forbidden cell of the chart raster (within one cell), centre to centre between "
        f"ships. *Geometric contact*: the centre came within the half beam ({HALF_BEAM_M:.0f} m) "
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
        "the recorded states (and the range then), the own ship's action (the side and size of "
        "its largest course change after risk appeared, and the range when it began), the "
        "minimum distance and the compliance score (`smasv_mj.colregs.score_encounter`, 0–1).",
        "",
        "| scenario | own outcome (ended by) | target | label | detected | at range, m | action "
        "| began at range, m | min distance, m | compliance | penalties |",
        "|---|---|---|---|---|---|---|---|---|---|---|",
    ]
    notes = []
    for name, res in results["colregs"].items():
        if res.get("error"):
            md.append(f"| {name} | failed | – | – | – | – | – | – | – | – | – |")
            notes.append(f"- `{name}` did not run: {res['error']}")
            continue
        for a in res["targets"]:
            action = (
                "none"
                if a.get("action_side") in (None, "none")
                else f"{a['action_side']} {a['action_deg']:.0f}°"
            )
            pen = ", ".join(f"{k} {v:.2f}" for k, v in (a.get("penalties") or {}).items() if v)
            comp = a.get("compliance")
            comp_s = "–" if comp is None else f"{comp:.2f}"
            if a.get("scored_encounter") == "none":
                comp_s = f"no risk ({comp_s})"
            md.append(
                f"| {name} | {res['episode']['outcome']} ({res['episode']['ended_by']}) | "
                f"{a['target']} | {a['label']} | "
                f"{a['encounter_detected']} | {_fmt_m(a['detected_at_range_m'])} | {action} | "
                f"{_fmt_m(a.get('action_at_range_m'))} | {_fmt_m(a['min_distance_m'])} | "
                f"{comp_s} | {pen or '–'} |"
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


def evaluate(args, log=print) -> dict:
    from smasv_mj.evaluation import policy_source

    t0 = time.perf_counter()
    episodes = args.episodes if args.episodes is not None else (1 if args.quick else 5)
    if episodes < 1:
        raise ValueError(f"--episodes must be >= 1, got {episodes}")
    max_areas = (
        args.max_steps if args.max_steps is not None else (QUICK_MAX_STEPS if args.quick else None)
    )
    out: Path = args.out
    fig_dir = None if args.no_figures else out / "figures"
    out.mkdir(parents=True, exist_ok=True)
    source = policy_source(args.policy, seed=args.seed)
    all_areas = sea_areas()
    areas = all_areas if not args.areas else [a.strip() for a in args.areas.split(",")]
    unknown = [a for a in areas if a not in all_areas]
    if unknown:
        raise ValueError(f"unknown sea area(s) {unknown}; known: {all_areas}")
    colregs = COLREG_SCENARIOS if not args.colregs else tuple(args.colregs.split(","))
    multi = MULTI_SHIP_SCENARIOS if not args.multi else tuple(args.multi.split(","))

    log(f"1. generalisation: {len(areas)} sea areas x {episodes} episode(s)")
    res_areas = run_areas(source, areas, episodes, args.seed, max_areas, fig_dir, log)
    log("2. COLREG verification scenarios")
    res_colregs = run_scenarios(
        source, colregs, args.seed, args.max_steps, fig_dir, log, multi=False
    )
    log("3. multi-ship scenarios")
    res_multi = run_scenarios(source, multi, args.seed, args.max_steps, fig_dir, log, multi=True)
    results = {
        "policy": source.label,
        "policy_spec": args.policy,
        "quick": bool(args.quick),
        "episodes": episodes,
        "seed": args.seed,
        "max_steps_areas": max_areas,
        "max_steps_scenarios": args.max_steps,
        "date": time.strftime("%Y-%m-%d %H:%M UTC", time.gmtime()),
        "command": "python -m smasv_mj.evaluate " + " ".join(sys.argv[1:]),
        "areas": res_areas,
        "colregs": res_colregs,
        "multi_ship": res_multi,
    }
    results["wall_s"] = time.perf_counter() - t0
    report = write_report(results, out)
    (out / "results.json").write_text(json.dumps(_jsonable(results), indent=1) + "\n")
    log(f"wrote {report}, {out / 'results.json'}" + ("" if fig_dir is None else f", {fig_dir}/"))
    return results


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
        results = evaluate(args)
    except (FileNotFoundError, ValueError) as exc:
        print(f"evaluate: {exc}", file=sys.stderr)
        return 2
    failed = failed_tasks(results)
    if failed:
        print(f"evaluate: {len(failed)} task(s) failed: {', '.join(failed)}", file=sys.stderr)
        return 1
    return 0


def failed_tasks(results) -> list[str]:
    """Names of the tasks whose section recorded an error (the exit status is 1 if any)."""
    if not isinstance(results, dict):
        return []
    return [
        name
        for section in ("areas", "colregs", "multi_ship")
        for name, res in (results.get(section) or {}).items()
        if isinstance(res, dict) and res.get("error")
    ]


if __name__ == "__main__":
    sys.exit(main())
