"""Shipping a policy: evaluation, policy file and model card."""

from __future__ import annotations

import json

import numpy as np
import pytest
import torch

from smasv_mj.agents import load_policy
from smasv_mj.agents.export import main as export_main
from smasv_mj.agents.runner import RunConfig, Trainer
from smasv_mj.agents.sac import SACConfig

torch.set_num_threads(1)


def _trained(tmp_path, actor_ema: float = 0.0, **run) -> Trainer:
    """A tiny SAC run on Pendulum, trained, in ``tmp_path / "run"``."""
    config = RunConfig(task="gym:Pendulum-v1", progress=False, device="cpu", torch_threads=1, **run)
    sac = SACConfig(
        learning_starts=50,
        batch_size=16,
        actor_hidden=(8,),
        critic_hidden=(8,),
        actor_ema=actor_ema,
    )
    trainer = Trainer(config, sac, tmp_path / "run", command="python -m smasv_mj.train ...")
    assert trainer.train() == 0
    return trainer


def test_export_writes_a_loadable_policy_and_a_model_card(tmp_path):
    trainer = _trained(tmp_path, total_steps=200, eval_every=0, seed=4)
    out = tmp_path / "shipped" / "sac_test.pt"
    note = "trained before the obstacle fix"
    args = [str(tmp_path / "run"), "--out", str(out), "--episodes", "2", "--note", note]
    assert export_main(args) == 0
    policy = load_policy(out)
    obs = np.array([0.3, -0.2, 0.1], np.float32)
    np.testing.assert_array_equal(policy(obs), trainer.agent.act(obs))
    card = out.with_suffix(".md").read_text()
    for needle in (
        "200 environment steps",
        "seed 4",
        "python -m smasv_mj.train ...",
        "2 deterministic episodes",
        "success (goal reached without collision): 0.0%",
        "## Notes\n\n- trained before the obstacle fix",
    ):
        assert needle in card, needle
    assert policy.meta["evaluation"]["episodes"] == 2


def test_the_card_states_the_evaluation_conditions_of_the_task():
    from smasv_mj.agents.envs import make_env
    from smasv_mj.agents.export import task_conditions

    text = task_conditions(make_env("env_train", seed=0))
    assert "random start, goal and A* route" in text
    assert "1-3 unknown cylinders (60-150 m radius" in text
    assert "observation `relative`" in text
    assert "fixed route" in task_conditions(make_env("env_train_fixed", seed=0))
    assert task_conditions(make_env("gym:Pendulum-v1", seed=0)) == "a gymnasium environment"


def test_every_evaluation_keeps_a_snapshot_and_export_ships_the_chosen_one(tmp_path):
    trainer = _trained(tmp_path, total_steps=300, eval_every=100, eval_episodes=1, seed=2)
    snaps = sorted((tmp_path / "run" / "snapshots").glob("policy_*.pt"))
    assert [p.name for p in snaps] == [f"policy_{s:09d}.pt" for s in (100, 200, 300)]
    first = torch.load(snaps[0], weights_only=True)
    assert (
        first["counters"]["global_step"] == 100
        and "eval/success_rate" in (first["in_training_eval"])
    )
    obs = np.array([0.3, -0.2, 0.1], np.float32)
    # The step-100 actor differs from the final one, and export ships exactly it.
    assert not np.array_equal(load_policy(snaps[0])(obs), trainer.agent.act(obs))
    out = tmp_path / "shipped.pt"
    args = [str(tmp_path / "run"), "--out", str(out), "--episodes", "1", "--snapshot", "100"]
    assert export_main(args) == 0
    np.testing.assert_array_equal(load_policy(out)(obs), load_policy(snaps[0])(obs))
    card = out.with_suffix(".md").read_text()
    assert "trained for 100 environment steps" in card and "--snapshot 100" in card
    with pytest.raises(SystemExit):
        export_main([str(tmp_path / "run"), "--out", str(out), "--snapshot", "150"])


def test_evaluate_only_validates_a_snapshot_or_its_online_actor_and_writes_no_policy(
    tmp_path, capsys
):
    from smasv_mj.agents.runner import episode_seed

    _trained(tmp_path, actor_ema=0.05, total_steps=200, eval_every=100, eval_episodes=1, seed=3)
    snaps = tmp_path / "run" / "snapshots"
    assert (snaps / "policy_000000200_online.pt").exists()
    obs = np.array([0.3, -0.2, 0.1], np.float32)
    averaged, online = (
        load_policy(snaps / "policy_000000200.pt"),
        load_policy(snaps / "policy_000000200_online.pt"),
    )
    assert not np.array_equal(averaged(obs), online(obs))
    out = tmp_path / "never.pt"
    results = {}
    for flag in ([], ["--online"]):
        path = tmp_path / f"val{len(flag)}.json"
        base = [str(tmp_path / "run"), "--out", str(out), "--snapshot", "200", "--episodes", "2"]
        argv = [*base, "--seed-stream", "3", "--evaluate-only", "--json", str(path), *flag]
        assert export_main(argv) == 0
        results[bool(flag)] = json.loads(path.read_text())
    assert not out.exists() and not out.with_suffix(".md").exists()
    printed = capsys.readouterr().out
    assert "snapshot 200 (online actor): 2 episodes on seed stream 3" in printed
    for r in results.values():
        assert r["seed_stream"] == 3 and r["global_step"] == 200
        seeds = [e["seed"] for e in r["per_episode"]]
        assert seeds == [episode_seed(3, i, stream=3) for i in range(2)]
        assert {e["outcome"] for e in r["per_episode"]} == {"time-out"}  # Pendulum never ends
    assert results[True]["online"] and not results[False]["online"]
    assert results[True]["return_mean"] != results[False]["return_mean"]
    # The shipped card's figures come from the held-out stream only.
    with pytest.raises(SystemExit):
        export_main([str(tmp_path / "run"), "--out", str(out), "--seed-stream", "3"])
    with pytest.raises(SystemExit):
        export_main([str(tmp_path / "run"), "--out", str(out), "--online", "--evaluate-only"])


