"""``python -m smasv_mj.agents.export RUN_DIR``: evaluate a run's policy and ship it.

Writes the actor-only policy file (default ``smasv_mj/agents/pretrained/sac_env_train.pt``,
what ``load_policy("pretrained")`` reads) and a model card next to it (``<name>.md``): the
command(s) that trained it, steps, episodes, training wall time, machine, seed, and the
success / collision rates of ``--episodes`` deterministic evaluation episodes on the run's
task, seeded apart from the training and in-training evaluation episodes.

``--evaluate-only`` writes nothing: it prints the rates and every episode's outcome, on the
held-out stream or another (``--seed-stream``), for a snapshot (``--snapshot STEP``) or the
learning actor beside an averaged one (``--online``) — how a checkpoint is chosen on
validation episodes before the chosen one is evaluated once on the held-out ones.
"""

from __future__ import annotations

import argparse
import json
import math
import sys
import time
from pathlib import Path

from smasv_mj.agents.evaluation_stats import episode_row, summarize
from smasv_mj.cli import command_line
from smasv_mj.inputs import InputError

_STACK = (
    "torch",
    "CheckpointError",
    "load_policy_file",
    "save_checked",
    "make_env",
    "CardInputs",
    "model_card",
    "PRETRAINED_PATH",
    "Policy",
    "policy_meta_from_checkpoint",
    "commands",
    "first_eval_reaching",
    "snapshot_path",
    "snapshot_steps",
    "episode_seed",
    "load_checkpoint",
    "run_episode",
)


def _load_stack() -> None:
    """Bind torch, the agents and the task suite on first use: ``--help`` needs none of them."""
    global torch, CheckpointError, load_policy_file, save_checked, make_env, CardInputs
    global model_card, PRETRAINED_PATH, Policy, policy_meta_from_checkpoint, commands
    global first_eval_reaching, snapshot_path, snapshot_steps, episode_seed, load_checkpoint
    global run_episode
    import torch

    from smasv_mj.agents.checkpoint import CheckpointError, load_policy_file, save_checked
    from smasv_mj.agents.envs import make_env
    from smasv_mj.agents.model_card import CardInputs, model_card
    from smasv_mj.agents.policy import PRETRAINED_PATH, Policy, policy_meta_from_checkpoint
    from smasv_mj.agents.run_folder import (
        commands,
        first_eval_reaching,
        snapshot_path,
        snapshot_steps,
    )
    from smasv_mj.agents.runner import episode_seed, load_checkpoint
    from smasv_mj.evaluation.episode import run_episode


def __getattr__(name: str):
    if name in _STACK:
        _load_stack()
        return globals()[name]
    raise AttributeError(f"module 'smasv_mj.agents.export' has no attribute {name!r}")


EXPORT_STREAM = 2  # episode-seed stream: not training (0), not in-training evaluation (1)
VALIDATION_STREAM = 3  # for choosing among checkpoints, kept apart from the held-out stream


def task_conditions(env) -> str:
    """What an evaluation episode of ``env`` holds (for the card), from the environment's
    public ``episode_conditions`` (our tasks' gymnasium adapter)."""
    return getattr(env.unwrapped, "episode_conditions", None) or "a gymnasium environment"


class TaskOptionsError(InputError):
    """The task options given to :func:`evaluate_policy` do not build its environment."""


def evaluate_policy(
    policy: Policy,
    task: str,
    episodes: int,
    seed: int,
    task_options: dict | None = None,
    stream: int = EXPORT_STREAM,
) -> dict[str, float]:
    """Deterministic episodes of ``policy``: success, collision and, on our tasks, how close
    the ship came to a cylinder (hull centre to its edge) against the safe distance S1.
    ``task_options`` are the run's (its reward weights change the return, not the outcome);
    episode ``i`` is seeded ``episode_seed(seed, i, stream)``. ``stats["per_episode"]`` lists
    every episode's outcome."""
    _load_stack()
    try:
        env = make_env(task, seed=seed, **(task_options or {}))
    except (ValueError, TypeError, AttributeError) as exc:
        # ``task_options`` read from a file (a policy's, a run's): one line naming them.
        raise TaskOptionsError(f"task {task!r} with task_options {task_options!r}: {exc}") from None
    if hasattr(policy, "adapted_to"):
        policy = policy.adapted_to(env)
    rows, safe_distance_m = [], None
    for i in range(episodes):
        ep_seed = episode_seed(seed, i, stream=stream)
        rec = run_episode(env, policy, seed=ep_seed)
        rows.append(
            episode_row(
                i,
                ep_seed,
                success=rec.success,
                collision=rec.collision,
                steps=rec.steps,
                episode_return=rec.episode_return,
                closest_m=rec.closest_cylinder_m,
                command_change=rec.command_change,
            )
        )
        if math.isfinite(rec.safe_distance_m):
            safe_distance_m = rec.safe_distance_m
    return summarize(
        rows, stream=stream, conditions=task_conditions(env), safe_distance_m=safe_distance_m
    )


