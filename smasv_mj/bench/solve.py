"""``python -m smasv_mj.bench solve``: time to solve env_train, the default configuration beside
candidates, several seeds, in one run.

    python -m smasv_mj.bench solve --seeds 3 --budget-min 60 \\
        --config train/sac_env_train.toml --candidate MY.toml

Per (configuration, seed) it trains as ``python -m smasv_mj.train`` would (the file's settings;
the seed, the step cap and the evaluation interval from here) and every ``--check-every``
environment steps validates the deterministic policy (the one evaluation and policy files use)
on ``--validation-episodes`` episodes of the task, seeded ``episode_seed(seed, i, stream=3)``:
neither the training episodes (stream 0) nor the in-training evaluation's (stream 1). The run
has *solved* the task at the first validation whose success rate is ≥ ``--target``; it reports
the wall time to then (training and validations, and training alone), the training episodes
and steps to then. A run whose wall time passes ``--budget-min`` before that, or that reaches
``--max-steps``, has *not reached* the target, and says so.

It prints the machine: cores, the 1-minute load average at the start and end of every run and
the CPU time the run's process got over its wall time, so that a figure measured beside other
work says so. Every run's folder (``--out``) is an ordinary run folder; the validated policies
are its snapshots (``export RUN --snapshot STEP``). ``--ray [ADDRESS]`` runs the runs as Ray
tasks (one CPU each); by default they run one after another.
"""

from __future__ import annotations

import argparse
import json
import os
import resource
import sys
import time
from pathlib import Path

import numpy as np

from smasv_mj.cli import report
from smasv_mj.inputs import InputError

VALIDATION_STREAM = 3


def add_arguments(p: argparse.ArgumentParser) -> None:
    from smasv_mj.parallel import add_ray_argument

    p.add_argument("--seeds", type=int, default=3, help="N seeds per configuration")
    p.add_argument(
        "--first-seed",
        type=int,
        default=1,
        help="seeds FIRST..FIRST+N-1 (default 1): one seed per process, side by side",
    )
    p.add_argument(
        "--budget-min", type=float, default=60.0, help="wall-time budget per run, minutes"
    )
    p.add_argument(
        "--config",
        type=Path,
        default=Path("train/sac_env_train.toml"),
        help="the baseline: the default training configuration",
    )
    p.add_argument(
        "--candidate",
        type=Path,
        action="append",
        default=[],
        help="a configuration to measure beside the baseline (repeatable)",
    )
    p.add_argument("--task", default="env_train")
    p.add_argument("--target", type=float, default=0.95, help="validation success rate to reach")
    p.add_argument("--validation-episodes", type=int, default=100)
    p.add_argument(
        "--check-every", type=int, default=10_000, help="validate every this many env steps"
    )
    p.add_argument(
        "--max-steps", type=int, default=500_000, help="environment steps per run at most"
    )
    p.add_argument("--torch-threads", type=int, default=1)
    p.add_argument("--out", type=Path, help="output folder (default runs/solve_<time>)")
    add_ray_argument(p)


def _load_line() -> str:
    return f"{os.getloadavg()[0]:.2f}"


def _cpu_s() -> float:
    r = resource.getrusage(resource.RUSAGE_SELF)
    return r.ru_utime + r.ru_stime


def solve_one(config: str, overrides: dict, run_dir: str, validation: dict) -> dict:
    """Train one (configuration, seed) until the validation target or the budget; the record.
    A module-level function: serially and as a Ray task the same."""
    from smasv_mj.agents.runner import Trainer
    from smasv_mj.train import build_configs

    run, algo_cfg = build_configs(Path(config), dict(overrides))
    budget_s = validation["budget_min"] * 60.0
    checks: list[dict] = []
    t_start = time.perf_counter()
    cpu_start = _cpu_s()
    load_start = _load_line()
    state = {"solved": None, "over_budget": False, "validation_s": 0.0}

    class _Solve(Trainer):
        eval_stream = VALIDATION_STREAM

        def evaluate(self, stop=None, episodes=None):
            wall = time.perf_counter() - t_start
            if state["solved"] is not None or wall > budget_s:
                state["over_budget"] = state["solved"] is None
                self.run.total_steps = self.global_step  # ends the loop
                return None
            t0 = time.perf_counter()
            stats = super().evaluate(stop, episodes=validation["episodes"])
            if stats is None:
                return None
            dt = time.perf_counter() - t0
            state["validation_s"] += dt
            rate = stats["eval/success_rate"]
            checks.append(
                {
                    "global_step": self.global_step,
                    "episodes": self.episodes,
                    "success": rate,
                    "collision": stats["eval/collision_rate"],
                    "wall_s": time.perf_counter() - t_start,
                    "validation_s": dt,
                }
            )
            if rate >= validation["target"]:
                state["solved"] = checks[-1]
                self.run.total_steps = self.global_step
            return stats

    trainer = _Solve(run, algo_cfg, Path(run_dir), command=validation["command"])
    code = trainer.train()
    wall = time.perf_counter() - t_start
    solved = state["solved"]
    return {
        "config": config,
        "seed": run.seed,
        "run_dir": run_dir,
        "exit_code": code,
        "reached": solved is not None,
        "why_not": None
        if solved is not None
        else "budget"
        if state["over_budget"]
        else f"stopped (exit {code})"  # Ctrl-C or SIGTERM: the run did not get to its end
        if code != 0
        else f"max_steps {overrides['total_steps']}",
        "wall_s": solved["wall_s"] if solved else None,
        "train_wall_s": (
            solved["wall_s"] - sum(c["validation_s"] for c in checks) if solved else None
        ),
        "episodes": solved["episodes"] if solved else None,
        "steps": solved["global_step"] if solved else None,
        "best_success": max((c["success"] for c in checks), default=None),
        "total_wall_s": wall,
        "total_steps": trainer.global_step,
        "total_episodes": trainer.episodes,
        "cpu_share": (_cpu_s() - cpu_start) / max(wall, 1e-9),
        "load_start": load_start,
        "load_end": _load_line(),
        "checks": checks,
    }


