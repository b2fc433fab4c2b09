"""The training loop shared by every algorithm: stepping, logging, evaluation, checkpoints,
resume. ``python -m smasv_mj.train`` and ``python -m smasv_mj.compare`` drive it.

A run folder holds:
- ``checkpoint.pt``: everything needed to continue (agent networks and optimisers, replay
  memory or PPO rollout, counters, episode statistics, every RNG state), written atomically;
- ``policy.pt``: the actor alone, for ``load_policy``;
- ``snapshots/policy_<step>.pt``: the actor at every evaluation, with its counters and result;
- ``config.toml``: the resolved configuration (feed it back with ``--config``);
- ``command.txt``: every command line that ran in this folder, with its time;
- ``episodes.csv`` / ``eval.csv``: one row per training episode / evaluation;
- ``tb/``: TensorBoard logs (``charts/…``, ``losses/…``, ``eval/…``).

What resume cannot restore: the environment's mid-episode state (a MuJoCo scene is rebuilt
from its task, not pickled). A resumed run starts a fresh episode, seeded like every episode
by (seed, episode index); the interrupted partial episode is not counted as an episode (its
transitions stay in the replay memory; PPO closes its rollout there as a truncation).
"""

from __future__ import annotations

import csv
import dataclasses
import math
import os
import signal
import sys
import time
from collections import deque
from pathlib import Path
from typing import Any

import numpy as np
import torch

from smasv_mj.agents.common import (
    ConfigError,
    NonFiniteError,
    atomic_torch_save,
    check_finite,
    field,
    global_rng_state,
    require,
    resolve_device,
    set_global_rng_state,
)
from smasv_mj.agents.envs import make_env, observation_keys
from smasv_mj.agents.policy import CHECKPOINT_FORMAT, policy_meta_from_checkpoint

EXIT_OK, EXIT_ERROR, EXIT_INTERRUPT, EXIT_SIGTERM = 0, 1, 130, 143


@dataclasses.dataclass
class RunConfig:
    task: str = field("env_train", "task name, or gym:<id> for a gymnasium environment")
    algo: str = field("sac", "sac | ddpg | ppo | ppo-improved | ac")
    total_steps: int = field(500_000, "environment steps to train for (the whole run)")
    seed: int = field(1, "seed of networks, exploration, replay sampling and episodes")
    device: str = field("auto", "cpu, cuda[:N], or auto (cuda when available)")
    eval_every: int = field(20_000, "deterministic evaluation every this many steps (0: off)")
    eval_episodes: int = field(20, "episodes per evaluation")
    checkpoint_every: int = field(10_000, "checkpoint every this many steps (0: only at end)")
    log_every: int = field(100, "write losses to TensorBoard every this many steps")
    torch_threads: int = field(
        0, "torch intra-op threads (0: torch's default, at most 4: wider gains nothing at 256)"
    )
    progress: bool = field(True, "show a tqdm progress bar")
    task_options: dict = dataclasses.field(
        default_factory=dict,
        metadata={
            "help": "the [task_options] table: TaskConfig fields for smasv_mj.load "
            "(reward = {...}, unknown_obstacles = [1, 3], ...)"
        },
    )

    def validate(self) -> None:
        from smasv_mj.agents import ALGOS

        require(self.algo in ALGOS, f"algo must be one of {', '.join(ALGOS)}, got {self.algo!r}")
        require(self.total_steps >= 1, "total_steps must be >= 1")
        require(self.eval_every >= 0, "eval_every must be >= 0")
        require(self.eval_episodes >= 1, "eval_episodes must be >= 1")
        require(self.checkpoint_every >= 0, "checkpoint_every must be >= 0")
        require(self.log_every >= 1, "log_every must be >= 1")
        require(self.torch_threads >= 0, "torch_threads must be >= 0")
        require(bool(self.task), "task must not be empty")


def episode_seed(seed: int, episode: int, stream: int = 0) -> int:
    """Seed of training episode ``episode`` (stream 0) or evaluation episode (stream 1)."""
    return int(np.random.SeedSequence([seed, stream, episode]).generate_state(1)[0])


def default_run_dir(task: str, algo: str, seed: int) -> Path:
    safe = "".join(ch if ch.isalnum() or ch in "-_." else "_" for ch in task)
    return Path("runs") / f"{safe}__{algo}__{seed}__{time.strftime('%Y%m%d-%H%M%S')}"


