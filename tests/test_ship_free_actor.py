"""The ship-free actor (smasv_mj.agents.ship_free_actor): which states the static actor steers,
that a policy with one sails the static policy's very track where no ship is in sight, that the
command writes it, and that damaged entries are refused naming the file."""

from __future__ import annotations

import numpy as np
import pytest
import torch

from smasv_mj.agents.checkpoint import CheckpointError, load_policy_file, save_checked
from smasv_mj.agents.open_water import OPEN_WATER_KEY
from smasv_mj.agents.policy import PRETRAINED_DIR, PRETRAINED_PATH, Policy, load_policy
from smasv_mj.agents.ship_free_actor import SHIP_FREE_KEY, WHEN_KEY, main, ship_free_for
from smasv_mj.tasks.colregs_teacher import ColregsTeacher
from tests.test_colregs_teacher import (  # noqa: F401 (_one_torch_thread: autouse fixture)
    KEYS,
    SIZES,
    _one_torch_thread,
    at,
    observation,
)
from tests.test_stand_on_gate import ASTERN, FAR_PORT, STBD

ABEAM = at(1.5, 90.0, 0.0, 12.0)  # on the starboard beam, same course and speed: no risk

STATIC_PATH = PRETRAINED_DIR / "sac_env_train.pt"
STATIC_KEYS = ["target", "lidar", "proximity", "velocity", "rudder"]


@pytest.fixture(scope="module")
def metas():
    """(the shipped traffic-trained file without a ship-free actor and without the open-water
    autopilot that steers in its place in open water, the static policy's)."""
    shipped = load_policy_file(PRETRAINED_PATH)
    drop = (SHIP_FREE_KEY, WHEN_KEY, OPEN_WATER_KEY)
    ship = {k: v for k, v in shipped.items() if k not in drop}
    return ship, load_policy_file(STATIC_PATH)


def with_static(ship, static):
    return {**ship, SHIP_FREE_KEY: static}


def static_part(obs):
    offsets = np.cumsum((0, *SIZES))
    pos = {k: (offsets[i], offsets[i + 1]) for i, k in enumerate(KEYS)}
    return np.concatenate([obs[slice(*pos[k])] for k in STATIC_KEYS])


def test_the_static_actor_steers_exactly_where_the_fed_observation_shows_no_ship(metas):
    ship_meta, static_meta = metas
    both, ship, static = (
        Policy(with_static(ship_meta, static_meta)),
        Policy(ship_meta),
        Policy(static_meta),
    )
    teacher = ColregsTeacher(KEYS, SIZES, rules_13d_17b=True)
    assert both.ship_free is not None and ship.ship_free is None
    kinds = set()
    for route_rad in (-0.4, 0.0, 0.3):
        alone = observation(route_rad=route_rad)
        assert np.array_equal(both(alone), static(static_part(alone)))
        # ... which is not what the ship-trained actor steers there (else the test could not
        # tell the two apart).
        assert not np.allclose(ship(alone), static(static_part(alone)), atol=1e-3)
        # A ship to give way to: the ship-trained actor (and its layer / gate), unchanged.
        give_way = observation([STBD], route_rad=route_rad)
        ship.reset()
        both.reset()
        assert np.array_equal(both(give_way), ship(give_way))
        # Ships the gate leaves out (stood on for, before Rule 17(a)(ii)): the fed observation
        # shows none, so the static actor steers what it steers with no ship there; a ship the
        # gate leaves in (no risk of collision on this route) goes to the ship-trained actor.
        for other in (FAR_PORT, ASTERN):
            obs = observation([other], route_rad=route_rad)
            both.reset()
            ship.reset()
            if teacher.stand_on(obs[None])[0]:
                free = teacher.without_traffic(obs[None])[0]
                assert np.array_equal(both(obs), static(static_part(free)))
                kinds.add("stood on")
            else:
                assert np.array_equal(both(obs), ship(obs))
                kinds.add("left in")
    assert kinds == {"stood on", "left in"}
    # A dm_env mapping goes the same way.
    alone = observation(route_rad=0.2)
    mapping = dict(zip(KEYS, np.split(alone, np.cumsum(SIZES)[:-1]), strict=True))
    assert np.array_equal(both(mapping), both(alone))
    # The reported metadata keeps what the static actor is, not its weights.
    assert "policy" not in both.meta[SHIP_FREE_KEY]
    assert both.meta[SHIP_FREE_KEY]["task"] == "env_train"


def open_water(obs):
    """``obs`` with every lidar beam at its full range (the lidar-aware teacher reads an
    all-zero lidar as every course blocked)."""
    obs = obs.copy()
    obs[3:27] = 1.0
    return obs


