"""``python -m smasv_mj.compare``: the paper's algorithm comparison (its Fig. 12 and the
episodes-to-convergence claims), N seeds per algorithm, run one after another.

    python -m smasv_mj.compare --task env_train --algos sac,ppo-improved,ppo,ddpg,ac \\
        --seeds 3 --total-steps 300000 --out runs/compare_env_train

Writes to ``--out``: ``runs/<algo>__<seed>/`` (ordinary run folders: resumable, loadable),
``curves.csv`` and ``curves.png`` (average return per episode: mean ± std over seeds of each
seed's moving average), and ``convergence.md``, the table of episodes to convergence.

Convergence criterion (written into the table): per seed, smooth the episode returns with a
trailing moving average of ``--window`` episodes; the plateau P is the mean of that curve
over its last ``--plateau`` fraction of episodes; the run has converged at the first episode
after which the smoothed curve never leaves P ± ``--tol`` × (max − min of the smoothed curve).
A seed whose convergence episode lies inside the plateau stretch itself has not converged
(it was still moving when the budget ran out) and is reported as such.

Per-algorithm hyper-parameters: ``--config ALGO=FILE`` (the ``python -m smasv_mj.train``
TOML format), repeatable, or ``--config-dir train`` for ``train/<algo>_<task>.toml``;
otherwise each algorithm's defaults. The command line's task, seed, step budget and device
override the files'. Runs already complete in ``--out`` are reused, stopped ones resumed.

``--ray [ADDRESS]`` runs every (algorithm, seed) as a Ray task (a local Ray instance, or a
cluster: see :mod:`smasv_mj.parallel`); the summary is the serial path's. A seed sweep is this
command with one algorithm. Give ``--torch-threads`` for results equal to the serial path's:
the default 0 takes torch's default thread count, which is 1 in a Ray worker.
"""

from __future__ import annotations

import argparse
import csv
import sys
import time
from pathlib import Path

import numpy as np

from smasv_mj.agents import ALGOS
from smasv_mj.agents.common import ConfigError
from smasv_mj.agents.runner import EXIT_INTERRUPT, EXIT_SIGTERM, Trainer, load_checkpoint
from smasv_mj.parallel import RayUnavailable, add_ray_argument, map_runs


class _Stopped(Exception):
    """A run was stopped by a signal; it checkpointed, and rerunning the command resumes."""


def moving_average(x: np.ndarray, window: int) -> np.ndarray:
    """Trailing mean over up to ``window`` episodes (shorter at the start)."""
    c = np.cumsum(np.insert(np.asarray(x, float), 0, 0.0))
    n = np.arange(1, len(x) + 1)
    lo = np.maximum(n - window, 0)
    return (c[n] - c[lo]) / (n - lo)


def convergence_episode(returns, window: int, plateau: float, tol: float):
    """(episode index, 1-based, or None if not converged; plateau value) per the criterion
    in the module docstring."""
    m = moving_average(returns, window)
    n = len(m)
    if n == 0:
        return None, float("nan")
    k = max(1, int(round(plateau * n)))
    p = float(m[-k:].mean())
    band = tol * float(m.max() - m.min())
    outside = np.flatnonzero(np.abs(m - p) > band)
    first = 0 if len(outside) == 0 else int(outside[-1]) + 1
    if first >= n - k:
        return None, p
    return first + 1, p


def read_returns(run_dir: Path) -> np.ndarray:
    with open(run_dir / "episodes.csv", newline="") as fh:
        return np.array([float(r["return"]) for r in csv.DictReader(fh)])


