"""The training CLI end to end, in a subprocess, on gym:Pendulum-v1 with tiny budgets."""

from __future__ import annotations

import csv
import dataclasses
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest
import torch

from smasv_mj.agents import load_policy
from smasv_mj.agents.runner import load_checkpoint

TINY = {
    "sac": "[sac]\nlearning_starts = 100\nbatch_size = 32\n",
    "ddpg": "[ddpg]\nlearning_starts = 100\nbatch_size = 32\n",
    "ppo": "[ppo]\nn_steps = 128\nminibatches = 4\nepochs = 2\n",
    "ppo-improved": '["ppo-improved"]\nn_steps = 128\nminibatches = 4\nepochs = 2\n',
    "ac": "[ac]\n",
}
NETS = "actor_hidden = [16, 16]\ncritic_hidden = [16, 16]\n"
ENV = {**os.environ, "OMP_NUM_THREADS": "1"}


def write_config(tmp_path: Path, algo: str, extra: str = "") -> Path:
    path = tmp_path / f"{algo}.toml"
    path.write_text(f'task = "gym:Pendulum-v1"\nalgo = "{algo}"\n{extra}' + TINY[algo] + NETS)
    return path


def train(*args, timeout=120) -> subprocess.CompletedProcess:
    return subprocess.run(
        [sys.executable, "-m", "smasv_mj.train", "--no-progress", "--torch-threads", "1", *args],
        capture_output=True,
        text=True,
        timeout=timeout,
        env=ENV,
    )


@pytest.mark.parametrize("algo", ["sac", "ddpg", "ppo", "ppo-improved", "ac"])
def test_cli_trains_each_algorithm_with_a_tiny_budget(algo, tmp_path):
    run_dir = tmp_path / "run"
    out = train(
        "--config",
        str(write_config(tmp_path, algo)),
        "--total-steps",
        "400",
        "--eval-every",
        "400",
        "--eval-episodes",
        "1",
        "--run-dir",
        str(run_dir),
    )
    assert out.returncode == 0, out.stderr[-2000:]
    ckpt = load_checkpoint(run_dir)
    assert ckpt["algo"] == algo and ckpt["counters"]["global_step"] == 400
    assert ckpt["counters"]["episodes"] == 2  # Pendulum truncates at 200 steps
    assert ckpt["agent"]["updates"] > 0
    for name in ("config.toml", "command.txt", "episodes.csv", "eval.csv", "policy.pt"):
        assert (run_dir / name).exists(), name
    assert "smasv_mj.train" in (run_dir / "command.txt").read_text()
    tags = tb_tags(run_dir / "tb")
    assert {
        "charts/episodic_return",
        "charts/success_rate",
        "charts/SPS",
        "eval/episodic_return",
    } <= tags
    if algo == "sac":
        assert {
            "losses/qf1",
            "losses/qf2",
            "losses/actor",
            "losses/alpha",
            "losses/entropy",
            "losses/smoothness",
        } <= tags
    policy = load_policy(run_dir)
    a = policy(np.zeros(3, np.float32))
    assert a.shape == (1,) and np.all(np.abs(a) <= 1)
    # The resolved config.toml reproduces the run's configuration exactly.
    from smasv_mj.train import build_configs

    run, algo_cfg = build_configs(run_dir / "config.toml", {})
    assert run.algo == algo and run.total_steps == 400
    # repr: SAC's target_entropy defaults to NaN, and NaN != NaN.
    assert repr(dataclasses.asdict(algo_cfg)) == repr(ckpt["algo_config"])


def tb_tags(tb_dir: Path) -> set[str]:
    from tensorboard.backend.event_processing.event_accumulator import EventAccumulator

    acc = EventAccumulator(str(tb_dir))
    acc.Reload()
    return set(acc.Tags()["scalars"])


def tiny_sac_run(tmp_path: Path, steps: int = 300) -> Path:
    """A finished tiny SAC run on Pendulum (no evaluations) in ``tmp_path / "run"``."""
    cfg = write_config(tmp_path, "sac")
    run_dir = tmp_path / "run"
    first = train(
        "--config",
        str(cfg),
        "--total-steps",
        str(steps),
        "--eval-every",
        "0",
        "--run-dir",
        str(run_dir),
    )
    assert first.returncode == 0, first.stderr[-2000:]
    return run_dir


