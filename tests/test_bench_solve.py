"""``python -m smasv_mj.bench solve``: the time-to-solve benchmark, end to end on tiny runs."""

from __future__ import annotations

import json

import gymnasium as gym
import numpy as np
import pytest

from smasv_mj.bench.__main__ import main


class _ArrivesWhenSteeringRight(gym.Env):
    """Three steps; success when the summed action is positive (a policy can learn it, an
    untrained deterministic one gets it for some seeds and not others)."""

    observation_space = gym.spaces.Box(-1.0, 1.0, (2,), np.float32)
    action_space = gym.spaces.Box(-1.0, 1.0, (1,), np.float32)

    def reset(self, *, seed=None, options=None):
        super().reset(seed=seed)
        self.t, self.sum = 0, 0.0
        return np.zeros(2, np.float32), {}

    def step(self, action):
        self.t += 1
        self.sum += float(action[0])
        done = self.t >= 3
        arrived = done and self.sum > 0
        # What the project's gymnasium adapter reports; the evaluations read the outcome.
        info = {"success": arrived, "outcome": "arrived" if arrived else "sailing"}
        return np.array([self.t / 3, self.sum / 3], np.float32), float(action[0]), done, False, info


@pytest.fixture(scope="module", autouse=True)
def _probe_env():
    gym.register("SolveProbe-v0", entry_point=_ArrivesWhenSteeringRight)
    yield
    gym.registry.pop("SolveProbe-v0", None)


def _config(tmp_path, name="tiny.toml", extra=""):
    p = tmp_path / name
    p.write_text(
        'algo = "sac"\n[sac]\nlearning_starts = 30\nbatch_size = 16\nactor_hidden = [8]\n'
        f"critic_hidden = [8]\n{extra}"
    )
    return p


def _solve(tmp_path, *flags, task="gym:SolveProbe-v0"):
    out = tmp_path / "solve"
    code = main(
        [
            "solve",
            "--task",
            task,
            "--seeds",
            "2",
            "--validation-episodes",
            "4",
            "--check-every",
            "30",
            "--out",
            str(out),
            *flags,
        ]
    )
    return code, json.loads((out / "solve.json").read_text()) if code == 0 else None


def test_a_task_the_policy_solves_reports_when_and_after_how_many_episodes(tmp_path, capsys):
    cfg = _config(tmp_path)
    code, res = _solve(tmp_path, "--config", str(cfg), "--target", "0.5", "--max-steps", "3000")
    assert code == 0
    assert len(res) == 2 and all(r["reached"] for r in res)
    for r in res:
        first_ok = next(c for c in r["checks"] if c["success"] >= 0.5)
        assert (r["steps"], r["episodes"]) == (first_ok["global_step"], first_ok["episodes"])
        assert r["steps"] % 30 == 0 and r["episodes"] == r["steps"] // 3
        assert 0 < r["train_wall_s"] <= r["wall_s"] <= r["total_wall_s"]
        assert r["total_steps"] == r["steps"]  # it stops at the first success
    text = capsys.readouterr().out
    assert "reached 2/2" in text and "machine: " in text and "load average" in text


def test_runs_that_do_not_get_there_say_not_reached_and_why(tmp_path, capsys):
    # Pendulum reports no success: no policy reaches any target there.
    base = _config(tmp_path)
    cand = _config(tmp_path, "cand.toml", "updates_per_step = 2\n")
    flags = ("--validation-episodes", "2", "--max-steps", "90")
    code, res = _solve(
        tmp_path, "--config", str(base), "--candidate", str(cand), *flags, task="gym:Pendulum-v1"
    )
    assert code == 0 and len(res) == 4
    assert {r["why_not"] for r in res} == {"max_steps 90"}
    assert all(r["wall_s"] is None and len(r["checks"]) == 3 for r in res)
    assert {r["best_success"] for r in res} == {0.0}
    text = capsys.readouterr().out
    assert "not reached (max_steps 90)" in text and "reached 0/2; not reached by any seed" in text

    code, res = _solve(tmp_path, "--config", str(base), "--budget-min", "1e-9", "--first-seed", "5")
    assert code == 0 and {r["why_not"] for r in res} == {"budget"}
    assert [r["seed"] for r in res] == [5, 6]
    assert all(r["checks"] == [] for r in res)


def test_a_run_stopped_by_a_signal_says_so_not_max_steps(tmp_path, monkeypatch):
    from smasv_mj.agents import runner

    monkeypatch.setattr(runner.Trainer, "train", lambda self: 143)  # what SIGTERM returns
    code, res = _solve(tmp_path, "--config", str(_config(tmp_path)), "--max-steps", "90")
    assert code == 0 and {r["why_not"] for r in res} == {"stopped (exit 143)"}


def test_bad_input_is_one_line_and_exit_2(tmp_path, capsys):
    assert main(["solve", "--config", str(tmp_path / "missing.toml")]) == 2
    assert "no such configuration file" in capsys.readouterr().err
    bad = tmp_path / "bad.toml"
    bad.write_text("[sac]\nbatch_size = -1\n")
    assert main(["solve", "--config", str(bad)]) == 2
    assert "batch_size" in capsys.readouterr().err
