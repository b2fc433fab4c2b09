"""The open-water autopilot (smasv_mj.agents.open_water): the states it steers in, that a
policy with it holds its route on open sea where the static actor swings off it, that it
changes nothing where anything is in sight, that the command writes it, and that a damaged
entry is refused naming the file."""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pytest

import smasv_mj
from smasv_mj.agents.checkpoint import (
    DIGEST_KEY,
    CheckpointError,
    load_policy_file,
    save_checked,
)
from smasv_mj.agents.open_water import CLEAR_FOR_S, OPEN_WATER_KEY, OpenWaterAutopilot, main
from smasv_mj.agents.policy import PRETRAINED_DIR, PRETRAINED_PATH, Policy, load_policy
from smasv_mj.agents.stand_on_gate import SIZES_KEY
from smasv_mj.evaluation import policy_source, run_episode
from smasv_mj.evaluation.battery import TASK_OPTIONS, battery_episodes
from smasv_mj.evaluation.scenario_files import without_targets, write_scenario
from smasv_mj.tasks.world import OWN_SHIP
from smasv_mj.units import nm_to_m
from tests.test_colregs_teacher import (  # noqa: F401 (_one_torch_thread: autouse fixture)
    KEYS,
    SIZES,
    _one_torch_thread,
    at,
    observation,
)
from tests.test_stand_on_gate import FAR_PORT, STBD

STATIC_PATH = PRETRAINED_DIR / "sac_env_train.pt"
LIDAR = slice(3, 27)  # KEYS' layout: target (3), then the 24 beams


def clear(obs, beam_fraction=1.0):
    """``obs`` with every beam reading ``beam_fraction`` of the radar range."""
    out = np.array(obs, dtype=np.float64)
    out[LIDAR] = beam_fraction
    return out


@pytest.fixture(scope="module")
def shipped():
    """The shipped file without its autopilot (what ``open_water`` was added to: FW)."""
    meta = load_policy_file(PRETRAINED_PATH)
    assert meta.get(OPEN_WATER_KEY) is True  # pretrained carries it since 2026-12-22
    return {k: v for k, v in meta.items() if k not in (OPEN_WATER_KEY, DIGEST_KEY)}


def test_it_steers_the_route_bearing_only_where_the_water_has_been_open():
    pilot = OpenWaterAutopilot(KEYS, SIZES)
    for route_deg in (-30.0, -5.0, 0.0, 8.0, 40.0):
        pilot.reset()
        obs = clear(observation(route_rad=math.radians(route_deg)))
        assert pilot.update(obs)  # open from the episode's start
        a = pilot(obs)
        assert a.shape == (1,) and -1.0 <= a[0] <= 1.0
        assert np.sign(a[0]) == np.sign(route_deg)  # towards the route, no yaw rate yet
        # The PD law: a yaw rate towards the route eases the rudder (derivative term).
        turning = obs.copy()
        turning[51 + 2] = 0.05 * np.sign(route_deg)  # velocity[2]: yaw rate in r L / U units
        if route_deg:
            assert abs(pilot(turning)[0]) < abs(a[0]) or abs(a[0]) == 1.0
    # One return hands the rudder back at once; it is taken again after CLEAR_FOR_S clear.
    one_short = clear(observation(route_rad=0.2))
    one_short[LIDAR.start + 7] = 0.9  # one beam returns at 3.15 nm
    assert not pilot.update(one_short) and pilot(one_short) is None
    free = clear(observation(route_rad=0.2))
    steps = [pilot.update(free) for _ in range(pilot.steps_needed)]
    assert not any(steps[:-1]) and steps[-1] and pilot(free) is not None
    assert pilot.steps_needed * pilot.dt_s == pytest.approx(CLEAR_FOR_S)
    assert not pilot.update(observation(route_rad=0.2))  # the helper's beams read 0: blocked
    pilot.reset()
    assert pilot.update(clear(observation(route_rad=0.2), 0.9995))  # within CLEAR_FRACTION
    with pytest.raises(ValueError, match="one observation"):
        pilot.update(np.zeros((2, sum(SIZES))))


def test_the_returns_of_observed_ships_do_not_count_but_the_rest_does():
    pilot = OpenWaterAutopilot(KEYS, SIZES)
    ship = at(1.5, 30.0, 180.0, 12.0)  # 2.8 km on the starboard bow
    obs = clear(observation([ship]))
    beam = 2  # 30 deg: the beam that sees it
    obs[LIDAR.start + beam] = (nm_to_m(1.5) - 20.0) / nm_to_m(3.5)  # its hull's near side
    assert pilot.clear_now(obs)
    obs[LIDAR.start + beam + 1] = 0.5  # a return beside it, from no ship: not open
    assert not pilot.clear_now(obs)
    no_row = clear(observation())
    no_row[LIDAR.start + beam] = obs[LIDAR.start + beam]  # the same return, no ship observed
    assert not pilot.clear_now(no_row)