def test_budget_stop_then_resume_continues_step_counter_and_replay_memory(tmp_path):
    run_dir = tiny_sac_run(tmp_path)
    c1 = load_checkpoint(run_dir)
    resumed = train("--resume", str(run_dir), "--total-steps", "700")
    assert resumed.returncode == 0, resumed.stderr[-2000:]
    c2 = load_checkpoint(run_dir)
    assert c2["counters"]["global_step"] == 700
    buf1, buf2 = c1["agent"]["buffer"], c2["agent"]["buffer"]
    assert buf1["size"] == 300 and buf2["size"] == 700
    assert torch.equal(buf2["obs"][:300], buf1["obs"])  # the old memory is kept, not refilled
    # Pendulum's time limit at step 200 is a truncation: stored as not terminated (discount
    # γ, not 0), with the true final observation as s' (not the next episode's first one).
    assert bool((buf1["discount"] == np.float32(0.99)).all())
    assert not torch.equal(buf1["next_obs"][199], buf1["obs"][200])
    assert torch.equal(buf1["next_obs"][198], buf1["obs"][199])
    assert c2["agent"]["updates"] == c1["agent"]["updates"] + 400
    # The partial episode (steps 200-300) was dropped; episodes continue from there: 200 steps
    # each from step 300 → episodes end at 500 and 700.
    assert c2["counters"]["episodes"] == 3
    with open(run_dir / "episodes.csv") as fh:
        steps = [int(r["global_step"]) for r in csv.DictReader(fh)]
    assert steps == [200, 500, 700]
    assert len((run_dir / "command.txt").read_text().splitlines()) == 2


@pytest.mark.parametrize("sig, code", [(signal.SIGTERM, 143), (signal.SIGINT, 130)])
def test_a_signalled_run_checkpoints_and_resumes(sig, code, tmp_path):
    cfg = write_config(tmp_path, "sac", extra="checkpoint_every = 100\n")
    run_dir = tmp_path / "run"
    proc = subprocess.Popen(
        [
            sys.executable,
            "-m",
            "smasv_mj.train",
            "--no-progress",
            "--torch-threads",
            "1",
            "--config",
            str(cfg),
            "--total-steps",
            "1000000",
            "--eval-every",
            "0",
            "--run-dir",
            str(run_dir),
        ],
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
        env=ENV,
    )
    try:
        deadline = time.time() + 60
        while not (run_dir / "checkpoint.pt").exists() and time.time() < deadline:
            time.sleep(0.2)
        assert (run_dir / "checkpoint.pt").exists()
        time.sleep(1.0)
        proc.send_signal(sig)
        out, err = proc.communicate(timeout=60)
    finally:
        if proc.poll() is None:
            proc.kill()
    assert proc.returncode == code, err[-2000:]
    assert f"resume with: {sys.executable} -m smasv_mj.train --resume {run_dir}" in out
    c1 = load_checkpoint(run_dir)
    step = c1["counters"]["global_step"]
    assert step >= 100 and c1["agent"]["buffer"]["size"] == step
    resumed = train("--resume", str(run_dir), "--total-steps", str(step + 150))
    assert resumed.returncode == 0, resumed.stderr[-2000:]
    c2 = load_checkpoint(run_dir)
    assert c2["counters"]["global_step"] == step + 150
    assert c2["agent"]["buffer"]["size"] == step + 150


@pytest.mark.parametrize(
    "body, message",
    [
        ('algo = "sac"\n[sac]\nlearning_rate = 0.1\n', "unknown key.*'learning_rate'"),
        ('algo = "sac"\n[sac]\ngamma = 2.0\n', r"\[sac\].*gamma must be in"),
        ('algo = "sac"\ntotal_step = 5\n', "unknown key.*'total_step'"),
        ('algo = "sac"\n[ppo]\nepochs = 3\n', "do not belong to algo 'sac'"),
        ('algo = "sac"\n[sac]\nbatch_size = "big"\n', "batch_size: expected an integer"),
        ('algo = "nope"\n', "algo must be one of"),
        ("algo = \n", "not valid TOML"),
        ('algo = "sac"\nseed = -1\n', r"bad\.toml: seed must be in \[0, 2\*\*31\)"),
    ],
)
def test_bad_config_stops_with_a_clear_error(body, message, tmp_path, capsys):
    import re

    from smasv_mj.train import main

    path = tmp_path / "bad.toml"
    path.write_text('task = "gym:Pendulum-v1"\n' + body)
    assert main(["--config", str(path), "--run-dir", str(tmp_path / "run")]) == 2
    err = capsys.readouterr().err
    assert re.search(message, err), err
    assert not (tmp_path / "run" / "checkpoint.pt").exists()


def test_bad_config_through_the_cli_exits_2_naming_the_key(tmp_path):
    path = tmp_path / "bad.toml"
    path.write_text('task = "gym:Pendulum-v1"\n[sac]\ntua = 0.1\n')
    out = train("--config", str(path), "--run-dir", str(tmp_path / "run"), timeout=60)
    assert out.returncode == 2
    assert "unknown key(s) 'tua'" in out.stderr and "valid keys:" in out.stderr