def add_arguments(p: argparse.ArgumentParser) -> None:
    p.add_argument("--task", default="env_train")
    p.add_argument(
        "--algos", default="sac,ppo-improved,ppo,ddpg,ac", help="comma-separated algorithms"
    )
    p.add_argument("--seeds", type=int, default=3, help="seeds 1..N per algorithm")
    p.add_argument("--total-steps", type=int, default=300_000, help="steps per run")
    p.add_argument("--out", type=Path, help="output folder (default runs/compare_<task>)")
    p.add_argument(
        "--config",
        action="append",
        default=[],
        metavar="ALGO=FILE",
        help="TOML config for one algorithm (repeatable)",
    )
    p.add_argument(
        "--config-dir",
        type=Path,
        help="use DIR/<algo>_<task>.toml for every algorithm that has one "
        "(e.g. train/); --config wins over it",
    )
    p.add_argument("--device", default="auto")
    p.add_argument("--torch-threads", type=int, default=0)
    p.add_argument("--eval-every", type=int, default=0, help="evaluations during runs (0: off)")
    p.add_argument("--window", type=int, default=50, help="moving-average window (episodes)")
    p.add_argument(
        "--plateau",
        type=float,
        default=0.1,
        help="final fraction of episodes that defines the plateau",
    )
    p.add_argument(
        "--tol",
        type=float,
        default=0.05,
        help="band around the plateau, as a fraction of the curve's range",
    )
    p.add_argument("--no-progress", action="store_true")
    add_ray_argument(p)


def run_all(args) -> dict[str, list[Path]]:
    algos = [a.strip() for a in args.algos.split(",") if a.strip()]
    bad = [a for a in algos if a not in ALGOS]
    if bad:
        raise ConfigError(f"unknown algorithm(s) {bad}; choose from {list(ALGOS)}")
    configs = {}
    if args.config_dir is not None:
        for algo in algos:
            path = args.config_dir / f"{algo}_{args.task}.toml"
            if path.exists():
                configs[algo] = path
    for item in args.config:
        algo, sep, path = item.partition("=")
        if not sep or algo not in ALGOS:
            raise ConfigError(f"--config expects ALGO=FILE with ALGO in {list(ALGOS)}: {item!r}")
        configs[algo] = Path(path)
    jobs = []
    for algo in algos:
        for seed in range(1, args.seeds + 1):
            overrides = {
                "task": args.task,
                "algo": algo,
                "seed": seed,
                "total_steps": args.total_steps,
                "device": args.device,
                "eval_every": args.eval_every,
                "torch_threads": args.torch_threads,
                "checkpoint_every": 0,
                "progress": not args.no_progress and args.ray is None,
            }
            config = configs.get(algo)
            run_dir = (args.out / "runs" / f"{algo}__{seed}").resolve()
            jobs.append(
                (None if config is None else str(Path(config).resolve()), overrides, str(run_dir))
            )
    # Fail on a bad configuration here, before any run starts (on a cluster: before any task).
    from smasv_mj.train import build_configs

    for config, overrides, _ in jobs:
        build_configs(None if config is None else Path(config), overrides)
    command = " ".join(sys.argv)
    results = map_runs(run_one, [(*job, command) for job in jobs], ray_address=args.ray)
    dirs: dict[str, list[Path]] = {algo: [] for algo in algos}
    for (_, overrides, _), (run_dir, message) in zip(jobs, results, strict=True):
        print(message)
        dirs[overrides["algo"]].append(Path(run_dir))
    return dirs


def run_one(config: str | None, overrides: dict, run_dir: str, command: str) -> tuple[str, str]:
    """One (algorithm, seed) run of the comparison, new, resumed or reused: (run folder, what
    happened). A module-level function: the serial path and a Ray task run exactly this."""
    from smasv_mj.train import build_configs

    run, algo_cfg = build_configs(None if config is None else Path(config), dict(overrides))
    path = Path(run_dir)
    resume = None
    if (path / "checkpoint.pt").exists():
        resume = load_checkpoint(path)
        if resume["counters"]["global_step"] >= run.total_steps:
            return run_dir, f"{path}: already complete, reusing it"
    t0 = time.perf_counter()
    trainer = Trainer(run, algo_cfg, path, command=command, resume=resume)
    code = trainer.train()
    if code in (EXIT_INTERRUPT, EXIT_SIGTERM):
        raise _Stopped(code)
    if code != 0:
        raise RuntimeError(f"{run.algo} seed {run.seed} stopped with exit status {code}")
    return run_dir, f"{run.algo} seed {run.seed}: {time.perf_counter() - t0:.0f} s"


