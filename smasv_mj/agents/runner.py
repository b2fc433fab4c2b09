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

import dataclasses
import math
import signal
import sys
import time
from collections import deque
from pathlib import Path
from typing import Any

import numpy as np
import torch

from smasv_mj.agents.checkpoint import (
    CheckpointError,
    load_checkpoint_file,
    remove_stale_temp_files,
    save_checked,
)
from smasv_mj.agents.common import (
    ConfigError,
    NonFiniteError,
    check_finite,
    field,
    global_rng_state,
    require,
    resolve_device,
    set_global_rng_state,
)
from smasv_mj.agents.envs import make_env, observation_keys
from smasv_mj.agents.policy import CHECKPOINT_FORMAT, policy_meta_from_checkpoint
from smasv_mj.agents.run_folder import (
    EPISODE_COLUMNS,
    EPISODES_CSV,
    EVAL_COLUMNS,
    EVAL_CSV,
    CsvAppender,
    append_command,
    config_toml,
    default_run_dir,  # noqa: F401 - train.py's import
)
from smasv_mj.agents.run_folder import rng_from_safe as _rng_from_safe
from smasv_mj.agents.run_folder import rng_to_safe as _rng_to_safe
from smasv_mj.agents.run_folder import truncate_csv as _truncate_csv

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
    collectors: int = field(
        0, "environment worker processes feeding the learner (sac, ddpg; 0: this process)"
    )
    init_policy: str = field(
        "",
        "a policy file (or 'pretrained-static') whose actor starts this run's actor: inputs "
        "matched by observation key, new inputs start at zero weight (smasv_mj.agents.warm_start)",
    )
    stand_on_gate: bool = field(
        False,
        "act through the Rule 17(a)(i) gate (smasv_mj.agents.stand_on_gate) while exploring "
        "and evaluating: where the own ship stands on, the actor sees the observation with "
        "the observed ships left out; its policy files carry the gate",
    )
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
        require(0 <= self.seed < 2**31, f"seed must be in [0, 2**31), got {self.seed}")
        require(self.eval_every >= 0, "eval_every must be >= 0")
        require(self.eval_episodes >= 1, "eval_episodes must be >= 1")
        require(self.checkpoint_every >= 0, "checkpoint_every must be >= 0")
        require(self.log_every >= 1, "log_every must be >= 1")
        require(self.torch_threads >= 0, "torch_threads must be >= 0")
        require(self.collectors >= 0, "collectors must be >= 0")
        require(
            self.collectors == 0 or self.algo in ("sac", "ddpg"),
            f"collectors > 0 needs a replay-based algo (sac, ddpg), not {self.algo!r}",
        )
        require(bool(self.task), "task must not be empty")
        require(
            not (self.stand_on_gate and self.collectors),
            "stand_on_gate acts in this process: it needs collectors = 0",
        )


def episode_seed(seed: int, episode: int, stream: int = 0) -> int:
    """Seed of training episode ``episode`` (stream 0) or evaluation episode (stream 1)."""
    return int(np.random.SeedSequence([seed, stream, episode]).generate_state(1)[0])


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


def colregs_teacher_for(
    env,
    rules_13d_17b: bool = False,
    obstacle_m: float = 0.0,
    overtaken_hold: str = "beam",
    max_alteration_deg: float = 90.0,
):
    """The COLREGs teacher (``SACConfig.teacher_weight``) for one of our tasks with ships
    (``obstacle_m`` > 0: ``SACConfig.teacher_obstacle_m``, the lidar-aware alterations;
    ``overtaken_hold``, ``max_alteration_deg``: ``SACConfig.teacher_overtaken_hold``,
    ``teacher_max_alteration_deg``)."""
    from smasv_mj.tasks.colregs_teacher import ColregsTeacher

    u = env.unwrapped
    keys, sizes = getattr(u, "observation_keys", None), getattr(u, "observation_sizes", None)
    if keys is None or sizes is None:
        raise ConfigError("teacher_weight needs one of our tasks (its observation keys)")
    try:
        return ColregsTeacher(
            keys,
            sizes,
            rules_13d_17b=rules_13d_17b,
            obstacle_clearance_m=float(obstacle_m) if obstacle_m > 0 else None,
            overtaken_hold=overtaken_hold,
            max_alteration_deg=float(max_alteration_deg),
        )
    except ValueError as exc:
        raise ConfigError(f"teacher_weight: {exc}") from None