def tiny_trainer(tmp_path: Path, name: str, algo: str = "sac", **run):
    from smasv_mj.agents.runner import Trainer
    from smasv_mj.train import build_configs

    cfg = write_config(tmp_path, algo)
    overrides = {
        "total_steps": 300,
        "eval_every": 0,
        "progress": False,
        "device": "cpu",
        "torch_threads": 1,
        **run,
    }
    r, a = build_configs(cfg, overrides)
    return Trainer(r, a, tmp_path / name)


def test_same_seed_gives_identical_runs_and_a_different_seed_does_not(tmp_path):
    t1, t2 = tiny_trainer(tmp_path, "a", seed=5), tiny_trainer(tmp_path, "b", seed=5)
    t3 = tiny_trainer(tmp_path, "c", seed=6)
    for t in (t1, t2, t3):
        assert t.train() == 0
    p1, p2, p3 = (t.agent.actor.state_dict() for t in (t1, t2, t3))
    assert all(torch.equal(p1[k], p2[k]) for k in p1)
    assert not all(torch.equal(p1[k], p3[k]) for k in p1)
    obs = np.random.default_rng(0).standard_normal((5, 3)).astype(np.float32)
    for o in obs:
        np.testing.assert_array_equal(t1.agent.act(o), t2.agent.act(o))


class _NanAfter:
    """Wraps an env so that its observation turns NaN at step ``n``."""

    def __init__(self, env, n):
        self.env, self.n, self.t = env, n, 0
        self.observation_space, self.action_space = env.observation_space, env.action_space
        self.unwrapped = env.unwrapped

    def reset(self, **kw):
        return self.env.reset(**kw)

    def step(self, a):
        self.t += 1
        obs, r, term, trunc, info = self.env.step(a)
        if self.t >= self.n:
            obs = obs.copy()
            obs[1] = np.nan
        return obs, r, term, trunc, info


def test_nan_observation_stops_with_a_clear_error_and_keeps_the_checkpoint(
    tmp_path, monkeypatch, capsys
):
    import smasv_mj.agents.runner as runner

    real = runner.make_env
    monkeypatch.setattr(runner, "make_env", lambda task, seed: _NanAfter(real(task, seed), 250))
    t = tiny_trainer(tmp_path, "nan", checkpoint_every=100, total_steps=1000)
    assert t.train() == 1
    err = capsys.readouterr().err
    assert "non-finite observation at step 249" in err and "indices [1]" in err
    ckpt = load_checkpoint(tmp_path / "nan")
    # Saved after the guard: the NaN transition is not in the replay memory.
    assert ckpt["counters"]["global_step"] == 249
    assert torch.isfinite(ckpt["agent"]["buffer"]["next_obs"]).all()


def test_every_shipped_training_config_validates():
    from smasv_mj.agents import ALGOS
    from smasv_mj.train import build_configs

    files = sorted((Path(__file__).resolve().parents[1] / "train").glob("*.toml"))
    assert len(files) >= 6
    seen = set()
    for path in files:
        run, algo_cfg = build_configs(path, {})
        assert isinstance(algo_cfg, ALGOS[run.algo][1])
        seen.add(run.algo)
    assert seen == set(ALGOS)


def test_task_options_table_reaches_the_environment_and_round_trips(tmp_path):
    from smasv_mj.agents.run_folder import config_toml
    from smasv_mj.agents.runner import Trainer
    from smasv_mj.train import build_configs

    path = tmp_path / "c.toml"
    path.write_text(
        'task = "env_train"\nalgo = "sac"\n[task_options]\nunknown_obstacles = [2, 2]\n'
        "reward = {clearance = -50.0, clearance_distance_m = 300.0}\n[sac]\n" + NETS
    )
    run, algo_cfg = build_configs(path, {"progress": False, "device": "cpu"})
    trainer = Trainer(run, algo_cfg, tmp_path / "run")
    config = trainer.env.unwrapped.dm_env.task.config
    assert config.reward.clearance == -50.0 and config.reward.clearance_distance_m == 300.0
    assert tuple(config.unknown_obstacles) == (2, 2)
    again = tmp_path / "again.toml"
    again.write_text(config_toml(run, algo_cfg))
    assert build_configs(again, {})[0].task_options == run.task_options


@pytest.mark.parametrize(
    "task, options, message",
    [
        ("env_train", "rudder_gain = 3\n", "unknown task option"),
        ("env_train", "reward = {clearance = 5.0}\n", "clearance must be <= 0"),
        ("env_train", "reward = 5\n", "TaskConfig.reward must be a table"),  # was AttributeError
        ("env_train", 'speed_action = "no"\n', "speed_action must be true or false"),
        ("gym:Pendulum-v1", "unknown_obstacles = [1, 1]\n", "are for smasv_mj tasks"),
    ],
)
def test_bad_task_options_exit_2_naming_them(task, options, message, tmp_path, capsys):
    from smasv_mj.train import main

    path = tmp_path / "bad.toml"
    path.write_text(f'task = "{task}"\nalgo = "sac"\n[task_options]\n{options}')
    assert main(["--config", str(path), "--run-dir", str(tmp_path / "run")]) == 2
    assert message in capsys.readouterr().err
    assert not (tmp_path / "run" / "checkpoint.pt").exists()


