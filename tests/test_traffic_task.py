"""Ships in training: random encounters drawn from the Rules, held speeds, the traffic view."""

from __future__ import annotations

import math

import numpy as np
import pytest

import smasv_mj
from smasv_mj.colregs import encounter_geometry
from smasv_mj.traffic.encounters import (
    ENCOUNTER_KINDS,
    EncounterError,
    own_state_at,
    sample_encounter,
)
from smasv_mj.units import kn_to_ms, ms_to_kn

ROUTE = np.array([[0.0, 0.0], [4000.0, 1500.0], [9000.0, 0.0]])
U_OWN = kn_to_ms(12.0)


@pytest.mark.parametrize("kind", ENCOUNTER_KINDS)
def test_drawn_encounters_are_the_kind_asked_for(kind):
    rs = np.random.RandomState(11)
    for _ in range(15):
        spec = sample_encounter(rs, kind, ROUTE, U_OWN)
        assert spec.kind == kind
        # replay both straight: the classifier sees the kind when the target comes in range
        for t in np.arange(0.0, spec.meet_time_s, 10.0):
            own = own_state_at(ROUTE, U_OWN, t)
            tgt = spec.start.advanced(t)
            if math.hypot(tgt.north - own.north, tgt.east - own.east) <= 6482.0:
                assert encounter_geometry(own, tgt).value == kind
                break
        # both ships holding course meet within the safe distance: risk of collision exists
        own_m = own_state_at(ROUTE, U_OWN, spec.meet_time_s)
        tgt_m = spec.start.advanced(spec.meet_time_s)
        assert math.hypot(tgt_m.north - own_m.north, tgt_m.east - own_m.east) < 926.0
        v = ms_to_kn(spec.start.speed)
        assert 5.0 <= v <= 20.0
        if kind == "overtaking":
            assert v <= 9.0
        if kind == "overtaken":
            assert v >= 15.0


def test_an_impossible_encounter_is_refused_not_faked():
    with pytest.raises(EncounterError):
        # overtaking needs a target 3 kn slower than own ship: impossible at 5 kn own speed
        sample_encounter(np.random.RandomState(0), "overtaking", ROUTE, kn_to_ms(5.0))
    with pytest.raises(ValueError, match="unknown encounter kind"):
        sample_encounter(np.random.RandomState(0), "sideways", ROUTE, U_OWN)


def _first_steps(env, n):
    ts = env.reset()
    obs = [ts.observation["traffic"].copy()]
    for _ in range(n):
        ts = env.step([0.0])
        obs.append(ts.observation["traffic"].copy())
    return env.task.traffic, np.array(obs)


def test_traffic_episodes_are_seeded_and_vary():
    a = smasv_mj.load("env_train_traffic", seed=4)
    b = smasv_mj.load("env_train_traffic", seed=4)
    c = smasv_mj.load("env_train_traffic", seed=5)
    counts = set()
    for _ in range(6):
        ta, oa = _first_steps(a, 3)
        tb, ob = _first_steps(b, 3)
        _first_steps(c, 0)
        assert [s.start for s in ta] == [s.start for s in tb]
        np.testing.assert_array_equal(oa, ob)
        counts.add(len(ta))
        assert 0 <= len(ta) <= 3
    assert len(counts) >= 2  # 0-3 ships: not always the same number


def test_target_ships_hold_their_drawn_speed():
    env = smasv_mj.load(
        "env_train_traffic",
        seed=2,
        traffic=(3, 3),
        unknown_obstacles=(0, 0),
        traffic_behaviours=(1.0, 0.0, 0.0),
    )
    env.reset()
    specs = env.task.traffic
    assert len(specs) == 3
    for _ in range(150):  # 5 minutes
        env.step([0.0])
    for k, spec in enumerate(specs):
        name = f"tr{k + 1:02d}"
        if env.task.outcomes[name] != "sailing":
            continue
        got = ms_to_kn(env.physics.speed(name))
        assert abs(got - ms_to_kn(spec.start.speed)) < 0.3, (name, got, spec)


