"""The Rule 17(a)(i) stand-on gate (smasv_mj.agents.stand_on_gate): which states it changes,
that a gated policy file steers there what it steers with no ship in sight, that damaged gate
entries are refused naming the file, and that a gated policy holds its course on real battery
encounters it stands on for."""

from __future__ import annotations

import numpy as np
import pytest
import torch

from smasv_mj.agents.checkpoint import CheckpointError, load_policy_file, save_checked
from smasv_mj.agents.policy import PRETRAINED_DIR, PRETRAINED_PATH, Policy, load_policy
from smasv_mj.agents.stand_on_gate import StandOnGate, gate_for, main
from smasv_mj.tasks.colregs_teacher import ColregsTeacher
from tests.test_colregs_teacher import (  # noqa: F401 (_one_torch_thread: autouse fixture)
    KEYS,
    SIZES,
    _one_torch_thread,
    at,
    observation,
)

FAR_PORT = at(3.0, -45.0, 90.0, 12.0)  # crossing from port: the other ship gives way
NEAR_PORT = at(0.9, -45.0, 90.0, 12.0)  # within 1 nm, still on collision course: 17(a)(ii)
STBD = at(3.0, 45.0, 270.0, 12.0)  # crossing from starboard: the own ship gives way
ASTERN = at(1.5, 180.0, 0.0, 18.0)  # coming up from astern: it overtakes, the own ship stands on


@pytest.fixture(scope="module")
def gate():
    return StandOnGate(KEYS, SIZES)


@pytest.fixture(scope="module")
def teacher():
    return ColregsTeacher(KEYS, SIZES, rules_13d_17b=True)


def test_gate_leaves_the_ships_out_only_where_the_own_ship_stands_on(gate, teacher):
    cases = {
        "no ship": (observation(), False),
        "crossing from port, far": (observation([FAR_PORT]), True),
        "overtaken": (observation([ASTERN]), True),
        "crossing from port, within 1 nm (Rule 17(a)(ii))": (observation([NEAR_PORT]), False),
        "crossing from starboard (give way)": (observation([STBD]), False),
        "stand on for one, give way to another": (observation([FAR_PORT, STBD]), False),
    }
    for name, (obs, stands_on) in cases.items():
        out = gate(obs)
        assert out.shape == obs.shape, name
        if stands_on:
            assert np.array_equal(out, teacher.without_traffic(obs[None])[0]), name
            assert not np.array_equal(out, obs), name  # the traffic rows are gone
            assert np.all(out[-30:] == 0.0), name
        else:
            assert np.array_equal(out, obs), name
    # A batch is gated row by row, and the input is never written to.
    batch = np.stack([c[0] for c in cases.values()])
    before = batch.copy()
    rows = gate(batch)
    assert np.array_equal(batch, before)
    for k, obs in enumerate(batch):
        assert np.array_equal(rows[k], gate(obs))
    assert gate.mask(batch).tolist() == [c[1] for c in cases.values()]


def test_gate_refuses_an_observation_it_cannot_read():
    with pytest.raises(ValueError, match="traffic"):
        StandOnGate(KEYS[:-1], SIZES[:-1])
    with pytest.raises(ValueError, match="sizes"):
        StandOnGate(KEYS, SIZES[:-1])
    with pytest.raises(ValueError, match="expects 85"):
        StandOnGate(KEYS, SIZES)(np.zeros(84))


@pytest.fixture(scope="module")
def pretrained_meta():
    """The shipped policy's actor without its gate and its Rule 17 layer (the shipped file
    carries both, and a ship-free actor: left out too, so the actor alone steers)."""
    drop = ("ship_free_policy", "ship_free_when")
    meta = {k: v for k, v in load_policy_file(PRETRAINED_PATH).items() if k not in drop}
    return {**meta, "stand_on_gate": False, "rule_17_manoeuvre": False}


def gated(meta):
    return {**meta, "stand_on_gate": True, "obs_sizes": list(SIZES), "obs_keys": list(KEYS)}


def test_gated_policy_steers_as_if_the_ship_it_stands_on_for_were_not_there(
    pretrained_meta, teacher
):
    plain, with_gate = Policy(pretrained_meta), Policy(gated(pretrained_meta))
    assert plain.gate is None and with_gate.gate is not None
    stand_on = observation([FAR_PORT], route_rad=0.1)
    give_way = observation([STBD], route_rad=0.1)
    alone = observation(route_rad=0.1)
    # Standing on: exactly the ungated action on the observation without the ship ...
    free = teacher.without_traffic(stand_on[None])[0]
    assert np.array_equal(with_gate(stand_on), plain(free))
    # ... which is not what the ungated policy does when it sees the ship (else the test
    # could not tell the gate from no gate).
    assert not np.allclose(plain(stand_on), plain(free), atol=1e-4)
    # Elsewhere the gate changes nothing.
    for obs in (give_way, alone):
        assert np.array_equal(with_gate(obs), plain(obs))
    # A dm_env observation mapping goes through the same gate.
    mapping = dict(zip(KEYS, np.split(stand_on, np.cumsum(SIZES)[:-1]), strict=True))
    assert np.array_equal(with_gate(mapping), with_gate(stand_on))