def _timed_evaluation(json_path: Path | None, source: dict, *args) -> tuple[dict, list, float]:
    """``evaluate_policy(*args)`` split into (rates, per-episode outcomes, seconds); with
    ``json_path`` the whole evaluation, headed by ``source`` (what was evaluated), goes there."""
    t0 = time.perf_counter()
    stats = evaluate_policy(*args)
    eval_s = time.perf_counter() - t0
    per_episode = stats.pop("per_episode")
    if json_path is not None:
        record = {**source, **stats, "per_episode": per_episode}
        json_path.write_text(json.dumps(record, indent=1) + "\n")
    return stats, per_episode, eval_s


def _print_evaluation(title: str, stats: dict, per_episode: list[dict], eval_s: float) -> None:
    print(
        f"{title}: {stats['episodes']} episodes on seed stream {stats['seed_stream']} "
        f"({eval_s:.0f} s)"
    )
    for e in per_episode:
        print(
            f"  episode {e['episode']:3d} seed {e['seed']:>10d}: {e['outcome']:9s} "
            f"{e['steps']:5d} steps, closest {e['closest_m']:.0f} m"
        )
    print(
        f"success {stats['success_rate']:.1%}, collision {stats['collision_rate']:.1%}, "
        f"return {stats['return_mean']:.1f} ± {stats['return_std']:.1f}; command change "
        f"{stats['command_change_mean']:.1%} of the range per decision"
    )


def _evaluate_policy_file(p: argparse.ArgumentParser, args) -> int:
    """``--policy``: the shipped file's own evaluation again, without its run folder."""
    from smasv_mj.agents.policy import load_policy

    if not args.evaluate_only or args.snapshot is not None or args.online:
        p.error("--policy re-evaluates a policy file: use it with --evaluate-only only")
    policy = load_policy(args.policy)
    meta = policy.meta
    task = args.task or meta.get("task")
    seed = args.eval_seed if args.eval_seed is not None else meta.get("seed")
    if not task or seed is None:
        p.error(
            f"{args.policy}: the policy file records no task and seed to evaluate on "
            "(give --task and --eval-seed)"
        )
    seed = int(seed)
    # Another task than the recorded one gets its own registered defaults, not the file's.
    options = (meta.get("task_options") or {}) if task == meta.get("task") else {}
    try:
        stats, per_episode, eval_s = _timed_evaluation(
            args.json,
            {"policy": str(args.policy), "task": task, "seed": seed},
            policy,
            task,
            args.episodes,
            seed,
            options,
            args.seed_stream,
        )
    except TaskOptionsError as exc:
        raise CheckpointError(f"{getattr(policy, 'source', args.policy)}: {exc}") from None
    _print_evaluation(str(args.policy), stats, per_episode, eval_s)
    return 0