def _toml_value(v: Any) -> str:
    if isinstance(v, bool):
        return "true" if v else "false"
    if isinstance(v, float):
        return "nan" if math.isnan(v) else repr(v)
    if isinstance(v, int):
        return str(v)
    if isinstance(v, str):
        return '"' + v.replace("\\", "\\\\").replace('"', '\\"') + '"'
    if isinstance(v, (tuple, list)):
        return "[" + ", ".join(_toml_value(x) for x in v) + "]"
    if isinstance(v, dict):
        return "{" + ", ".join(f"{k} = {_toml_value(x)}" for k, x in v.items()) + "}"
    raise TypeError(v)


def config_toml(run: RunConfig, algo_cfg) -> str:
    lines = ["# resolved configuration of this run (python -m smasv_mj.train --config FILE)"]
    values = dataclasses.asdict(run)
    task_options = values.pop("task_options")
    lines += [f"{k} = {_toml_value(v)}" for k, v in values.items()]
    if task_options:
        lines += ["", "[task_options]"]
        lines += [f"{k} = {_toml_value(v)}" for k, v in task_options.items()]
    lines += ["", f'["{run.algo}"]' if "-" in run.algo else f"[{run.algo}]"]
    lines += [f"{k} = {_toml_value(v)}" for k, v in dataclasses.asdict(algo_cfg).items()]
    return "\n".join(lines) + "\n"


class _Stop:
    """SIGTERM and the first Ctrl-C only set a flag: the loop finishes the step it is in (so
    counters, replay memory and optimiser states agree) and checkpoints before leaving. A
    second Ctrl-C interrupts at once; the checkpoint is still written."""

    def __init__(self):
        self.reason: str | None = None

    def __call__(self, signum, frame):
        if signum == signal.SIGINT and self.reason is not None:
            raise KeyboardInterrupt
        self.reason = "SIGTERM" if signum == signal.SIGTERM else "SIGINT"

    def install(self) -> dict:
        old = {}
        for sig in (signal.SIGTERM, signal.SIGINT):
            try:
                old[sig] = signal.signal(sig, self)
            except ValueError:  # not the main thread: leave signals alone
                pass
        return old