def test_traffic_observation_describes_the_nearest_ships():
    env = smasv_mj.load("env_train_traffic", seed=0, traffic=(1, 1), unknown_obstacles=(0, 0))
    ts = env.reset()
    ph = env.physics
    own = ph.ship_state("own")
    # put the target 1 nm dead ahead on a reciprocal course
    x = own.east + 1852.0 * math.sin(own.heading)
    y = own.north + 1852.0 * math.cos(own.heading)
    ph.set_ship_state("tr01", x, y, own.heading + math.pi, kn_to_ms(10.0))
    ph.forward()
    row = env.task.traffic_observation(ph, "own").reshape(3, -1)
    assert row[0, 0] == 1.0 and row[1:, 0].sum() == 0.0
    assert row[0, 1] == pytest.approx(1852.0 / 6482.0, rel=1e-6)
    assert row[0, 2] == pytest.approx(0.0, abs=1e-6) and row[0, 3] == pytest.approx(1.0)
    assert row[0, 5] == pytest.approx(-1.0)  # reciprocal heading
    assert row[0, 6] == pytest.approx(-(10.0 + 12.0) / 12.0, rel=0.05)  # closing along the bow
    assert np.all(np.isfinite(ts.observation["traffic"]))


def test_target_ships_do_not_collide_with_each_other_unless_asked():
    for contacts, expect in ((False, "sailing"), (True, "collision")):
        env = smasv_mj.load(
            "env_train_traffic",
            seed=0,
            traffic=(2, 2),
            traffic_contacts=contacts,
            unknown_obstacles=(0, 0),
        )
        env.reset()
        ph = env.physics
        own = ph.ship_state("own")
        # both targets on one spot 2 nm astern of own ship (well clear of it)
        x = own.east - 3704.0 * math.sin(own.heading)
        y = own.north - 3704.0 * math.cos(own.heading)
        ph.set_ship_state("tr01", x, y, 0.0, 3.0)
        ph.set_ship_state("tr02", x + 20.0, y, math.pi / 2, 3.0)
        env.step([0.0])
        assert env.task.outcomes["tr01"] == expect
        assert env.task.outcome == "sailing"


def test_speed_action_is_an_option_and_slows_the_ship():
    env = smasv_mj.load("env_train", seed=1, speed_action=True)
    assert env.action_spec().shape == (2,)
    env.reset()
    for _ in range(100):
        env.step([0.0, -1.0])
    assert ms_to_kn(env.physics.speed("own")) < 9.0  # 200 s coasting down from 12 kn
    with pytest.raises(ValueError, match="shape"):
        env.step([0.0])


def test_multi_ship_run_ends_when_every_policy_ship_has_finished(tmp_path):
    """multi_ship_3 with the own ship's goal brought in to 1 nm beyond the centre: every ship
    runs the policy, so the run goes on after the own ship arrives (it leaves the scene and
    earns nothing) until the others have finished too."""
    import tomllib

    import smasv_mj
    from smasv_mj.evaluation.episode import drive_targets_with, run_episode
    from smasv_mj.evaluation.policies import policy_source
    from smasv_mj.evaluation.scenario_files import write_scenario
    from smasv_mj.resources import data_file

    data = tomllib.loads(data_file("scenarios", "multi_ship_3.toml").read_text())
    data["own"]["goal"] = {"north_nm": 1.0, "east_nm": 0.0}
    source = policy_source("pretrained-static")
    env = smasv_mj.load(str(write_scenario(data, tmp_path, "short_own")), seed=0)
    assert drive_targets_with(env, source) == ["ts01", "ts02"]
    rec = run_episode(env, source.make(env, "own"), seed=0)
    assert rec.ended_by == "terminal"
    assert set(rec.outcomes.values()) == {"arrived"}, rec.outcomes
    own_done = np.flatnonzero(~rec.sailing["own"])
    others_done = [np.flatnonzero(~rec.sailing[n])[0] for n in ("ts01", "ts02")]
    # Whichever ship finished last ended the run; after the own ship's arrival nothing is paid.
    assert rec.steps == max([own_done[0], *others_done])
    assert own_done[0] < min(others_done)  # the own ship finished first; the run went on
    assert np.all(np.asarray(rec.reward)[own_done[0] + 1 :] == 0.0)
    assert rec.sailing_or_last("own")[own_done[0] + 1 :].sum() == 0


def test_single_ship_runs_still_end_with_the_own_ship():
    import smasv_mj

    env = smasv_mj.load("head_on_000", seed=0)
    env.reset()
    env.task._outcome["own"] = "arrived"  # as if it had just arrived
    assert env.task.get_termination(env.physics) == 0.0
