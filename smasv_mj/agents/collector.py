"""Experience in parallel with learning (``collectors = N`` in a run config, ``--collectors N``
on ``python -m smasv_mj.train``; replay-based agents only: SAC, DDPG).

N environment workers, each its own process (multiprocessing's *spawn* context, one torch
thread), step their own copy of the task with their own copy of the actor and send the
transitions to the learner, which stores them and updates exactly as the synchronous loop does:
``agent.observe`` per transition, so the update-to-data ratio is the agent's
``updates_per_step`` setting whatever the workers' speed (with the worker as its ``stream``:
the n-step returns of ``n_step`` > 1 sum each worker's own episode).

The exchange goes in rounds and is deterministic. At the start of round r the learner sends
every worker the actor's current weights (and whether the warm-up's uniformly random actions
still apply), then takes round r−1's transitions worker by worker, ``CHUNK`` each, in worker
order. Each worker answers a request with ``CHUNK`` steps: it steps round r with the weights
of round r's request while the learner learns from round r−1. So learning and collecting
overlap, the policy that collects is one round behind the learner, and the same seed gives the
same transitions and the same losses, run after run (the test runs it twice). The workers'
environments are seeded by (seed, worker) and their k-th episode by
``episode_seed(seed, k, stream=100 + worker)``; their exploration noise and warm-up actions come
from their own generators, seeded by (seed, worker).

A resumed run starts new workers whose episode counters begin at the run's episode count; its
transitions are not the ones an uninterrupted run would have seen (the workers' mid-episode
states are not in the checkpoint).

On 2 cores the learner's updates and the workers' stepping compete for the same cores:
``python -m smasv_mj.bench collect`` measures what parallel collection buys.
"""

from __future__ import annotations

import dataclasses
import multiprocessing as mp
import signal
import time

import numpy as np
import torch

CHUNK = 64  # transitions per worker per round
EPISODE_STREAM = 100  # worker w's episodes: episode_seed(seed, k, stream=EPISODE_STREAM + w)
COLLECTING_ALGOS = ("sac", "ddpg")


def worker_seed(seed: int, worker: int) -> int:
    return int(np.random.SeedSequence([seed, EPISODE_STREAM + worker]).generate_state(1)[0])


def _worker_main(conn, task, task_options, algo, algo_cfg, obs_dim, act_dim, seed, worker, first):
    """One environment worker: answer each (weights, warm_up) request with ``CHUNK`` steps."""
    signal.signal(signal.SIGINT, signal.SIG_IGN)  # the learner decides when to stop
    torch.set_num_threads(1)
    from smasv_mj.agents import ALGOS
    from smasv_mj.agents.envs import make_env
    from smasv_mj.agents.runner import episode_seed

    wseed = worker_seed(seed, worker)
    agent_cls, _ = ALGOS[algo]
    # The worker's agent only acts: no warm-up of its own (the learner says when it ends), and a
    # replay memory of one batch (the learner holds the real one).
    changes = {"learning_starts": 0, "buffer_size": algo_cfg.batch_size}
    if hasattr(algo_cfg, "actor_ema"):
        changes["actor_ema"] = 0.0
    agent = agent_cls(
        obs_dim, act_dim, dataclasses.replace(algo_cfg, **changes), torch.device("cpu"), wseed
    )
    env = make_env(task, seed=wseed, **task_options)
    episode = first
    obs, _ = env.reset(seed=episode_seed(seed, episode, stream=EPISODE_STREAM + worker))
    terms: dict[str, float] = {}
    try:
        while True:
            msg = conn.recv()
            if msg is None:
                return
            weights, warm_up = msg
            agent.actor.load_state_dict(weights)
            out = []
            for _ in range(CHUNK):
                if warm_up:
                    action = agent.rng.uniform(-1.0, 1.0, act_dim).astype(np.float32)
                else:
                    action = agent.explore(obs)
                next_obs, reward, term, trunc, info = env.step(action)
                for name, value in info.get("reward_terms", {}).items():
                    terms[name] = terms.get(name, 0.0) + float(value)
                end = None
                if term or trunc:
                    end = {
                        "success": bool(info.get("success", False)),
                        "collision": bool(info.get("collision", False)),
                        "terms": terms,
                    }
                    terms = {}
                out.append((obs, action, float(reward), next_obs, bool(term), bool(trunc), end))
                if term or trunc:
                    episode += 1
                    obs, _ = env.reset(
                        seed=episode_seed(seed, episode, stream=EPISODE_STREAM + worker)
                    )
                else:
                    obs = next_obs
            conn.send(out)
    except (EOFError, BrokenPipeError, KeyboardInterrupt):
        return