def summarise(dirs: dict[str, list[Path]], args) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    out = args.out
    curves = {}
    rows = []
    for algo, runs in dirs.items():
        per_seed = [read_returns(d) for d in runs]
        n = min(len(r) for r in per_seed)
        if n == 0:
            raise RuntimeError(f"{algo}: a run finished no episode; raise --total-steps")
        smooth = np.stack([moving_average(r[:n], args.window) for r in per_seed])
        curves[algo] = (smooth.mean(0), smooth.std(0))
        conv = [convergence_episode(r, args.window, args.plateau, args.tol) for r in per_seed]
        eps = [c[0] for c in conv]
        done = [e for e in eps if e is not None]
        plateaus = np.array([c[1] for c in conv])
        wall = [load_checkpoint(d)["counters"]["wall_s"] for d in runs]
        rows.append(
            (
                algo,
                len(runs),
                int(np.mean([len(r) for r in per_seed])),
                f"{plateaus.mean():.1f} ± {plateaus.std():.1f}",
                f"{np.mean(done):.0f} ± {np.std(done):.0f}" if done else "not converged",
                f"{len(done)}/{len(runs)}",
                ", ".join("–" if e is None else str(e) for e in eps),
                f"{np.mean(wall):.0f}",
            )
        )
    n_max = max(len(m) for m, _ in curves.values())
    with open(out / "curves.csv", "w", newline="") as fh:
        w = csv.writer(fh)
        w.writerow(["episode"] + [f"{a}_{s}" for a in curves for s in ("mean", "std")])
        for i in range(n_max):
            row = [i + 1]
            for m, s in curves.values():
                row += [f"{m[i]:.4f}", f"{s[i]:.4f}"] if i < len(m) else ["", ""]
            w.writerow(row)
    fig, ax = plt.subplots(figsize=(8, 4.5), dpi=120)
    for algo, (m, s) in curves.items():
        x = np.arange(1, len(m) + 1)
        ax.plot(x, m, label=algo, lw=1.5)
        ax.fill_between(x, m - s, m + s, alpha=0.2)
    ax.set_xlabel("episode")
    ax.set_ylabel(f"average return ({args.window}-episode moving mean)")
    ax.set_title(f"{args.task}: mean ± std over {args.seeds} seeds")
    ax.grid(alpha=0.3)
    ax.legend()
    fig.tight_layout()
    fig.savefig(out / "curves.png")
    plt.close(fig)
    md = [
        f"# Episodes to convergence on `{args.task}`",
        "",
        f"{args.seeds} seeds per algorithm, {args.total_steps} environment steps per run.",
        "",
        f"Criterion: per seed, the {args.window}-episode trailing moving average of the "
        f"episode return; plateau P = its mean over the last {args.plateau:.0%} of episodes; "
        f"converged at the first episode after which it stays within P ± {args.tol:.0%} of the "
        "curve's range (max − min). A seed still outside that band within the plateau stretch "
        "has not converged.",
        "",
        "| algorithm | seeds | episodes run | plateau return | episodes to convergence "
        "| converged | per seed | wall s / run |",
        "|---|---|---|---|---|---|---|---|",
    ]
    md += ["| " + " | ".join(str(c) for c in r) + " |" for r in rows]
    (out / "convergence.md").write_text("\n".join(md) + "\n")
    print("\n".join(md))
    print(f"\nwrote {out / 'curves.png'}, {out / 'curves.csv'}, {out / 'convergence.md'}")


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(
        prog="python -m smasv_mj.compare",
        description=__doc__,
        formatter_class=argparse.RawDescriptionHelpFormatter,
    )
    add_arguments(parser)
    args = parser.parse_args(argv)
    if args.out is None:
        safe = "".join(ch if ch.isalnum() or ch in "-_." else "_" for ch in args.task)
        args.out = Path("runs") / f"compare_{safe}"
    if args.seeds < 1 or args.total_steps < 1 or args.window < 1:
        print("error: --seeds, --total-steps and --window must be >= 1", file=sys.stderr)
        return 2
    if not (0 < args.plateau < 1) or not (0 < args.tol < 1):
        print("error: --plateau and --tol must be in (0, 1)", file=sys.stderr)
        return 2
    args.out.mkdir(parents=True, exist_ok=True)
    try:
        dirs = run_all(args)
    except (ConfigError, RayUnavailable) as exc:
        print(f"error: {exc}", file=sys.stderr)
        return 2
    except _Stopped as stop:
        print("stopped; run the same command again to resume where it stopped", file=sys.stderr)
        return stop.args[0]
    summarise(dirs, args)
    return 0


if __name__ == "__main__":
    sys.exit(main())