def test_resume_may_switch_on_the_averaged_actor_and_ships_it(tmp_path):
    run_dir = tiny_sac_run(tmp_path)
    assert "actor_avg" not in load_checkpoint(run_dir)["agent"]
    resumed = train("--resume", str(run_dir), "--total-steps", "500", "--actor-ema", "0.01")
    assert resumed.returncode == 0, resumed.stderr[-2000:]
    ckpt = load_checkpoint(run_dir)
    assert ckpt["algo_config"]["actor_ema"] == 0.01
    assert "actor_ema = 0.01" in (run_dir / "config.toml").read_text()
    avg, online = ckpt["agent"]["actor_avg"], ckpt["agent"]["actor"]
    shipped = torch.load(run_dir / "policy.pt", weights_only=True)["policy"]["state_dict"]
    assert all(torch.equal(shipped[k], avg[k]) for k in avg)
    assert not all(torch.equal(avg[k], online[k]) for k in avg)
    # A later resume without the flag keeps the run's setting.
    again = train("--resume", str(run_dir), "--total-steps", "600")
    assert again.returncode == 0, again.stderr[-2000:]
    assert load_checkpoint(run_dir)["algo_config"]["actor_ema"] == 0.01


@pytest.mark.parametrize(
    "algo, flag, value, message",
    [
        ("ddpg", "--actor-ema", "0.01", "--actor-ema applies to \\['sac'\\]"),
        ("sac", "--actor-ema", "1.5", "actor_ema must be"),
        ("sac", "--caps-temporal", "-1", "caps_temporal must be >= 0"),
        ("ppo", "--caps-spatial", "0.1", "--caps-spatial applies to"),
    ],
)
def test_a_bad_algorithm_flag_exits_2_naming_it(algo, flag, value, message, tmp_path, capsys):
    import re

    from smasv_mj.train import main

    cfg = write_config(tmp_path, algo)
    argv = ["--config", str(cfg), "--run-dir", str(tmp_path / "run"), flag, value]
    assert main(argv) == 2
    assert re.search(message, capsys.readouterr().err)


@pytest.mark.parametrize("held", ["policy.pt", "config.toml", "episodes.csv", "snapshots"])
def test_a_new_run_never_overwrites_another_runs_files(held, tmp_path, capsys):
    from smasv_mj.train import main

    # Before: only checkpoint.pt was looked for; a folder holding a run's policy.pt or
    # config.toml (say, a run whose checkpoint was deleted) got them overwritten.
    run_dir = tmp_path / "old_run"
    run_dir.mkdir()
    target = run_dir / held
    if held == "snapshots":
        target.mkdir()
    else:
        target.write_bytes(b"saved by an earlier run")
    cfg = write_config(tmp_path, "sac", "total_steps = 50\n")
    assert main(["--config", str(cfg), "--run-dir", str(run_dir), "--no-progress"]) == 2
    err = capsys.readouterr().err
    assert f"{run_dir} already holds {held}" in err and "give a new --run-dir" in err, err
    assert sorted(p.name for p in run_dir.iterdir()) == [held]
    if held != "snapshots":
        assert target.read_bytes() == b"saved by an earlier run"


def test_a_run_dir_that_is_a_file_exits_2_naming_it(tmp_path):
    # Before: a raw FileExistsError traceback from mkdir.
    path = tmp_path / "notes.txt"
    path.write_text("keep me")
    cfg = write_config(tmp_path, "sac", "total_steps = 50\n")
    done = train("--config", str(cfg), "--run-dir", str(path))
    assert done.returncode == 2, done.stderr[-2000:]
    assert "Traceback" not in done.stderr
    assert f"{path}: --run-dir is an existing file, not a folder" in done.stderr
    assert path.read_text() == "keep me"


@pytest.mark.parametrize(
    "flags, message",
    [
        (["--total-steps", "-5"], "command-line flags.total_steps = -5: out of range"),
        (["--seed", "-1"], "command-line flags: seed must be in"),
        (["--log-every", "0"], "command-line flags: log_every must be >= 1"),
    ],
)
def test_a_bad_run_flag_is_named_as_the_flag_not_the_config_file(flags, message, tmp_path, capsys):
    from smasv_mj.train import main

    # Before: the value typed on the command line was blamed on the --config file.
    cfg = write_config(tmp_path, "sac")
    assert main(["--config", str(cfg), "--run-dir", str(tmp_path / "run"), *flags]) == 2
    err = capsys.readouterr().err
    assert message in err and str(cfg) not in err, err