@pytest.mark.parametrize(
    "change, message",
    [
        ({"stand_on_gate": "yes"}, "must be true or false"),
        ({"obs_sizes": None}, "missing"),
        ({"obs_sizes": [3, 24, 24, 3, 1, 29]}, "add up to 84"),
        ({"obs_keys": ["target", "lidar", "proximity", "velocity", "rudder", "ships"]}, "traffic"),
    ],
)
def test_a_damaged_gate_entry_is_refused_naming_the_file(
    pretrained_meta, tmp_path, change, message
):
    path = tmp_path / "policy.pt"
    save_checked({**gated(pretrained_meta), **change}, path)
    with pytest.raises(CheckpointError, match=message) as err:
        load_policy(path)
    assert str(path) in str(err.value)
    assert gate_for({**pretrained_meta, "stand_on_gate": False}) is None


def test_the_command_writes_a_gated_copy_and_refuses_a_policy_without_ships(
    tmp_path, capsys, pretrained_meta
):
    out = tmp_path / "gated.pt"
    assert main([str(PRETRAINED_PATH), str(out), "--task", "env_train_traffic"]) == 0
    meta = load_policy_file(out)
    assert meta["stand_on_gate"] is True and meta["obs_sizes"] == list(SIZES)
    new, old = meta["policy"]["state_dict"], pretrained_meta["policy"]["state_dict"]
    assert new.keys() == old.keys() and all(torch.equal(new[k], old[k]) for k in old)
    assert load_policy(out).gate is not None
    # The static policy never had a traffic input: nothing to gate.
    static = PRETRAINED_DIR / "sac_env_train.pt"
    assert main([str(static), str(tmp_path / "static.pt"), "--task", "env_train"]) == 2
    assert "nothing to gate" in capsys.readouterr().err
    assert not (tmp_path / "static.pt").exists()
    assert main([str(tmp_path / "missing.pt"), str(tmp_path / "x.pt")]) == 2
    corrupt = tmp_path / "corrupt.pt"
    corrupt.write_bytes(b"not a policy")
    assert main([str(corrupt), str(tmp_path / "x.pt")]) == 2
    assert "corrupt.pt" in capsys.readouterr().err
    assert main([str(PRETRAINED_PATH), str(tmp_path / "x.pt"), "--task", "no_such_task"]) == 2
    assert "unknown task" in capsys.readouterr().err
    assert not (tmp_path / "x.pt").exists()


def test_run_config_acts_through_the_gate_and_its_policy_files_carry_it(tmp_path, monkeypatch):
    from smasv_mj.agents.runner import ConfigError, RunConfig, Trainer
    from smasv_mj.agents.sac import SACConfig

    small = {"actor_hidden": [32, 32], "critic_hidden": [32, 32], "learning_starts": 10}
    with pytest.raises(ValueError, match="collectors = 0"):
        RunConfig(task="env_train_traffic", stand_on_gate=True, collectors=1).validate()
    with pytest.raises(ConfigError, match="traffic"):
        Trainer(
            RunConfig(task="env_train_paper", stand_on_gate=True, progress=False, device="cpu"),
            SACConfig(**small),
            tmp_path / "static",
            command="test",
        )
    run = RunConfig(
        task="env_train_traffic",
        stand_on_gate=True,
        total_steps=40,
        eval_every=40,
        eval_episodes=1,
        checkpoint_every=40,
        progress=False,
        device="cpu",
        torch_threads=1,
    )
    trainer = Trainer(run, SACConfig(**small), tmp_path / "run", command="test")
    assert isinstance(trainer.gate, StandOnGate)
    fed = []
    real = trainer.gate

    def recording(obs):
        fed.append(np.array(obs))
        return real(obs)

    monkeypatch.setattr(trainer, "gate", recording)
    assert trainer.train() == 0
    assert len(fed) >= 40  # every exploring step and every evaluation step went through it
    for path in (
        tmp_path / "run" / "policy.pt",
        *sorted((tmp_path / "run" / "snapshots").glob("*.pt")),
    ):
        meta = load_policy_file(path)
        assert meta["stand_on_gate"] is True, path
        assert meta["obs_sizes"] == list(SIZES), path
    assert load_policy(tmp_path / "run").gate is not None
    # Its export ships the gate in the file and says so on the card.
    from smasv_mj.agents.export import main as export_main

    out = tmp_path / "shipped" / "gated.pt"
    assert export_main([str(tmp_path / "run"), "--out", str(out), "--episodes", "1"]) == 0
    assert load_policy(out).gate is not None
    assert "stand-on gate" in out.with_suffix(".md").read_text()


def test_gated_policy_holds_on_battery_encounters_it_stands_on_for(pretrained_meta):
    """Real episodes, read as evaluation reads them (against the no-target twin): behind the
    gate the shipped policy's heading does not part from the twin's until Rule 17(a)(ii)."""
    from smasv_mj.evaluation.battery import run_battery
    from smasv_mj.evaluation.policies import PolicySource

    policy = Policy(gated(pretrained_meta))  # the traffic-trained actor alone behind the gate
    assert load_policy("pretrained").gate is not None  # the shipped file is gated itself
    source = PolicySource("gated", "pretrained + stand-on gate", policy)
    res = run_battery(source, 2, 1, log=lambda *a: None, types=("crossing_stand_on", "overtaken"))
    rows = [t["stand_on"] for e in res["episodes"] for t in e["targets"] if "stand_on" in t]
    assert len(rows) == 4
    for so in rows:
        assert so["t_critical_s"] is None or so["t_critical_s"] > 60.0  # there was time to hold
        assert so["held"] and so["max_deviation_deg"] < 0.5, so
