"""The model card written beside a shipped policy file: how it was trained and what its
held-out evaluation measured."""

from __future__ import annotations

import platform
from dataclasses import dataclass
from pathlib import Path

import torch


def machine() -> str:
    """CPU model, torch threads, GPU and platform of this machine, in one line."""
    cpu = platform.processor() or platform.machine()
    try:
        for line in open("/proc/cpuinfo"):
            if line.startswith("model name"):
                cpu = line.split(":", 1)[1].strip()
                break
    except OSError:
        pass
    gpu = f", GPU {torch.cuda.get_device_name(0)}" if torch.cuda.is_available() else ""
    return f"{cpu} ({torch.get_num_threads()} torch threads{gpu}), {platform.platform()}"


@dataclass
class CardInputs:
    """What the card states: the run's records, the shipped file and its evaluation."""

    out: Path
    pretrained: bool  # out is the path load_policy("pretrained") reads
    run_dir: Path
    algo: str
    algo_config: dict
    run: dict  # the run's RunConfig as a dict
    counters: dict  # global_step, episodes, wall_s of the shipped actor
    commands: list[str]
    meta: dict  # the policy file's obs_dim, act_dim, obs_keys
    stats: dict  # evaluation_stats.summarize without per_episode
    eval_s: float
    episodes: int
    threshold: float
    reached: tuple[int, int] | None  # first_eval_reaching(run_dir, threshold)
    snapshot: int | None
    online: bool
    notes: list[str]


def _task_options_line(task: str, task_options: dict) -> str:
    """The run's task options, and the registered task's own defaults where it has any (a
    registered task may differ from the paper's reward without any option given)."""
    from smasv_mj import tasks

    try:
        registered = tasks.default_options(task)
    except ValueError:  # a scenario file or a gymnasium id
        registered = {}
    given = f"{task_options}" if task_options else "none"
    if registered:
        return f"- task options: {given}; `{task}`'s registered defaults: {registered}"
    return f"- task options: {given}" + ("" if task_options else " (the paper's reward)")


def model_card(c: CardInputs) -> str:
    run, stats, counters = c.run, c.stats, c.counters
    task_options = run.get("task_options") or {}
    card = [
        f"# Model card: `{c.out.name}`",
        "",
        f"- algorithm: {c.algo} (smasv_mj.agents), task `{run['task']}`, seed {run['seed']}",
        f"- trained for {counters['global_step']} environment steps, {counters['episodes']} "
        f"episodes, {counters['wall_s'] / 3600:.2f} h wall time",
        f"- evaluated on: {machine()} (training's torch threads are in its commands)",
        "- command(s), in order:",
        *[f"  - `{line}`" for line in c.commands],
        f"- observation: {c.meta['obs_dim']} floats, keys {c.meta['obs_keys']}; "
        f"action: {c.meta['act_dim']} in [-1, 1]",
        *(
            [
                "- behind the Rule 17(a)(i) stand-on gate (smasv_mj.agents.stand_on_gate): where "
                "the own ship stands on, the actor sees the observation with the observed ships "
                "left out; the file carries it (`stand_on_gate = true`)"
            ]
            if c.meta.get("stand_on_gate")
            else []
        ),
        f"- configuration: `{c.run_dir / 'config.toml'}` of the run; "
        f"{c.algo} settings {dict(c.algo_config)}",
        _task_options_line(run["task"], task_options),
        "",
        f"## Evaluation: {stats['episodes']} deterministic episodes ({c.eval_s:.0f} s)",
        "",
        f"Episodes on `{run['task']}`: {stats['conditions']}; seeded apart from training and "
        "from the in-training evaluations.",
        "",
        f"- success (goal reached without collision): {stats['success_rate']:.1%}",
        f"- collision (land, obstacle, ship, or leaving the chart): {stats['collision_rate']:.1%}",
        f"- return {stats['return_mean']:.1f} ± {stats['return_std']:.1f}, "
        f"length {stats['length_mean']:.0f} steps; the command moves by "
        f"{stats['command_change_mean']:.1%} of its range between decisions on average",
        *(
            [
                "- closest approach to a cylinder (hull centre to edge) in successful episodes: "
                f"median {stats['clearance_median_m']:.0f} m, 10th percentile "
                f"{stats['clearance_p10_m']:.0f} m; {stats['inside_s1_rate']:.0%} of them came "
                f"inside the safe distance S1 = {stats['safe_distance_m']:.0f} m"
            ]
            if "clearance_median_m" in stats
            else []
        ),
        "- first in-training evaluation with success ≥ "
        f"{c.threshold:.0%}: "
        + (f"step {c.reached[0]}, after {c.reached[1]} training episodes" if c.reached else "none"),
        "",
        f"Reproduce the evaluation: `python -m smasv_mj.agents.export {c.run_dir} "
        f"--episodes {c.episodes}"
        + (f" --snapshot {c.snapshot}" if c.snapshot is not None else "")
        + (" --online`" if c.online else "`"),
        "",
        "From the policy file alone (no run folder): `python -m smasv_mj.agents.export "
        + ("--policy pretrained" if c.pretrained else f"--policy {c.out}")
        + " --evaluate-only`",
    ]
    if c.notes:
        card += ["", "## Notes", "", *[f"- {line}" for line in c.notes]]
    return "\n".join(card) + "\n"