class Collectors:
    """The worker processes and the round protocol (see the module docstring)."""

    def __init__(self, trainer, n: int):
        ctx = mp.get_context("spawn")
        run, agent = trainer.run, trainer.agent
        self.agent = agent
        self.conns, self.procs = [], []
        for w in range(n):
            parent, child = ctx.Pipe()
            p = ctx.Process(
                target=_worker_main,
                args=(
                    child,
                    run.task,
                    dict(run.task_options),
                    run.algo,
                    trainer.algo_cfg,
                    trainer.obs_dim,
                    trainer.act_dim,
                    run.seed,
                    w,
                    trainer.episodes,
                ),
                daemon=True,
                name=f"smasv-collector-{w}",
            )
            p.start()
            child.close()
            self.conns.append(parent)
            self.procs.append(p)

    def request(self) -> None:
        """Ask every worker for its next chunk, acting with the actor as it is now."""
        weights = {k: v.detach().cpu().clone() for k, v in self.agent.actor.state_dict().items()}
        warm_up = self.agent.env_steps < self.agent.config.learning_starts
        for c in self.conns:
            c.send((weights, warm_up))

    def receive(self):
        """Yield (worker, transition) of the oldest round, worker by worker."""
        for w, c in enumerate(self.conns):
            try:
                chunk = c.recv()
            except EOFError:
                raise RuntimeError(
                    f"collector {w} died (exit code {self.procs[w].exitcode}); see its error above"
                ) from None
            for t in chunk:
                yield w, t

    def close(self) -> None:
        """Stop the workers; the chunks still on their way are read and dropped, so that no
        worker blocks on a full pipe."""
        for c in self.conns:
            try:
                c.send(None)
            except (BrokenPipeError, OSError):
                pass
        deadline = time.monotonic() + 30.0
        for c, p in zip(self.conns, self.procs, strict=True):
            while p.is_alive() and time.monotonic() < deadline:
                try:
                    if c.poll(0.05):
                        c.recv()
                except (EOFError, OSError):
                    break
            p.join(timeout=max(0.0, deadline - time.monotonic()))
            if p.is_alive():
                p.terminate()
                p.join(timeout=5)
            c.close()


def collect_loop(trainer, logs, stop) -> int:
    """The training loop (``Trainer._loop``) with the environment steps taken by
    ``trainer.run.collectors`` worker processes: the same outputs (episodes.csv, eval.csv,
    TensorBoard, checkpoints, snapshots), episodes counted in the order they reach the learner."""
    from smasv_mj.agents.common import check_finite
    from smasv_mj.agents.runner import EXIT_INTERRUPT, EXIT_OK, EXIT_SIGTERM, _EpisodeSums

    run, agent = trainer.run, trainer.agent
    if run.algo not in COLLECTING_ALGOS:
        raise ValueError(f"collectors need a replay-based agent {COLLECTING_ALGOS}, not {run.algo}")
    episodes = [_EpisodeSums() for _ in range(run.collectors)]
    exit_code = EXIT_OK
    collectors = Collectors(trainer, run.collectors)
    try:
        collectors.request()
        while trainer.global_step < run.total_steps and exit_code == EXIT_OK:
            collectors.request()  # the next round steps while this one is learned from
            for w, (obs, action, reward, next_obs, term, trunc, end) in collectors.receive():
                if trainer.global_step >= run.total_steps or exit_code != EXIT_OK:
                    continue  # read the rest of the round
                if stop.reason:
                    exit_code = EXIT_SIGTERM if stop.reason == "SIGTERM" else EXIT_INTERRUPT
                    continue
                check_finite("observation", next_obs, trainer.global_step)
                check_finite("reward", reward, trainer.global_step)
                out = agent.observe(obs, action, reward, next_obs, term, trunc, w)  # w: stream
                if out is not None:
                    trainer._losses = out
                trainer.global_step += 1
                episode = episodes[w]
                episode.add(reward, {})
                if trainer._losses is not None and trainer.global_step % run.log_every == 0:
                    trainer._log_losses(logs.writer)
                if end is not None:
                    episode.terms = end["terms"]
                    info = {"success": end["success"], "collision": end["collision"]}
                    trainer._end_episode(info, episode, logs)
                    episode.clear()
                logs.bar.update(1)
                if run.eval_every and trainer.global_step % run.eval_every == 0:
                    trainer._eval(logs, stop)
                if run.checkpoint_every and trainer.global_step % run.checkpoint_every == 0:
                    trainer.save()
    finally:
        collectors.close()
    if exit_code == EXIT_OK and run.eval_every and trainer.last_eval_step != trainer.global_step:
        trainer._eval(logs, stop)
    return exit_code