class Trainer:
    def __init__(
        self,
        run: RunConfig,
        algo_cfg,
        run_dir: Path,
        *,
        command: str = "",
        resume: dict | None = None,
    ):
        from smasv_mj.agents import ALGOS

        self.run = run
        self.algo_cfg = algo_cfg
        self.run_dir = Path(run_dir)
        self.command = command
        self.device = resolve_device(run.device)
        # 256-wide layers stop scaling beyond a few threads, and more threads only add
        # contention on a shared machine (STACK-NOTES: 2 busy threads can collapse).
        torch.set_num_threads(run.torch_threads or min(torch.get_num_threads(), 4))
        agent_cls, _ = ALGOS[run.algo]
        try:
            self.env = make_env(run.task, seed=run.seed, **run.task_options)
        except (ValueError, TypeError) as exc:
            raise ConfigError(
                f"task {run.task!r} with task_options {run.task_options}: {exc}"
            ) from None
        self.eval_env = None
        self.obs_dim = int(self.env.observation_space.shape[0])
        self.act_dim = int(self.env.action_space.shape[0])
        self.obs_keys = observation_keys(self.env)
        self.agent = agent_cls(self.obs_dim, self.act_dim, algo_cfg, self.device, run.seed)
        self.agent.total_steps = run.total_steps
        self.global_step = 0
        self.episodes = 0
        self.recent = {k: deque(maxlen=100) for k in ("return", "success", "collision", "length")}
        self.last_eval_step = -1
        self.wall_s = 0.0  # training wall time summed over sessions
        if resume is not None:
            self._restore(resume)

    # --- checkpoints ------------------------------------------------------------------------
    def _checkpoint(self) -> dict[str, Any]:
        return {
            "format": CHECKPOINT_FORMAT,
            "algo": self.run.algo,
            "run_config": dataclasses.asdict(self.run),
            "algo_config": dataclasses.asdict(self.algo_cfg),
            "obs_dim": self.obs_dim,
            "act_dim": self.act_dim,
            "obs_keys": self.obs_keys,
            "counters": {
                "global_step": self.global_step,
                "episodes": self.episodes,
                "last_eval_step": self.last_eval_step,
                "wall_s": self.wall_s + (time.perf_counter() - self._t0),
            },
            "recent": {k: list(v) for k, v in self.recent.items()},
            "agent": self.agent.state_dict(),
            "policy": self.agent.policy_state(),
            "rng": _rng_to_safe(global_rng_state()),
        }

    def save(self) -> Path:
        if not self.agent.parameters_finite():
            raise NonFiniteError(
                f"network parameters are not finite at step {self.global_step}: not "
                "overwriting the last checkpoint"
            )
        ckpt = self._checkpoint()
        atomic_torch_save(ckpt, self.run_dir / "checkpoint.pt")
        atomic_torch_save(policy_meta_from_checkpoint(ckpt), self.run_dir / "policy.pt")
        return self.run_dir / "checkpoint.pt"

    def _snapshot(self, stats: dict[str, float]) -> Path:
        """The actor as evaluated now, kept (``snapshots/policy_<step>.pt``): checkpoint.pt
        and policy.pt hold only the latest, and the best policy of a run is often earlier."""
        counters = {
            "global_step": self.global_step,
            "episodes": self.episodes,
            "wall_s": self.wall_s + (time.perf_counter() - self._t0),
        }
        meta = policy_meta_from_checkpoint(
            {
                "algo": self.run.algo,
                "run_config": dataclasses.asdict(self.run),
                "obs_dim": self.obs_dim,
                "act_dim": self.act_dim,
                "obs_keys": self.obs_keys,
                "counters": counters,
                "policy": self.agent.policy_state(),
            }
        )
        meta["counters"] = counters
        path = self.run_dir / "snapshots" / f"policy_{self.global_step:09d}.pt"
        path.parent.mkdir(parents=True, exist_ok=True)
        if getattr(self.agent, "actor_avg", None) is not None:
            # The learning actor beside the averaged one that was evaluated, so the two can be
            # compared on the same episodes later (export --snapshot STEP --online).
            online = {**meta, "policy": self.agent.policy_state(online=True)}
            atomic_torch_save(online, path.with_name(path.stem + "_online.pt"))
        meta["in_training_eval"] = dict(stats)
        atomic_torch_save(meta, path)
        return path

    def _restore(self, ckpt: dict[str, Any]) -> None:
        if ckpt["obs_dim"] != self.obs_dim or ckpt["act_dim"] != self.act_dim:
            raise ConfigError(
                f"checkpoint spaces (obs {ckpt['obs_dim']}, act {ckpt['act_dim']}) differ from "
                f"the environment's (obs {self.obs_dim}, act {self.act_dim})"
            )
        self.agent.load_state_dict(ckpt["agent"])
        c = ckpt["counters"]
        self.global_step = int(c["global_step"])
        self.episodes = int(c["episodes"])
        self.last_eval_step = int(c["last_eval_step"])
        self.wall_s = float(c["wall_s"])
        for k, v in ckpt["recent"].items():
            self.recent[k].extend(v)
        set_global_rng_state(_rng_from_safe(ckpt["rng"]))
        self.agent.interrupt_episode()
        # Rows written after the checkpoint by a run that was killed hard are not in it.
        _truncate_csv(self.run_dir / "episodes.csv", "episode", self.episodes + 1)
        _truncate_csv(self.run_dir / "eval.csv", "global_step", self.global_step + 1)

    # --- evaluation -------------------------------------------------------------------------
    def evaluate(self, stop: _Stop | None = None) -> dict[str, float] | None:
        """Deterministic episodes on the evaluation seeds; None if a stop signal came."""
        if self.eval_env is None:
            self.eval_env = make_env(self.run.task, seed=self.run.seed + 1, **self.run.task_options)
        returns, success, collision = [], [], []
        for i in range(self.run.eval_episodes):
            obs, _ = self.eval_env.reset(seed=episode_seed(self.run.seed, i, stream=1))
            total, done, info = 0.0, False, {}
            while not done:
                if stop is not None and stop.reason:
                    return None
                obs, r, term, trunc, info = self.eval_env.step(self.agent.act(obs))
                total += float(r)
                done = term or trunc
            returns.append(total)
            success.append(float(bool(info.get("success", False))))
            collision.append(float(bool(info.get("collision", False))))
        return {
            "eval/episodic_return": float(np.mean(returns)),
            "eval/episodic_return_std": float(np.std(returns)),
            "eval/success_rate": float(np.mean(success)),
            "eval/collision_rate": float(np.mean(collision)),
        }

    # --- the loop ---------------------------------------------------------------------------
    def train(self) -> int:
        from torch.utils.tensorboard import SummaryWriter
        from tqdm import tqdm

        run, agent, env = self.run, self.agent, self.env
        self.run_dir.mkdir(parents=True, exist_ok=True)
        with open(self.run_dir / "command.txt", "a") as fh:
            fh.write(f"{time.strftime('%Y-%m-%dT%H:%M:%S%z')}  {self.command}\n")
        (self.run_dir / "config.toml").write_text(config_toml(run, self.algo_cfg))
        writer = SummaryWriter(
            str(self.run_dir / "tb"), purge_step=self.global_step if self.global_step else None
        )
        ep_csv = _CsvAppender(
            self.run_dir / "episodes.csv",
            ["global_step", "episode", "return", "length", "success", "collision", "wall_s"],
        )
        ev_csv = _CsvAppender(
            self.run_dir / "eval.csv",
            [
                "global_step",
                "episode",
                "mean_return",
                "std_return",
                "success_rate",
                "collision_rate",
            ],
        )
        stop = _Stop()
        old_handlers = stop.install()
        self._t0 = time.perf_counter()
        start_step = self.global_step
        bar = tqdm(
            total=run.total_steps,
            initial=self.global_step,
            disable=not run.progress,
            dynamic_ncols=True,
            mininterval=1.0,
            desc=f"{run.algo} {run.task}",
        )
        exit_code = EXIT_OK
        ep_return, ep_len, ep_terms = 0.0, 0, {}
        losses = None
        try:
            obs, _ = env.reset(seed=episode_seed(run.seed, self.episodes))
            check_finite("observation (reset)", obs, self.global_step)
            while self.global_step < run.total_steps:
                if stop.reason:
                    exit_code = EXIT_SIGTERM if stop.reason == "SIGTERM" else EXIT_INTERRUPT
                    break
                action = agent.explore(obs)
                next_obs, reward, terminated, truncated, info = env.step(action)
                check_finite("observation", next_obs, self.global_step)
                check_finite("reward", reward, self.global_step)
                out = agent.observe(obs, action, float(reward), next_obs, terminated, truncated)
                if out is not None:
                    losses = out
                self.global_step += 1
                ep_return += float(reward)
                ep_len += 1
                for name, value in info.get("reward_terms", {}).items():
                    ep_terms[name] = ep_terms.get(name, 0.0) + float(value)

                if losses is not None and self.global_step % run.log_every == 0:
                    ld = agent.loss_dict(losses)
                    for k, v in ld.items():
                        if not math.isfinite(v):
                            raise NonFiniteError(
                                f"{k} = {v} at step {self.global_step}: training diverged; "
                                "the last checkpoint is kept"
                            )
                        writer.add_scalar(k, v, self.global_step)
                    sps = (self.global_step - start_step) / (time.perf_counter() - self._t0)
                    writer.add_scalar("charts/SPS", sps, self.global_step)

                if terminated or truncated:
                    self._end_episode(info, ep_return, ep_len, ep_terms, writer, ep_csv, bar)
                    ep_return, ep_len, ep_terms = 0.0, 0, {}
                    obs, _ = env.reset(seed=episode_seed(run.seed, self.episodes))
                    check_finite("observation (reset)", obs, self.global_step)
                else:
                    obs = next_obs
                bar.update(1)

                if run.eval_every and self.global_step % run.eval_every == 0:
                    self._eval(writer, ev_csv, bar, stop)
                if run.checkpoint_every and self.global_step % run.checkpoint_every == 0:
                    self.save()
            else:
                if run.eval_every and self.last_eval_step != self.global_step:
                    self._eval(writer, ev_csv, bar, stop)
        except KeyboardInterrupt:
            exit_code = EXIT_INTERRUPT
        except NonFiniteError as exc:
            bar.close()
            print(f"error: {exc}", file=sys.stderr)
            exit_code = EXIT_ERROR
        finally:
            for sig, handler in old_handlers.items():
                signal.signal(sig, handler)
            bar.close()
            writer.close()
            ep_csv.close()
            ev_csv.close()
        try:
            path = self.save()
        except NonFiniteError as exc:
            print(f"error: {exc}", file=sys.stderr)
            return EXIT_ERROR
        wall = time.perf_counter() - self._t0
        why = {
            EXIT_OK: "done",
            EXIT_SIGTERM: "stopped by SIGTERM",
            EXIT_INTERRUPT: "interrupted",
            EXIT_ERROR: "stopped on error",
        }[exit_code]
        rec = self.recent
        print(
            f"{why}: step {self.global_step}/{run.total_steps}, {self.episodes} episodes, "
            f"{(self.global_step - start_step) / max(wall, 1e-9):.0f} steps/s this session; "
            f"last-100 return {_mean(rec['return']):.1f}, success {_mean(rec['success']):.2f}; "
            f"checkpoint {path}"
        )
        if exit_code in (EXIT_SIGTERM, EXIT_INTERRUPT):
            print(f"resume with: python -m smasv_mj.train --resume {self.run_dir}")
        return exit_code

    def _end_episode(self, info, ep_return, ep_len, ep_terms, writer, ep_csv, bar) -> None:
        success = float(bool(info.get("success", False)))
        collision = float(bool(info.get("collision", False)))
        self.episodes += 1
        for k, v in (
            ("return", ep_return),
            ("success", success),
            ("collision", collision),
            ("length", ep_len),
        ):
            self.recent[k].append(v)
        s = self.global_step
        writer.add_scalar("charts/episodic_return", ep_return, s)
        writer.add_scalar("charts/episode_length", ep_len, s)
        writer.add_scalar("charts/success_rate", _mean(self.recent["success"]), s)
        writer.add_scalar("charts/collision_rate", _mean(self.recent["collision"]), s)
        writer.add_scalar("charts/episodes", self.episodes, s)
        for name, value in ep_terms.items():
            writer.add_scalar(f"charts/reward/{name}", value, s)
        wall = self.wall_s + time.perf_counter() - self._t0
        ep_csv.write([s, self.episodes, ep_return, ep_len, success, collision, round(wall, 3)])
        bar.set_postfix(
            ep=self.episodes,
            ret=f"{ep_return:.1f}",
            succ=f"{_mean(self.recent['success']):.2f}",
            refresh=False,
        )

    def _eval(self, writer, ev_csv, bar, stop=None) -> None:
        stats = self.evaluate(stop)
        if stats is None:
            return
        for k, v in stats.items():
            writer.add_scalar(k, v, self.global_step)
        self.last_eval_step = self.global_step
        self._snapshot(stats)
        ev_csv.write(
            [
                self.global_step,
                self.episodes,
                stats["eval/episodic_return"],
                stats["eval/episodic_return_std"],
                stats["eval/success_rate"],
                stats["eval/collision_rate"],
            ]
        )
        bar.write(
            f"eval @ {self.global_step}: return {stats['eval/episodic_return']:.1f} "
            f"± {stats['eval/episodic_return_std']:.1f}, success {stats['eval/success_rate']:.2f}"
        )


