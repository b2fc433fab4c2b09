"""``python -m smasv_mj.train``: train the paper's SAC (default) or a baseline on a task.

Examples::

    python -m smasv_mj.train                                   # SAC on env_train
    python -m smasv_mj.train --config train/sac_env_train.toml
    python -m smasv_mj.train --algo ppo-improved --task gym:Pendulum-v1 --total-steps 100000
    python -m smasv_mj.train --resume runs/env_train__sac__1__20260101-120000

Precedence: built-in defaults < ``--config`` TOML < command-line flags. The TOML file has the
run keys at top level (task, algo, total_steps, seed, device, eval_every, …) and the
algorithm's hyper-parameters in a table named after it (``[sac]``, ``["ppo-improved"]`` …);
an optional ``[task_options]`` table holds TaskConfig fields for the task (``reward = {clearance =
-100.0}``, ``unknown_obstacles = [1, 3]`` …), checked when the environment is built;
``--help-config`` lists every key with its default and meaning. Unknown keys, wrong types
and out-of-range values stop the run before it starts, naming the key.

Exit status: 0 done; 1 NaN/inf from the environment or a diverged loss (the last good
checkpoint is kept); 2 bad configuration or command line; 130 Ctrl-C and 143 SIGTERM (both
finish the current step and checkpoint first; continue with ``--resume``).
"""

from __future__ import annotations

import argparse
import dataclasses
import shlex
import sys
from pathlib import Path

from smasv_mj.agents import ALGO_NAMES
from smasv_mj.cli import command_line
from smasv_mj.inputs import read_toml
from smasv_mj.resources import data_dir

_STACK = (
    "ALGOS",
    "ConfigError",
    "config_from_dict",
    "describe_config",
    "allow_gym_id",
    "check_task_name",
    "RunConfig",
    "Trainer",
    "default_run_dir",
    "load_checkpoint",
)


def _load_stack() -> None:
    """Bind the training stack (torch) on first use: ``--help`` does not import it."""
    global ALGOS, ConfigError, config_from_dict, describe_config, allow_gym_id, check_task_name
    global RunConfig, Trainer, default_run_dir, load_checkpoint
    from smasv_mj.agents import ALGOS
    from smasv_mj.agents.common import ConfigError, config_from_dict, describe_config
    from smasv_mj.agents.envs import allow_gym_id, check_task_name
    from smasv_mj.agents.runner import RunConfig, Trainer, default_run_dir, load_checkpoint


def __getattr__(name: str):
    if name in _STACK:
        _load_stack()
        return globals()[name]
    raise AttributeError(f"module 'smasv_mj.train' has no attribute {name!r}")


# Flags that map onto RunConfig fields, and the ones a resumed run may change.
RUN_FLAGS = (
    "task",
    "algo",
    "total_steps",
    "seed",
    "device",
    "eval_every",
    "eval_episodes",
    "checkpoint_every",
    "log_every",
    "torch_threads",
    "collectors",
)
RESUMABLE = (
    "total_steps",
    "device",
    "eval_every",
    "eval_episodes",
    "checkpoint_every",
    "log_every",
    "torch_threads",
    "progress",
    "collectors",
)
# Algorithm settings a flag may set, new run or resumed. actor_ema changes what is evaluated
# and shipped, not what is learned; the CAPS weights add an actor-loss term, a fine-tuning step
# that command.txt and config.toml record (copy the run folder first to keep the original).
ALGO_FLAGS = {
    "actor_ema": ("sac",),
    "caps_temporal": ("sac",),
    "caps_spatial": ("sac",),
    "caps_sigma": ("sac",),
}


