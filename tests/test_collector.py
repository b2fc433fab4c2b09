"""Experience from worker processes (``collectors = N``): deterministic rounds, the agent's
update-to-data ratio, the same run-folder outputs."""

from __future__ import annotations

import csv

import pytest
import torch

from smasv_mj.agents.common import ConfigError
from smasv_mj.agents.runner import Trainer
from smasv_mj.train import build_configs


def _run(tmp_path, name, collectors, *, algo="sac", upd=1, steps=500):
    table = (
        f"[{algo}]\nlearning_starts = 100\nbatch_size = 16\nactor_hidden = [8]\n"
        f"critic_hidden = [8]\nupdates_per_step = {upd}\n"
    )
    cfg = tmp_path / f"{name}.toml"
    cfg.write_text(table)
    run, algo_cfg = build_configs(
        cfg,
        {
            "task": "gym:Pendulum-v1",
            "algo": algo,
            "seed": 3,
            "total_steps": steps,
            "eval_every": 0,
            "checkpoint_every": 0,
            "log_every": 50,
            "torch_threads": 1,
            "progress": False,
            "collectors": collectors,
        },
    )
    trainer = Trainer(run, algo_cfg, tmp_path / name)
    losses = []
    observe = trainer.agent.observe

    def recording(*a):
        out = observe(*a)
        if out is not None:
            losses.append({k: float(v) for k, v in out.items()})
        return out

    trainer.agent.observe = recording
    assert trainer.train() == 0
    with open(tmp_path / name / "episodes.csv", newline="") as fh:
        episodes = [(r["global_step"], r["return"]) for r in csv.DictReader(fh)]
    return trainer, losses, episodes


def test_the_synchronous_loop_is_bit_reproducible_from_its_seed(tmp_path):
    a, la, ea = _run(tmp_path, "a", 0)
    b, lb, eb = _run(tmp_path, "b", 0)
    assert len(la) == 401 and la == lb and ea == eb
    for p, q in zip(a.agent.actor.parameters(), b.agent.actor.parameters(), strict=True):
        assert torch.equal(p, q)


def test_collector_runs_repeat_bit_for_bit_and_keep_the_update_to_data_ratio(tmp_path):
    a, la, ea = _run(tmp_path, "c1", 2, upd=2)
    b, lb, eb = _run(tmp_path, "c2", 2, upd=2)
    assert la == lb and ea == eb
    for p, q in zip(a.agent.critic.parameters(), b.agent.critic.parameters(), strict=True):
        assert torch.equal(p, q)
    # As the synchronous loop: 2 updates per transition from the warm-up's end on.
    assert a.agent.env_steps == a.global_step == 500
    assert a.agent.updates == 2 * (500 - 100 + 1)
    # Two workers' Pendulum episodes (200 steps) end together; their returns differ.
    assert len(ea) == 2 and ea[0][1] != ea[1][1]
    s, _, e = _run(tmp_path, "sync", 0, upd=2)
    assert s.agent.updates == a.agent.updates
    assert e != ea  # other episodes, other exploration: the workers have their own seeds


def test_collectors_need_a_replay_based_agent(tmp_path):
    with pytest.raises(ConfigError, match="collectors"):
        build_configs(None, {"algo": "ppo", "collectors": 2})