def test_with_no_threat_the_static_actor_also_steers_beside_ships_at_no_risk(metas):
    ship_meta, static_meta = metas
    narrow = Policy(with_static(ship_meta, static_meta))
    wide = Policy({**with_static(ship_meta, static_meta), WHEN_KEY: "no_threat"})
    ship, static = Policy(ship_meta), Policy(static_meta)
    assert wide.ship_free.when == "no_threat" and narrow.ship_free.when == "no_ship"
    teacher = wide.ship_free.teacher
    for route_rad in (-0.1, 0.0, 0.2):
        # A ship at no risk: the narrow switch leaves it to the ship-trained actor, the wide
        # one to the static actor (fed the same observation: it reads no traffic rows).
        calm = open_water(observation([ABEAM], route_rad=route_rad))
        assert not teacher.label(calm[None])[1][0]
        for p in (narrow, wide, ship):
            p.reset()
        assert np.array_equal(narrow(calm), ship(calm))
        assert np.array_equal(wide(calm), static(static_part(calm)))
        assert not np.allclose(ship(calm), static(static_part(calm)), atol=1e-3)
        # A ship to give way to: the teacher acts, so the ship-trained actor steers in both.
        give_way = open_water(observation([STBD], route_rad=route_rad))
        assert teacher.label(give_way[None])[1][0]
        for p in (narrow, wide, ship):
            p.reset()
        assert np.array_equal(wide(give_way), ship(give_way))
        assert np.array_equal(narrow(give_way), ship(give_way))
        # The reading the Rule 17 layer hands over is the one the switch would make itself.
        for obs in (calm, give_way, open_water(observation([FAR_PORT], route_rad=route_rad))):
            wide.reset()
            wide(obs)
            assert wide.manoeuvre.acts == bool(teacher.label(obs[None])[1][0])
            flat = wide.gate(obs)
            alone = wide.ship_free(flat)
            told = wide.ship_free(flat, acts=wide.manoeuvre.acts)
            assert (alone is None) == (told is None)
            if alone is not None:
                assert np.array_equal(alone, told)


def test_where_no_ship_is_in_sight_it_sails_the_static_policys_track(metas, tmp_path):
    from smasv_mj.evaluation import run_episode
    from smasv_mj.tasks import load

    ship_meta, static_meta = metas
    path = tmp_path / "both.pt"
    save_checked(with_static(ship_meta, static_meta), path)
    tracks = {}
    for name, src in (("both", path), ("static", STATIC_PATH), ("ship", tmp_path / "ship.pt")):
        if name == "ship":
            save_checked(ship_meta, src)
        env = load("env_train", seed=5)
        rec = run_episode(env, load_policy(src), max_steps=150, seed=11)
        tracks[name] = rec.xy()
    assert np.array_equal(tracks["both"], tracks["static"])
    assert not np.allclose(tracks["ship"], tracks["static"], atol=1.0)


def test_the_command_writes_the_copy_and_refuses_what_it_cannot_use(tmp_path, capsys, metas):
    ship_meta, _ = metas
    src = tmp_path / "ship.pt"
    save_checked(ship_meta, src)
    out = tmp_path / "both.pt"
    assert main([str(src), "pretrained-static", str(out)]) == 0
    meta = load_policy_file(out)
    entry = meta[SHIP_FREE_KEY]
    assert entry["obs_keys"] == STATIC_KEYS and entry["source_file"] == "pretrained-static"
    new, old = meta["policy"]["state_dict"], ship_meta["policy"]["state_dict"]
    assert all(torch.equal(new[k], old[k]) for k in old)
    assert load_policy(out).ship_free.when == "no_ship" and meta[WHEN_KEY] == "no_ship"
    wide = tmp_path / "wide.pt"
    assert main([str(src), "pretrained-static", str(wide), "--when", "no-threat"]) == 0
    assert load_policy(wide).ship_free.when == "no_threat"
    # A ship-free actor that is itself a composite is refused; so are missing / corrupt files.
    assert main([str(src), str(PRETRAINED_PATH), str(tmp_path / "x.pt")]) == 2
    assert "plain actor" in capsys.readouterr().err
    assert main([str(tmp_path / "missing.pt"), "pretrained-static", str(tmp_path / "x.pt")]) == 2
    corrupt = tmp_path / "corrupt.pt"
    corrupt.write_bytes(b"not a policy")
    assert main([str(src), str(corrupt), str(tmp_path / "x.pt")]) == 2
    assert "corrupt.pt" in capsys.readouterr().err
    assert not (tmp_path / "x.pt").exists()


def test_an_unknown_switch_is_refused_naming_the_file(metas, tmp_path):
    ship_meta, static_meta = metas
    path = tmp_path / "policy.pt"
    save_checked({**with_static(ship_meta, static_meta), WHEN_KEY: "sometimes"}, path)
    with pytest.raises(CheckpointError, match="ship_free_when must be one of") as err:
        load_policy(path)
    assert str(path) in str(err.value)


def _nan_weights(static):
    p = dict(static["policy"])
    sd = dict(p["state_dict"])
    k = next(iter(sd))
    sd[k] = torch.full_like(sd[k], float("nan"))
    return {**static, "policy": {**p, "state_dict": sd}}


@pytest.mark.parametrize(
    "entry, message",
    [
        ("yes", "must be a policy's metadata"),
        (_nan_weights, "ship_free_policy.*NaN or inf"),
        (lambda s: {**s, "obs_keys": [*STATIC_KEYS[:-1], "ships"]}, "lacks"),
        (lambda s: {**s, "stand_on_gate": True}, "carries"),
        (lambda s: {**s, "obs_dim": 54}, "weights do not fit"),
        (lambda s: {**s, WHEN_KEY: "no_threat"}, "carries"),
    ],
)
def test_a_damaged_ship_free_entry_is_refused_naming_the_file(metas, tmp_path, entry, message):
    ship_meta, static_meta = metas
    value = entry(static_meta) if callable(entry) else entry
    path = tmp_path / "policy.pt"
    save_checked({**ship_meta, SHIP_FREE_KEY: value}, path)
    with pytest.raises(CheckpointError, match=message) as err:
        load_policy(path)
    assert str(path) in str(err.value)
    assert ship_free_for(ship_meta) is None