def _mean(xs) -> float:
    return float(np.mean(xs)) if len(xs) else float("nan")


class _CsvAppender:
    def __init__(self, path: Path, header: list[str]):
        new = not path.exists() or path.stat().st_size == 0
        self.fh = open(path, "a", newline="")
        self.w = csv.writer(self.fh)
        if new:
            self.w.writerow(header)
            self.fh.flush()

    def write(self, row) -> None:
        self.w.writerow(row)
        self.fh.flush()

    def close(self) -> None:
        self.fh.close()


def _truncate_csv(path: Path, column: str, below: int) -> None:
    """Keep only rows whose ``column`` < ``below`` (written before the checkpoint)."""
    if not path.exists():
        return
    with open(path, newline="") as fh:
        rows = list(csv.reader(fh))
    if not rows:
        return
    i = rows[0].index(column)
    kept = [rows[0]] + [r for r in rows[1:] if r and float(r[i]) < below]
    if len(kept) != len(rows):
        tmp = path.with_suffix(".csv.tmp")
        with open(tmp, "w", newline="") as fh:
            csv.writer(fh).writerows(kept)
        os.replace(tmp, path)


def _rng_to_safe(state: dict) -> dict:
    # numpy's legacy global state holds an ndarray; weights_only loading wants tensors.
    name, key, pos, has_gauss, cached = (
        state["numpy"]["bit_generator"],
        state["numpy"]["state"]["key"],
        state["numpy"]["state"]["pos"],
        state["numpy"]["has_gauss"],
        state["numpy"]["gauss"],
    )
    out = dict(state)
    out["numpy"] = {
        "name": name,
        "key": torch.from_numpy(key.astype(np.int64)),
        "pos": pos,
        "has_gauss": has_gauss,
        "gauss": cached,
    }
    return out


def _rng_from_safe(state: dict) -> dict:
    n = state["numpy"]
    out = dict(state)
    out["numpy"] = {
        "bit_generator": n["name"],
        "state": {"key": n["key"].numpy().astype(np.uint32), "pos": int(n["pos"])},
        "has_gauss": int(n["has_gauss"]),
        "gauss": float(n["gauss"]),
    }
    return out


def load_checkpoint(run_dir: str | Path) -> dict[str, Any]:
    path = Path(run_dir)
    path = path / "checkpoint.pt" if path.is_dir() else path
    if not path.exists():
        raise FileNotFoundError(f"no checkpoint at {path}")
    ckpt = torch.load(path, map_location="cpu", weights_only=True)
    if not isinstance(ckpt, dict) or ckpt.get("format") != CHECKPOINT_FORMAT:
        raise ValueError(f"{path} is not a smasv_mj training checkpoint")
    return ckpt