def _fmt_min(s) -> str:
    return "–" if s is None else f"{s / 60:.1f}"


def main(args: argparse.Namespace) -> int:
    from smasv_mj.parallel import RayUnavailable, map_runs
    from smasv_mj.train import build_configs

    if args.seeds < 1 or args.validation_episodes < 1 or args.check_every < 1:
        raise InputError("--seeds, --validation-episodes and --check-every must be >= 1")
    if args.first_seed < 0:
        raise InputError(f"--first-seed must be >= 0, got {args.first_seed}")
    if not (0 < args.target <= 1) or args.budget_min <= 0 or args.max_steps < 1:
        raise InputError("--target in (0, 1], --budget-min > 0, --max-steps >= 1")
    configs = [args.config, *args.candidate]
    for c in configs:
        if not c.is_file():
            raise InputError(f"{c}: no such configuration file")
    out = args.out or Path("runs") / f"solve_{time.strftime('%Y%m%d-%H%M%S')}"
    validation = {
        "episodes": args.validation_episodes,
        "target": args.target,
        "budget_min": args.budget_min,
        "command": "python -m smasv_mj.bench " + " ".join(sys.argv[1:]),
    }
    jobs = []
    for k, config in enumerate(configs):
        for seed in range(args.first_seed, args.first_seed + args.seeds):
            overrides = {
                "task": args.task,
                "seed": seed,
                "total_steps": args.max_steps,
                "eval_every": args.check_every,
                "checkpoint_every": 0,
                "torch_threads": args.torch_threads,
                "progress": False,
            }
            build_configs(config, dict(overrides))  # a bad file stops here (exit 2)
            run_dir = (out / f"{k}_{config.stem}__{seed}").resolve()
            jobs.append((str(config.resolve()), overrides, str(run_dir), validation))
    out.mkdir(parents=True, exist_ok=True)
    print(
        f"time to solve {args.task}: success >= {args.target:.0%} on {args.validation_episodes} "
        f"validation episodes (stream {VALIDATION_STREAM}), checked every {args.check_every} "
        f"steps; budget {args.budget_min:g} min, at most {args.max_steps} steps per run; "
        f"{args.seeds} seed(s) x {len(configs)} configuration(s), torch threads "
        f"{args.torch_threads}, {'Ray ' + args.ray if args.ray else 'one run after another'}"
    )
    print(f"machine: {os.cpu_count()} cores, 1-min load average {_load_line()} at the start")
    try:
        results = map_runs(solve_one, jobs, ray_address=args.ray)
    except RayUnavailable as exc:
        return report(exc)
    (out / "solve.json").write_text(json.dumps(results, indent=1) + "\n")
    print(
        "\n| configuration | seed | reached | wall min | of it training | episodes | steps "
        "| best validation | load start/end | CPU share |"
    )
    print("|---|---|---|---|---|---|---|---|---|---|")
    for r in results:
        reached = "yes" if r["reached"] else f"not reached ({r['why_not']})"
        best = "–" if r["best_success"] is None else f"{r['best_success']:.0%}"
        print(
            f"| {Path(r['config']).name} | {r['seed']} | {reached} | {_fmt_min(r['wall_s'])} "
            f"| {_fmt_min(r['train_wall_s'])} | {r['episodes'] or '–'} | {r['steps'] or '–'} "
            f"| {best} | {r['load_start']}/{r['load_end']} | {r['cpu_share']:.2f} |"
        )
    print()
    for config in configs:
        rows = [r for r in results if r["config"] == str(config.resolve())]
        done = [r for r in rows if r["reached"]]
        if done:
            wall = np.median([r["wall_s"] for r in done]) / 60
            eps = np.median([r["episodes"] for r in done])
            line = f"median of the {len(done)} that reached it: {wall:.1f} min, {eps:.0f} episodes"
        else:
            line = "not reached by any seed"
        spent = sum(r["total_wall_s"] for r in rows) / 60
        print(f"{config}: reached {len(done)}/{len(rows)}; {line}; {spent:.1f} min spent in all")
    print(f"wrote {out / 'solve.json'} and the run folders under {out}")
    return 0