def build_parser() -> argparse.ArgumentParser:
    p = argparse.ArgumentParser(
        prog="python -m smasv_mj.train",
        description=__doc__,
        formatter_class=argparse.RawDescriptionHelpFormatter,
    )
    p.add_argument("--algo", choices=list(ALGO_NAMES), help="algorithm (default sac)")
    p.add_argument(
        "--task", help="task name, scenario file or gym:<registered id> (default env_train)"
    )
    p.add_argument(
        "--gym-id",
        metavar="ID",
        help="train on this gymnasium id, which may name a module to import (module:Env-v0); "
        "files never can",
    )
    p.add_argument(
        "--save-flags",
        action="store_true",
        help="with --resume: record the flags given (--checkpoint-every, --eval-every ...) in "
        "the run's config.toml and checkpoint for later resumes (default: this session only; "
        "--total-steps is always recorded)",
    )
    p.add_argument("--total-steps", type=int, help="environment steps for the whole run")
    p.add_argument("--seed", type=int)
    p.add_argument("--config", type=Path, help="TOML configuration file")
    p.add_argument("--device", help="cpu | cuda[:N] | auto (default auto)")
    p.add_argument(
        "--run-dir", type=Path, help="output folder (default runs/<task>__<algo>__<seed>__<time>)"
    )
    p.add_argument(
        "--resume",
        type=Path,
        metavar="RUN_DIR",
        help="continue the run in RUN_DIR from its checkpoint",
    )
    p.add_argument("--eval-every", type=int, help="evaluation interval in steps (0: off)")
    p.add_argument("--eval-episodes", type=int)
    p.add_argument("--checkpoint-every", type=int)
    p.add_argument("--log-every", type=int)
    p.add_argument("--torch-threads", type=int)
    p.add_argument(
        "--collectors", type=int, metavar="N", help="sac/ddpg: N env worker processes (0: none)"
    )
    p.add_argument("--no-progress", action="store_true", help="no progress bar")
    p.add_argument(
        "--actor-ema",
        type=float,
        metavar="EMA",
        help="sac: evaluate and ship a Polyak-averaged actor (coefficient per update, e.g. "
        "0.001; 0: the online actor); a resumed run may switch it",
    )
    p.add_argument(
        "--caps-temporal",
        type=float,
        metavar="W",
        help="sac: CAPS temporal smoothness weight on the actor (new or resumed run)",
    )
    p.add_argument(
        "--caps-spatial",
        type=float,
        metavar="W",
        help="sac: CAPS spatial smoothness weight on the actor (new or resumed run)",
    )
    p.add_argument(
        "--caps-sigma", type=float, metavar="S", help="sac: CAPS spatial noise (fraction of std)"
    )
    p.add_argument(
        "--help-config",
        action="store_true",
        help="list every configuration key with its default and exit",
    )
    return p


def load_toml(path: Path) -> dict:
    """A configuration file (UTF-8 TOML, a regular file of at most 4 MiB) as a dict."""
    _load_stack()
    if not Path(path).exists():
        raise ConfigError(f"config file {path} does not exist")
    return read_toml(path, "configuration file", ConfigError)


TRAIN_DIR = data_dir("train")
"""The shipped configurations, ``train/<algo>_<task>.toml`` (package data when installed)."""


def default_config_file(algo: str | None, task: str | None) -> Path | None:
    """``train/<algo>_<task>.toml`` for the run's algo (default sac) and task (default
    env_train), when the project ships one: a bare ``python -m smasv_mj.train`` is then
    exactly the README's main job (the tuned ``reward_scale`` included)."""
    path = TRAIN_DIR / f"{algo or 'sac'}_{task or 'env_train'}.toml"
    return path if path.exists() else None


def resolve(args: argparse.Namespace) -> tuple[RunConfig, object]:
    """Defaults < TOML (``--config``, else the shipped one for algo/task) < flags."""
    overrides = {k: getattr(args, k) for k in RUN_FLAGS if getattr(args, k) is not None}
    if args.no_progress:
        overrides["progress"] = False
    config = args.config
    if config is None:
        config = default_config_file(args.algo, args.task)
        if config is not None:
            print(f"configuration: {config} (pass --config to use another)")
    run, algo_cfg = build_configs(config, overrides)
    return run, apply_algo_flags(args, run.algo, algo_cfg)


def apply_algo_flags(args: argparse.Namespace, algo: str, algo_cfg):
    """``algo_cfg`` with the ``ALGO_FLAGS`` given on the command line set (and validated)."""
    _load_stack()
    values = {}
    for key, algos in ALGO_FLAGS.items():
        v = getattr(args, key, None)
        if v is None:
            continue
        if algo not in algos:
            raise ConfigError(f"--{key.replace('_', '-')} applies to {list(algos)}, not {algo!r}")
        values[key] = v
    if not values:
        return algo_cfg
    merged = {**dataclasses.asdict(algo_cfg), **values}
    return config_from_dict(type(algo_cfg), merged, f"--{algo} flags")


def build_configs(config: Path | None, overrides: dict) -> tuple[RunConfig, object]:
    """Configs from an optional TOML file with run-level ``overrides`` on top."""
    _load_stack()
    file = load_toml(config) if config else {}
    where = str(config) if config else "config"
    run_values = {k: v for k, v in file.items() if not isinstance(v, dict)}
    tables = {k: v for k, v in file.items() if isinstance(v, dict)}
    if "task_options" in tables:
        run_values["task_options"] = tables.pop("task_options")
    # The flags on their own first: a bad flag value is named as the flag's, not the file's.
    config_from_dict(RunConfig, overrides, "command-line flags")
    run_values.update(overrides)
    run = config_from_dict(RunConfig, run_values, where)
    check_task_name(run.task, f"{where}: task" if "task" not in overrides else "--task")
    unknown = sorted(set(tables) - set(ALGOS))
    if unknown:
        raise ConfigError(
            f"{where}: unknown table(s) {unknown}; tables are [task_options] and the algorithms' "
            f"{list(ALGOS)}"
        )
    other = sorted(set(tables) - {run.algo})
    if other:
        raise ConfigError(
            f"{where}: table(s) {other} do not belong to algo {run.algo!r}; remove them or set "
            f"algo accordingly"
        )
    _, cfg_cls = ALGOS[run.algo]
    algo_cfg = config_from_dict(cfg_cls, tables.get(run.algo, {}), f"{where}[{run.algo}]")
    return run, algo_cfg