def test_the_evaluation_measures_how_much_the_command_dithers():
    from smasv_mj.agents.export import evaluate_policy

    class Flip:
        sign = 1.0

        def __call__(self, obs):
            self.sign = -self.sign
            return np.array([self.sign], np.float32)

    flipping = evaluate_policy(Flip(), "gym:Pendulum-v1", 1, seed=0)
    steady = evaluate_policy(lambda obs: np.array([0.3], np.float32), "gym:Pendulum-v1", 1, 0)
    assert flipping["command_change_mean"] == pytest.approx(1.0)  # full range every decision
    assert steady["command_change_mean"] == 0.0
    assert flipping["per_episode"][0]["command_change"] == pytest.approx(1.0)


def test_a_shipped_policy_file_alone_reproduces_its_card_evaluation(tmp_path):
    _trained(tmp_path, total_steps=200, eval_every=0, seed=6)
    out = tmp_path / "shipped.pt"
    assert export_main([str(tmp_path / "run"), "--out", str(out), "--episodes", "2"]) == 0
    shipped = torch.load(out, weights_only=True)
    assert shipped["seed"] == 6 and shipped["task_options"] == {}
    again = tmp_path / "again.json"
    argv = ["--policy", str(out), "--evaluate-only", "--episodes", "2", "--json", str(again)]
    assert export_main(argv) == 0
    record = json.loads(again.read_text())
    assert record["return_mean"] == shipped["evaluation"]["return_mean"]
    assert record["seed_stream"] == 2
    for bad in (["--policy", str(out)], [str(tmp_path / "run"), "--policy", str(out)], []):
        with pytest.raises(SystemExit):
            export_main([*bad, "--evaluate-only"] if bad != ["--policy", str(out)] else bad)


def test_card_names_a_registered_tasks_own_defaults():
    """A registered task that differs from the paper without any option given (R_c at ten
    times the paper's weight in env_train_traffic) is not carded as 'the paper's reward'."""
    from smasv_mj.agents.model_card import _task_options_line

    line = _task_options_line("env_train_traffic", {})
    assert "colregs_scale" in line and "paper's reward" not in line
    assert _task_options_line("some_scenario.toml", {}).endswith("(the paper's reward)")
    assert "clearance" in _task_options_line("env_train", {"clearance": -1.0})


@pytest.mark.parametrize("flag", ["--eval-seed", "--seed-stream"])
def test_a_negative_seed_flag_exits_2_naming_it(flag, capsys):
    """It reached numpy's seeding as a traceback ("expected non-negative integer")."""
    argv = ["--policy", "pretrained", "--evaluate-only", "--episodes", "1", flag, "-2"]
    with pytest.raises(SystemExit) as stop:
        export_main(argv)
    assert stop.value.code == 2
    assert f"{flag} must be >= 0, got -2" in capsys.readouterr().err


def test_evaluate_only_on_a_run_honours_task_and_eval_seed(tmp_path):
    # Validation runs every candidate on the incumbent's episodes: `--eval-seed` and `--task`
    # must reach a run folder's evaluation, not only a policy file's (they were ignored there).
    from smasv_mj.agents.runner import episode_seed

    _trained(tmp_path, total_steps=200, eval_every=100, eval_episodes=1, seed=3)
    path = tmp_path / "val.json"
    argv = [str(tmp_path / "run"), "--snapshot", "200", "--episodes", "2", "--seed-stream", "3"]
    extra = ["--evaluate-only", "--task", "gym:Pendulum-v1", "--eval-seed", "11"]
    assert export_main([*argv, *extra, "--json", str(path)]) == 0
    r = json.loads(path.read_text())
    assert r["task"] == "gym:Pendulum-v1" and r["seed"] == 11
    seeds = [e["seed"] for e in r["per_episode"]]
    assert seeds == [episode_seed(11, i, stream=3) for i in range(2)]
    for flag in (["--task", "gym:Pendulum-v1"], ["--eval-seed", "11"]):
        with pytest.raises(SystemExit):  # a shipped card is evaluated on the run's own episodes
            export_main([str(tmp_path / "run"), "--out", str(tmp_path / "p.pt"), *flag])