def test_it_takes_the_rudder_only_where_the_static_actor_would(shipped):
    base, with_pilot = Policy(shipped), Policy({**shipped, OPEN_WATER_KEY: True})
    assert with_pilot.open_water is not None and base.open_water is None
    pilot = OpenWaterAutopilot(KEYS, SIZES)
    alone = clear(observation(route_rad=0.3))
    assert pilot.update(alone)
    assert np.array_equal(with_pilot(alone), pilot(alone))
    assert not np.allclose(base(alone), pilot(alone), atol=1e-3)  # else no test of the switch
    # Something in sight (the beams short): exactly the file without it, and for two minutes
    # after it is out of sight; then the autopilot again.
    blocked = clear(observation(route_rad=0.3), 0.6)
    assert np.array_equal(with_pilot(blocked), base(blocked))
    for _ in range(with_pilot.open_water.steps_needed - 1):
        assert np.array_equal(with_pilot(alone), base(alone))
    assert np.array_equal(with_pilot(alone), pilot(alone))
    # A ship to give way to (beams clear): the Rule 17 layer / ship-trained actor, unchanged.
    give_way = clear(observation([STBD], route_rad=0.3))
    for p in (base, with_pilot):
        p.reset()
    assert np.array_equal(with_pilot(give_way), base(give_way))
    # A ship stood on for, far on the port bow (the gate leaves it out): the route is held.
    stood_on = clear(observation([FAR_PORT], route_rad=0.3))
    with_pilot.reset()
    assert np.array_equal(with_pilot(stood_on), pilot(stood_on))


def test_a_file_without_a_ship_free_actor_steers_by_it_where_no_ship_is_seen():
    static = load_policy_file(STATIC_PATH)
    keys, sizes = list(static["obs_keys"]), [3, 24, 24, 3, 1]
    assert keys == ["target", "lidar", "proximity", "velocity", "rudder"]
    p = Policy({**static, SIZES_KEY: sizes, OPEN_WATER_KEY: True})
    obs = np.zeros(sum(sizes))
    obs[:3] = (1.0, math.sin(-0.2), math.cos(-0.2))
    obs[3:27] = 1.0
    obs[51] = 1.0  # surge speed 12 kn
    pilot = OpenWaterAutopilot(keys, sizes)
    pilot.update(obs)
    assert np.array_equal(p(obs), pilot(obs))
    obs[10] = 0.3
    assert np.array_equal(p(obs), Policy(static)(obs))


def _open_sea_track(policy_file: Path, folder: Path):
    """Heading (rad) and cross-track (m, east of the route) of the own ship on the COLREG
    battery's open sea with no target (route due north), every 2 s."""
    data = without_targets(battery_episodes(1, 0, types=("head_on",))[0][1])
    env = smasv_mj.load(str(write_scenario(data, folder, "open_sea")), seed=0, **TASK_OPTIONS)
    rec = run_episode(env, policy_source(str(policy_file)).make(env, "own"), seed=0)
    own = rec.ships[OWN_SHIP]
    return rec.t_s, own[:, 2], own[:, 1]


def test_on_open_sea_it_holds_the_route_the_static_actor_swings_off(shipped, tmp_path):
    path = tmp_path / "with_pilot.pt"
    save_checked({**shipped, OPEN_WATER_KEY: True}, path)
    t, psi, east = _open_sea_track(path, tmp_path)
    later = t >= 120.0
    assert later.sum() > 300
    assert np.max(np.abs(np.degrees(psi[later]))) < 1.0  # course held within 1 deg
    assert np.max(np.abs(east)) < 30.0  # on its track within 30 m
    # The file without it (the static actor steers there): the swing this module is for.
    without = tmp_path / "without_pilot.pt"
    save_checked(shipped, without)
    t0, psi0, east0 = _open_sea_track(without, tmp_path)
    assert np.max(np.degrees(psi0[t0 <= 600.0])) > 8.0
    assert np.max(np.abs(east0)) > 200.0


def test_the_command_writes_the_copy_and_a_damaged_entry_is_refused(tmp_path, capsys, shipped):
    out = tmp_path / "copy.pt"
    assert main([str(PRETRAINED_PATH), str(out)]) == 0
    assert load_policy_file(out)[OPEN_WATER_KEY] is True
    assert load_policy(out).open_water is not None
    # A plain static file (no obs_sizes): the layout from its task.
    plain = tmp_path / "static.pt"
    assert main(["pretrained-static", str(plain)]) == 0
    assert load_policy(plain).open_water is not None
    assert main([str(tmp_path / "missing.pt"), str(tmp_path / "x.pt")]) == 2
    assert "missing.pt" in capsys.readouterr().err
    bad = tmp_path / "bad.pt"
    save_checked({**shipped, OPEN_WATER_KEY: "yes"}, bad)
    with pytest.raises(CheckpointError, match="bad.pt.*open_water_autopilot must be true or false"):
        load_policy(bad)
    no_lidar = tmp_path / "no_lidar.pt"
    layout = zip(shipped["obs_keys"], shipped[SIZES_KEY], strict=True)
    keys, sizes = map(list, zip(*[(k, n) for k, n in layout if k != "lidar"], strict=True))
    save_checked(
        {**shipped, OPEN_WATER_KEY: True, "obs_keys": keys, SIZES_KEY: sizes,
         "obs_dim": sum(sizes), "ship_free_policy": None, "stand_on_gate": False,
         "rule_17_manoeuvre": False},
        no_lidar,
    )  # fmt: skip
    with pytest.raises(CheckpointError, match="no_lidar.pt.*open-water autopilot needs"):
        load_policy(no_lidar)