RUN_FILES = (
    "checkpoint.pt",
    "policy.pt",
    "config.toml",
    "command.txt",
    "episodes.csv",
    "eval.csv",
    "snapshots",
    "tb",
)
"""What a run writes in its folder (a new run there would overwrite or mix with them)."""


def check_new_run_dir(run_dir: Path) -> None:
    """ConfigError unless ``run_dir`` can take a new run: it does not exist, or is a folder
    holding none of the files a run writes (``RUN_FILES``), so that nothing saved is lost."""
    if run_dir.exists() and not run_dir.is_dir():
        raise ConfigError(f"{run_dir}: --run-dir is an existing file, not a folder")
    if (run_dir / "checkpoint.pt").exists():
        raise ConfigError(f"{run_dir} already holds a run; use --resume {run_dir}")
    held = [name for name in RUN_FILES if (run_dir / name).exists()]
    if held:
        raise ConfigError(
            f"{run_dir} already holds {', '.join(held)} from another run, which a new run "
            "would overwrite; give a new --run-dir"
        )


def resolve_resume(args: argparse.Namespace) -> tuple[RunConfig, object, dict, RunConfig]:
    """The resumed run's config (with this session's flags), its algo config, the checkpoint,
    and the config to record (without one-off flags unless ``--save-flags``)."""
    _load_stack()
    if args.config is not None:
        raise ConfigError("--resume takes the configuration from the checkpoint; drop --config")
    ckpt = load_checkpoint(args.resume)
    where = f"{Path(args.resume) / 'checkpoint.pt' if Path(args.resume).is_dir() else args.resume}"
    run_values = dict(ckpt["run_config"])
    saved_values = dict(run_values)
    for k in ("task", "algo", "seed"):
        v = getattr(args, k)
        if v is not None and v != run_values[k]:
            raise ConfigError(f"--{k} {v!r} differs from the resumed run's {run_values[k]!r}")
    for k in RESUMABLE:
        v = getattr(args, k, None)
        if v is not None:
            run_values[k] = v
            if k == "total_steps" or args.save_flags:
                saved_values[k] = v
    if args.no_progress:
        run_values["progress"] = False
        if args.save_flags:
            saved_values["progress"] = False
    run = config_from_dict(RunConfig, run_values, f"{where}: run_config (with the flags)")
    saved = config_from_dict(RunConfig, saved_values, f"{where}: run_config")
    check_task_name(run.task, f"{where}: run_config.task")
    _, cfg_cls = ALGOS[run.algo]
    algo_cfg = config_from_dict(
        cfg_cls, dict(ckpt["algo_config"]), f"{where}: algo_config[{run.algo}]"
    )
    algo_cfg = apply_algo_flags(args, run.algo, algo_cfg)
    if run.total_steps <= ckpt["counters"]["global_step"]:
        print(
            f"note: the run already has {ckpt['counters']['global_step']} steps >= "
            f"total_steps {run.total_steps}; pass a larger --total-steps to train further"
        )
    return run, algo_cfg, ckpt, saved


@command_line
def main(argv: list[str] | None = None) -> int:
    parser = build_parser()
    args = parser.parse_args(argv)
    _load_stack()
    if args.gym_id is not None:
        if args.task is not None:
            parser.error("give one of --task and --gym-id")
        args.task = allow_gym_id(args.gym_id)
    if args.save_flags and args.resume is None:
        parser.error("--save-flags applies to --resume only")
    if args.help_config:
        print("top-level keys:\n" + describe_config(RunConfig))
        for name, (_, cls) in ALGOS.items():
            print(f"\n[{name}]\n" + describe_config(cls))
        return 0
    command = shlex.join(
        [sys.executable, "-m", "smasv_mj.train", *(sys.argv[1:] if argv is None else argv)]
    )
    try:
        if args.resume is not None:
            if args.run_dir is not None and Path(args.run_dir) != Path(args.resume):
                raise ConfigError("--resume continues in RUN_DIR itself; drop --run-dir")
            run, algo_cfg, ckpt, saved = resolve_resume(args)
            run_dir = args.resume
        else:
            run, algo_cfg = resolve(args)
            ckpt, saved = None, None
            run_dir = args.run_dir or default_run_dir(run.task, run.algo, run.seed)
            check_new_run_dir(Path(run_dir))
        trainer = Trainer(
            run, algo_cfg, Path(run_dir), command=command, resume=ckpt, saved_run=saved
        )
    except (ConfigError, FileNotFoundError) as exc:
        print(f"error: {exc}", file=sys.stderr)
        return 2
    print(f"run folder: {run_dir}")
    print(f"{run.algo} on {run.task}: {dataclasses.asdict(algo_cfg)}")
    return trainer.train()


if __name__ == "__main__":
    sys.exit(main())