class Trainer:
    def __init__(
        self,
        run: RunConfig,
        algo_cfg,
        run_dir: Path,
        *,
        command: str = "",
        resume: dict | None = None,
        saved_run: RunConfig | None = None,
    ):
        from smasv_mj.agents import ALGOS

        self.run = run
        # What checkpoint.pt and config.toml record: ``run`` less the one-off flags of a resumed
        # session (``train --resume`` keeps them out unless --save-flags).
        self.saved_run = run if saved_run is None else saved_run
        self.algo_cfg = algo_cfg
        self.run_dir = Path(run_dir)
        self.command = command
        self.device = resolve_device(run.device)
        # 256-wide layers stop scaling beyond a few threads, and more threads only add
        # contention on a shared machine (two busy threads on two shared cores can collapse).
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
        sizes = getattr(self.env.unwrapped, "observation_sizes", None)
        self.obs_sizes = None if sizes is None else [int(n) for n in sizes]
        self.gate = None
        if run.stand_on_gate:
            from smasv_mj.agents.stand_on_gate import StandOnGate

            if self.obs_keys is None or self.obs_sizes is None:
                raise ConfigError("stand_on_gate needs one of our tasks (its observation keys)")
            try:
                self.gate = StandOnGate(self.obs_keys, self.obs_sizes)
            except ValueError as exc:
                raise ConfigError(f"stand_on_gate with task {run.task!r}: {exc}") from None
        self.agent = agent_cls(self.obs_dim, self.act_dim, algo_cfg, self.device, run.seed)
        self.agent.total_steps = run.total_steps
        if run.init_policy and resume is None:
            from smasv_mj.agents.warm_start import warm_start_actor

            warm_start_actor(self.agent, run.init_policy, self.env)
        if (
            getattr(algo_cfg, "teacher_weight", 0.0) > 0
            or getattr(algo_cfg, "hold_weight", 0.0) > 0
        ):
            self.agent.teacher = colregs_teacher_for(
                self.env,
                bool(getattr(algo_cfg, "teacher_13d_17b", False)),
                float(getattr(algo_cfg, "teacher_obstacle_m", 0.0)),
                str(getattr(algo_cfg, "teacher_overtaken_hold", "beam")),
                float(getattr(algo_cfg, "teacher_max_alteration_deg", 90.0)),
            )
        self.global_step = 0
        self.episodes = 0
        self.recent = {k: deque(maxlen=100) for k in ("return", "success", "collision", "length")}
        self.last_eval_step = -1
        self.wall_s = 0.0  # training wall time summed over sessions
        if resume is not None:
            self._restore(resume)
        remove_stale_temp_files(self.run_dir)  # left by a run killed mid-write

    # --- checkpoints ------------------------------------------------------------------------
    def _checkpoint(self) -> dict[str, Any]:
        return {
            "format": CHECKPOINT_FORMAT,
            "algo": self.run.algo,
            "run_config": dataclasses.asdict(self.saved_run),
            "algo_config": dataclasses.asdict(self.algo_cfg),
            "obs_dim": self.obs_dim,
            "act_dim": self.act_dim,
            "obs_keys": self.obs_keys,
            "obs_sizes": self.obs_sizes,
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
        # Both files carry the step and a checksum; a kill between the two writes leaves
        # checkpoint.pt one step ahead, and load_policy(run_dir) takes the newer.
        save_checked(ckpt, self.run_dir / "checkpoint.pt")
        save_checked(policy_meta_from_checkpoint(ckpt), self.run_dir / "policy.pt")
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
                "obs_sizes": self.obs_sizes,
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
            save_checked(online, path.with_name(path.stem + "_online.pt"))
        meta["in_training_eval"] = dict(stats)
        save_checked(meta, path)
        return path

    def _restore(self, ckpt: dict[str, Any]) -> None:
        if ckpt["obs_dim"] != self.obs_dim or ckpt["act_dim"] != self.act_dim:
            raise ConfigError(
                f"checkpoint spaces (obs {ckpt['obs_dim']}, act {ckpt['act_dim']}) differ from "
                f"the environment's (obs {self.obs_dim}, act {self.act_dim})"
            )
        try:
            self.agent.load_state_dict(ckpt["agent"])
            c = ckpt["counters"]
            self.global_step = int(c["global_step"])
            self.episodes = int(c["episodes"])
            self.last_eval_step = int(c["last_eval_step"])
            self.wall_s = float(c["wall_s"])
            for k, v in ckpt["recent"].items():
                self.recent[k].extend(v)
            set_global_rng_state(_rng_from_safe(ckpt["rng"]))
        except (KeyError, IndexError, TypeError, ValueError, RuntimeError, AttributeError) as exc:
            # The checksum matched, so the file is as written, but not by this version of the
            # agent (or its writer recomputed the checksum): say so instead of a traceback.
            detail = (str(exc).splitlines() or [""])[0][:200]
            raise CheckpointError(
                f"{self.run_dir / 'checkpoint.pt'}: cannot resume from it: the agent or RNG "
                f"state does not fit {self.run.algo} with this configuration "
                f"({type(exc).__name__}: {detail})"
            ) from None
        self.agent.interrupt_episode()
        # Rows written after the checkpoint by a run that was killed hard are not in it.
        _truncate_csv(self.run_dir / "episodes.csv", "episode", self.episodes + 1)
        _truncate_csv(self.run_dir / "eval.csv", "global_step", self.global_step + 1)

    # --- evaluation -------------------------------------------------------------------------
    eval_stream = 1
    """Episode-seed stream of the evaluations (its environment is built with seed + stream)."""

    def evaluate(
        self, stop: _Stop | None = None, episodes: int | None = None
    ) -> dict[str, float] | None:
        """``episodes`` (default ``eval_episodes``) deterministic episodes on the evaluation
        seeds, through the one rollout (``smasv_mj.evaluation.episode.run_episode``); None if
        a stop signal came."""
        from smasv_mj.evaluation.episode import run_episode

        if self.eval_env is None:
            self.eval_env = make_env(
                self.run.task, seed=self.run.seed + self.eval_stream, **self.run.task_options
            )

        def check_stop(k, env):
            if stop is not None and stop.reason:
                raise _Stopped

        returns, success, collision = [], [], []
        for i in range(episodes or self.run.eval_episodes):
            seed = episode_seed(self.run.seed, i, stream=self.eval_stream)
            try:
                rec = run_episode(self.eval_env, self._act, seed=seed, on_step=check_stop)
            except _Stopped:
                return None
            returns.append(_sum_in_order(rec.reward[1:]))
            success.append(float(rec.success))
            collision.append(float(rec.collision))
        return {
            "eval/episodic_return": float(np.mean(returns)),
            "eval/episodic_return_std": float(np.std(returns)),
            "eval/success_rate": float(np.mean(success)),
            "eval/collision_rate": float(np.mean(collision)),
        }

    def _act(self, obs) -> np.ndarray:
        """The deterministic action evaluation takes: through the gate when the run has one."""
        return self.agent.act(obs if self.gate is None else self.gate(obs))

    # --- the loop ---------------------------------------------------------------------------
    def train(self) -> int:
        """Train to ``total_steps`` (or a stop signal or an error), checkpoint, and return the
        exit status."""
        logs = self._open_session()
        stop = _Stop()
        old_handlers = stop.install()
        self._t0 = time.perf_counter()
        self._session_start_step = self.global_step
        self._losses = None  # of the last update this session
        try:
            exit_code = self._loop(logs, stop)
        except KeyboardInterrupt:
            exit_code = EXIT_INTERRUPT
        except NonFiniteError as exc:
            logs.bar.close()
            print(f"error: {exc}", file=sys.stderr)
            exit_code = EXIT_ERROR
        finally:
            for sig, handler in old_handlers.items():
                signal.signal(sig, handler)
            logs.close()
        return self._finish(exit_code)

    def _open_session(self) -> _SessionLogs:
        """The run folder's command line and configuration written, its logs opened."""
        from torch.utils.tensorboard import SummaryWriter
        from tqdm import tqdm

        run = self.run
        self.run_dir.mkdir(parents=True, exist_ok=True)
        append_command(self.run_dir, self.command)
        (self.run_dir / "config.toml").write_text(config_toml(self.saved_run, self.algo_cfg))
        return _SessionLogs(
            writer=SummaryWriter(
                str(self.run_dir / "tb"), purge_step=self.global_step if self.global_step else None
            ),
            episodes=CsvAppender(self.run_dir / EPISODES_CSV, EPISODE_COLUMNS),
            evals=CsvAppender(self.run_dir / EVAL_CSV, EVAL_COLUMNS),
            bar=tqdm(
                total=run.total_steps,
                initial=self.global_step,
                disable=not run.progress,
                dynamic_ncols=True,
                mininterval=1.0,
                desc=f"{run.algo} {run.task}",
            ),
        )

    def _loop(self, logs: _SessionLogs, stop: _Stop) -> int:
        run = self.run
        if run.collectors:  # experience from worker processes (agents/collector.py)
            from smasv_mj.agents.collector import collect_loop

            return collect_loop(self, logs, stop)
        episode = _EpisodeSums()
        obs = self._reset()
        while self.global_step < run.total_steps:
            if stop.reason:
                return EXIT_SIGTERM if stop.reason == "SIGTERM" else EXIT_INTERRUPT
            obs = self._step(obs, episode, logs)
            if run.eval_every and self.global_step % run.eval_every == 0:
                self._eval(logs, stop)
            if run.checkpoint_every and self.global_step % run.checkpoint_every == 0:
                self.save()
        if run.eval_every and self.last_eval_step != self.global_step:
            self._eval(logs, stop)
        return EXIT_OK

    def _reset(self) -> np.ndarray:
        obs, _ = self.env.reset(seed=episode_seed(self.run.seed, self.episodes))
        check_finite("observation (reset)", obs, self.global_step)
        return obs

    def _step(self, obs: np.ndarray, episode: _EpisodeSums, logs: _SessionLogs) -> np.ndarray:
        """One environment step and what the agent learns from it; the next observation."""
        # The stored transition keeps the observation as sailed (the critic sees the ships);
        # only what the actor is fed passes the gate.
        action = self.agent.explore(obs if self.gate is None else self.gate(obs))
        next_obs, reward, terminated, truncated, info = self.env.step(action)
        check_finite("observation", next_obs, self.global_step)
        check_finite("reward", reward, self.global_step)
        out = self.agent.observe(obs, action, float(reward), next_obs, terminated, truncated)
        if out is not None:
            self._losses = out
        self.global_step += 1
        episode.add(float(reward), info.get("reward_terms", {}))
        if self._losses is not None and self.global_step % self.run.log_every == 0:
            self._log_losses(logs.writer)
        if terminated or truncated:
            self._end_episode(info, episode, logs)
            episode.clear()
            next_obs = self._reset()
        logs.bar.update(1)
        return next_obs

    def _log_losses(self, writer) -> None:
        for k, v in self.agent.loss_dict(self._losses).items():
            if not math.isfinite(v):
                raise NonFiniteError(
                    f"{k} = {v} at step {self.global_step}: training diverged; "
                    "the last checkpoint is kept"
                )
            writer.add_scalar(k, v, self.global_step)
        steps = self.global_step - self._session_start_step
        writer.add_scalar("charts/SPS", steps / (time.perf_counter() - self._t0), self.global_step)

    def _finish(self, exit_code: int) -> int:
        """The final checkpoint and the session's summary line; the exit status."""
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
        steps = self.global_step - self._session_start_step
        print(
            f"{why}: step {self.global_step}/{self.run.total_steps}, {self.episodes} episodes, "
            f"{steps / max(wall, 1e-9):.0f} steps/s this session; "
            f"last-100 return {_mean(rec['return']):.1f}, success {_mean(rec['success']):.2f}; "
            f"checkpoint {path}"
        )
        if exit_code in (EXIT_SIGTERM, EXIT_INTERRUPT):
            # the interpreter that ran this, so the hint works outside an activated venv
            print(f"resume with: {sys.executable} -m smasv_mj.train --resume {self.run_dir}")
        return exit_code

    def _end_episode(self, info, episode: _EpisodeSums, logs: _SessionLogs) -> None:
        success = float(bool(info.get("success", False)))
        collision = float(bool(info.get("collision", False)))
        self.episodes += 1
        for k, v in (
            ("return", episode.ret),
            ("success", success),
            ("collision", collision),
            ("length", episode.length),
        ):
            self.recent[k].append(v)
        s, writer = self.global_step, logs.writer
        writer.add_scalar("charts/episodic_return", episode.ret, s)
        writer.add_scalar("charts/episode_length", episode.length, s)
        writer.add_scalar("charts/success_rate", _mean(self.recent["success"]), s)
        writer.add_scalar("charts/collision_rate", _mean(self.recent["collision"]), s)
        writer.add_scalar("charts/episodes", self.episodes, s)
        for name, value in episode.terms.items():
            writer.add_scalar(f"charts/reward/{name}", value, s)
        wall = self.wall_s + time.perf_counter() - self._t0
        logs.episodes.write(
            [s, self.episodes, episode.ret, episode.length, success, collision, round(wall, 3)]
        )
        logs.bar.set_postfix(
            ep=self.episodes,
            ret=f"{episode.ret:.1f}",
            succ=f"{_mean(self.recent['success']):.2f}",
            refresh=False,
        )

    def _eval(self, logs: _SessionLogs, stop: _Stop | None = None) -> None:
        stats = self.evaluate(stop)
        if stats is None:
            return
        for k, v in stats.items():
            logs.writer.add_scalar(k, v, self.global_step)
        self.last_eval_step = self.global_step
        self._snapshot(stats)
        logs.evals.write(
            [
                self.global_step,
                self.episodes,
                stats["eval/episodic_return"],
                stats["eval/episodic_return_std"],
                stats["eval/success_rate"],
                stats["eval/collision_rate"],
            ]
        )
        logs.bar.write(
            f"eval @ {self.global_step}: return {stats['eval/episodic_return']:.1f} "
            f"± {stats['eval/episodic_return_std']:.1f}, success {stats['eval/success_rate']:.2f}"
        )


@dataclasses.dataclass
class _EpisodeSums:
    """The current training episode's return, length and summed reward terms."""

    ret: float = 0.0
    length: int = 0
    terms: dict = dataclasses.field(default_factory=dict)

    def clear(self) -> None:
        self.ret, self.length, self.terms = 0.0, 0, {}

    def add(self, reward: float, terms: dict) -> None:
        self.ret += reward
        self.length += 1
        for name, value in terms.items():
            self.terms[name] = self.terms.get(name, 0.0) + float(value)


@dataclasses.dataclass
class _SessionLogs:
    """What one training session writes to: TensorBoard, the two CSV files, the progress bar."""

    writer: Any
    episodes: CsvAppender
    evals: CsvAppender
    bar: Any

    def close(self) -> None:
        self.bar.close()
        self.writer.close()
        self.episodes.close()
        self.evals.close()


class _Stopped(Exception):
    """A stop signal came during an evaluation episode."""


def _sum_in_order(rewards) -> float:
    """Rewards added one by one, first to last: the returns logged since the first runs."""
    total = 0.0
    for r in rewards.tolist():
        total += r
    return total


def _mean(xs) -> float:
    return float(np.mean(xs)) if len(xs) else float("nan")


def load_checkpoint(run_dir: str | Path) -> dict[str, Any]:
    """A run folder's (or a file's) training checkpoint, its checksum and content checked.

    Raises:
        CheckpointNotFoundError: no checkpoint there (also a ``FileNotFoundError``).
        CheckpointError: damaged, tampered with or impossible values, naming the file.
    """
    path = Path(run_dir)
    path = path / "checkpoint.pt" if path.is_dir() else path
    return load_checkpoint_file(path)