@command_line
def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(prog="python -m smasv_mj.agents.export", description=__doc__)
    p.add_argument("run_dir", type=Path, nargs="?")
    p.add_argument(
        "--policy",
        help="instead of RUN_DIR: re-evaluate a shipped policy file ('pretrained' or a path) "
        "on its task and seed, as its card did (with --evaluate-only)",
    )
    p.add_argument(
        "--out",
        type=Path,
        help="policy file to write (default smasv_mj/agents/pretrained/sac_env_train.pt)",
    )
    p.add_argument("--episodes", type=int, default=100)
    p.add_argument("--threshold", type=float, default=0.95, help="success rate to report")
    p.add_argument(
        "--snapshot",
        type=int,
        metavar="STEP",
        help="ship the run's actor as evaluated in training at STEP (snapshots/), not its last",
    )
    p.add_argument(
        "--online",
        action="store_true",
        help="with --snapshot, the learning actor of a run that evaluates an averaged one",
    )
    p.add_argument(
        "--seed-stream",
        type=int,
        default=EXPORT_STREAM,
        help=f"episode-seed stream (default {EXPORT_STREAM}, held out; {VALIDATION_STREAM} for "
        "validation; 0 and 1 are training's and the in-training evaluations')",
    )
    p.add_argument(
        "--evaluate-only",
        action="store_true",
        help="print the evaluation and every episode's outcome; write no policy or card",
    )
    p.add_argument("--json", type=Path, help="also write the evaluation to this JSON file")
    p.add_argument(
        "--task",
        help="evaluate on this task instead of the file's or run's (e.g. a traffic policy on "
        "env_train's held-out episodes; with RUN_DIR, --evaluate-only)",
    )
    p.add_argument(
        "--eval-seed",
        type=int,
        help="the run seed the episode seeds derive from (default the file's or run's; "
        "another policy's seed gives that policy's held-out episodes; with RUN_DIR, "
        "--evaluate-only)",
    )
    p.add_argument(
        "--note",
        action="append",
        default=[],
        help="a line for the card's Notes section (what the run's files cannot say); repeatable",
    )
    p.add_argument(
        "--torch-threads",
        type=int,
        default=1,
        help="torch threads (one observation per call: more threads only add overhead)",
    )
    args = p.parse_args(argv)
    _load_stack()
    if args.out is None:
        args.out = PRETRAINED_PATH
    if args.torch_threads < 1:
        p.error("--torch-threads must be >= 1")
    if args.online and args.snapshot is None:
        p.error("--online needs --snapshot STEP")
    if args.episodes < 1:
        p.error("--episodes must be >= 1")
    for flag, value in (("--eval-seed", args.eval_seed), ("--seed-stream", args.seed_stream)):
        if value is not None and value < 0:
            p.error(f"{flag} must be >= 0, got {value}")
    if not args.evaluate_only and args.seed_stream != EXPORT_STREAM:
        p.error(
            f"a shipped policy is evaluated on the held-out stream {EXPORT_STREAM}; use "
            "--evaluate-only for another stream"
        )
    torch.set_num_threads(args.torch_threads)
    if (args.policy is None) == (args.run_dir is None):
        p.error("give one of RUN_DIR and --policy")
    if args.policy is not None:
        return _evaluate_policy_file(p, args)
    ckpt = load_checkpoint(args.run_dir)
    if args.snapshot is None:
        meta = policy_meta_from_checkpoint(ckpt)
        counters = ckpt["counters"]
    else:
        path = snapshot_path(args.run_dir, args.snapshot, args.online)
        if not path.exists():
            taken = snapshot_steps(args.run_dir, args.online)
            kind = "online-actor snapshot" if args.online else "snapshot"
            p.error(f"no {kind} at step {args.snapshot} in {path.parent}; steps: {taken}")
        meta = dict(load_policy_file(path))
        meta.pop("sha256", None)
        if not isinstance(meta.get("counters"), dict):
            raise CheckpointError(f"{path}: a snapshot records its counters; this file has none")
        counters = meta.pop("counters")
        meta.pop("in_training_eval", None)
    run = ckpt["run_config"]
    if not args.evaluate_only and (args.task is not None or args.eval_seed is not None):
        p.error("--task and --eval-seed choose other episodes: use them with --evaluate-only")
    task = args.task or run["task"]
    seed = int(args.eval_seed if args.eval_seed is not None else run["seed"])
    # Another task than the run's gets its own registered defaults, not the run's options.
    task_options = (run.get("task_options") or {}) if task == run["task"] else {}
    source = {
        "run_dir": str(args.run_dir),
        "snapshot": args.snapshot,
        "online": args.online,
        "global_step": counters["global_step"],
        "task": task,
        "seed": seed,
    }
    stats, per_episode, eval_s = _timed_evaluation(
        args.json,
        source,
        Policy(meta),
        task,
        args.episodes,
        seed,
        task_options,
        args.seed_stream,
    )
    if args.evaluate_only:
        which = (
            f"snapshot {args.snapshot}" + (" (online actor)" if args.online else "")
            if args.snapshot is not None
            else f"last checkpoint (step {counters['global_step']})"
        )
        _print_evaluation(f"{args.run_dir}, {which}", stats, per_episode, eval_s)
        return 0
    meta["evaluation"] = stats
    meta["seed"] = run["seed"]  # with task_options: what re-evaluating the file needs
    meta["task_options"] = dict(task_options)
    args.out.parent.mkdir(parents=True, exist_ok=True)
    save_checked(meta, args.out)
    card = model_card(
        CardInputs(
            out=args.out,
            pretrained=args.out == PRETRAINED_PATH,
            run_dir=args.run_dir,
            algo=ckpt["algo"],
            algo_config=ckpt["algo_config"],
            run=run,
            counters=counters,
            commands=commands(args.run_dir),
            meta=meta,
            stats=stats,
            eval_s=eval_s,
            episodes=args.episodes,
            threshold=args.threshold,
            reached=first_eval_reaching(args.run_dir, args.threshold),
            snapshot=args.snapshot,
            online=args.online,
            notes=args.note,
        )
    )
    card_path = args.out.with_suffix(".md")
    card_path.write_text(card)
    print(card, end="")
    print(f"\nwrote {args.out} and {card_path}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
