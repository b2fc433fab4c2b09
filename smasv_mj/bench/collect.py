"""``python -m smasv_mj.bench collect``: what parallel experience (``--collectors N``) buys the
learner, in one run.

Three figures of the paper's SAC (actor 2×256, critics 4×256, batch 256, one update per
environment step) with the same torch thread count:

1. *updates alone*: updates/s on a replay memory of random transitions of the task, no
   environment in the loop (what ``bench sac`` measures for ours);
2. *synchronous loop*: updates/s of ``python -m smasv_mj.train`` (``collectors = 0``), where
   the learner also steps the environment between updates;
3. *with N collectors*: updates/s of the same training with N worker processes stepping the
   environment (``collectors = N``).

Figures 2 and 3 time the learner from its first update to its last (the warm-up and the
workers' start are not in them). The ratio 3 / 1 is the learner's speed with collection
running against the learner alone; on a machine with fewer free cores than N + 1 processes the
workers take cycles from the learner and it can be below 1. The cores and the load average are
printed with the figures.
"""

from __future__ import annotations

import argparse
import dataclasses
import os
import tempfile
import time
from pathlib import Path

import torch

from smasv_mj.inputs import InputError


def add_arguments(p: argparse.ArgumentParser) -> None:
    p.add_argument("--task", default="env_train", help="environment (make_env name)")
    p.add_argument("--collectors", type=int, default=1, help="worker processes N")
    p.add_argument("--updates", type=int, default=300, help="timed learner updates per figure")
    p.add_argument("--warmup-steps", type=int, default=1000, help="random steps before learning")
    p.add_argument("--threads", type=int, default=1, help="torch threads of the learner")


def _train_rate(task: str, collectors: int, steps: int, warmup: int, threads: int) -> float:
    """Learner updates/s in a real training run, first update to last."""
    from smasv_mj.agents.runner import Trainer
    from smasv_mj.train import build_configs

    run, cfg = build_configs(
        None,
        {
            "task": task,
            "algo": "sac",
            "seed": 1,
            "total_steps": warmup + steps,
            "eval_every": 0,
            "checkpoint_every": 0,
            "torch_threads": threads,
            "progress": False,
            "collectors": collectors,
        },
    )
    cfg = dataclasses.replace(cfg, learning_starts=warmup, buffer_size=warmup + steps)
    with tempfile.TemporaryDirectory() as tmp:
        trainer = Trainer(run, cfg, Path(tmp) / "run")
        agent = trainer.agent
        marks: list[tuple[float, int]] = []
        observe = agent.observe

        def timed(*a):
            out = observe(*a)
            if out is not None:
                marks.append((time.perf_counter(), agent.updates))
            return out

        agent.observe = timed
        if trainer.train() != 0:
            raise RuntimeError("the timed training run failed")
    (t0, u0), (t1, u1) = marks[0], marks[-1]
    return (u1 - u0) / max(t1 - t0, 1e-9)


def _alone_rate(task: str, updates: int, threads: int) -> float:
    from smasv_mj.bench.sac import _ours, _transitions

    torch.set_num_threads(threads)
    env, transitions = _transitions(task, 2000, seed=0)
    step, _ = _ours(env, transitions, 256, torch.device("cpu"))
    step(10)
    t0 = time.perf_counter()
    step(updates)
    return updates / (time.perf_counter() - t0)


def main(args: argparse.Namespace) -> int:
    if args.collectors < 1 or args.updates < 2 or args.warmup_steps < 256:
        raise InputError("--collectors >= 1, --updates >= 2, --warmup-steps >= 256")
    load0 = os.getloadavg()[0]
    alone = _alone_rate(args.task, args.updates, args.threads)
    sync = _train_rate(args.task, 0, args.updates, args.warmup_steps, args.threads)
    par = _train_rate(args.task, args.collectors, args.updates, args.warmup_steps, args.threads)
    load1 = os.getloadavg()[0]
    print(
        f"task {args.task}, SAC 2x256 / 2 x 4x256, batch 256, 1 update per env step, learner "
        f"torch threads {args.threads}; {os.cpu_count()} cores, 1-min load average "
        f"{load0:.2f} at the start, {load1:.2f} at the end"
    )
    print(f"1. updates alone (no environment):      {alone:7.1f} updates/s")
    print(f"2. synchronous training loop:           {sync:7.1f} updates/s")
    print(f"3. training with {args.collectors} collector process(es): {par:7.1f} updates/s")
    print(
        f"with collectors / alone: {par / alone:.2f}x; with collectors / synchronous: "
        f"{par / sync:.2f}x"
    )
    return 0
