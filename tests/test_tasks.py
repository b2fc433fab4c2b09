"""Suite test over every registered task (dm_control's ``suite_test`` is the model).

Specs hold; observations are finite and change, share no memory with each other, with the
next step's or with the physics, and hold no element constant unless it sits at its channel's
saturation; the same seed gives the identical episode; randomised resets differ; the reward
terms follow from the physics state (recomputed here from positions, heading and lidar); MuJoCo
raises no warnings; gymnasium's env checker passes; a NaN action is refused with a clear error;
the registry holds exactly the training tasks, one task per sea area and one per scenario file.
"""

from __future__ import annotations

import functools
import math

import numpy as np
import pytest

import smasv_mj
from smasv_mj.chart import list_charts
from smasv_mj.tasks import gym as smasv_gym
from smasv_mj.traffic import list_scenarios
from smasv_mj.units import nm_to_m

N_STEPS = 12


@functools.cache
def _env(task_name: str):
    return smasv_mj.load(task_name, seed=0)


def _reseed(env, seed):
    env.task._random = np.random.RandomState(seed)


def _rollout(env, seed, n=N_STEPS):
    """(observations, rewards) of a seeded episode with seeded random actions."""
    _reseed(env, seed)
    rng = np.random.default_rng(seed)
    ts = env.reset()
    obs = [smasv_gym.flatten(ts.observation)]
    rewards = []
    for _ in range(n):
        ts = env.step(rng.uniform(-1.0, 1.0, size=1))
        obs.append(smasv_gym.flatten(ts.observation))
        rewards.append(ts.reward)
        if ts.last():
            break
    return np.array(obs), np.array(rewards)


def _randomised(env) -> bool:
    task = env.task
    return task.world.random_routes or (
        task.config.unknown_obstacles[1] > 0 and task.world.unknown_slots > 0
    )


ALL = list(smasv_mj.ALL_TASKS)


def test_registry_holds_the_training_tasks_every_sea_area_and_every_scenario_once():
    training = {"env_train", "env_train_fixed", "env_train_paper", "env_train_traffic"}
    assert len(ALL) == len(set(ALL)), "a task name is registered twice"
    assert set(ALL) == training | set(list_charts()) | set(list_scenarios())
    assert "chesapeake" in ALL


@pytest.mark.parametrize("task_name", list_charts())
def test_a_sea_area_task_sails_its_own_chart(task_name):
    assert _env(task_name).task.world.chart.name == task_name


@pytest.mark.parametrize("task_name", ALL)
def test_specs_hold_and_observations_are_finite_and_change(task_name):
    env = _env(task_name)
    spec = env.observation_spec()
    action = env.action_spec()
    assert action.shape == (1,)
    assert action.minimum == -1.0 and action.maximum == 1.0
    obs, rewards = _rollout(env, seed=1)
    ts = env.reset()
    for key, value in ts.observation.items():
        assert value.shape == spec[key].shape, key
    assert np.all(np.isfinite(obs))
    assert np.all(np.isfinite(rewards))
    assert not np.allclose(obs[0], obs[-1]), "observation did not change while sailing"
    assert env.physics.data.warning.number.sum() == 0, "MuJoCo raised warnings"


@pytest.mark.parametrize("task_name", ALL)
def test_observation_arrays_share_no_memory(task_name):
    # dm_control suite_test: a step must not overwrite the arrays an earlier step returned.
    env = _env(task_name)
    first = env.reset().observation
    second = env.step(np.zeros(1)).observation
    arrays = [("reset", k, v) for k, v in first.items()] + [
        ("step", k, v) for k, v in second.items()
    ]
    physics = [env.physics.data.sensordata, env.physics.data.qpos, env.physics.data.xpos]
    for i, (when_a, key_a, a) in enumerate(arrays):
        for when_b, key_b, b in arrays[i + 1 :]:
            assert not np.may_share_memory(a, b), (when_a, key_a, when_b, key_b)
        for p in physics:
            assert not np.may_share_memory(a, p), (when_a, key_a, "physics")


def _saturated(task, key: str, index: int, value: float) -> bool:
    """Whether a constant observation element sits where its channel saturates: a beam
    with no return (range limit), no hull gap inside the proximity scale, an empty traffic
    slot or a clipped traffic feature, a target beyond the distance cap; in the paper's
    observation the virtual target's position holds until the waypoint switches."""
    from smasv_mj.tasks.navigation import TARGET_DISTANCE_CAP

    if task.config.observation == "paper":
        return key == "target" or (key == "lidar" and value == 1.0)
    return {
        "lidar": value == 1.0,
        "proximity": 0.0 <= value < 1e-6,
        "traffic": value in (-1.0, 0.0, 1.0),
        "target": index == 0 and value == TARGET_DISTANCE_CAP,
    }.get(key, False)


@pytest.mark.parametrize("task_name", ALL)
def test_no_observation_element_is_constant_unless_saturated(task_name):
    # dm_control suite_test: every element moves over a few random steps (two episodes).
    env = _env(task_name)
    rng = np.random.default_rng(3)
    seen = {k: [] for k in env.observation_spec()}
    for _ in range(2):
        ts = env.reset()
        for _ in range(8):
            for k, v in ts.observation.items():
                seen[k].append(np.array(v, dtype=float).ravel())
            ts = env.step(rng.uniform(-1.0, 1.0, size=1))
            if ts.last():
                break
    stuck = []
    for key, rows in seen.items():
        rows = np.array(rows)
        for i in np.flatnonzero(rows.std(axis=0) == 0):
            if not _saturated(env.task, key, int(i), float(rows[0, i])):
                stuck.append((key, int(i), float(rows[0, i])))
    assert not stuck, f"constant observation elements (key, index, value): {stuck}"


def _reward_oracle(env, target, xy_before):
    """The step's goal, yaw and obstacle terms recomputed from the physics state and the
    virtual target of the step, by the paper's formulas (Cui et al. 2023, eqs. 21-23)."""
    w = env.task.config.reward
    phys = env.physics
    xy = np.asarray(phys.position_xy("own"))
    d_before = float(np.hypot(*(target - xy_before)))
    d_now = float(np.hypot(*(target - xy)))
    bearing = math.atan2(target[0] - xy[0], target[1] - xy[1])  # clockwise from north
    err = (phys.heading("own") - bearing + math.pi) % (2 * math.pi) - math.pi
    nearest = float(np.min(phys.lidar_ranges("own")))
    if nearest < w.safe_distance_m:
        obstacle = w.obstacle_near
    elif nearest < w.radar_radius_m:
        obstacle = w.obstacle_seen
    else:
        obstacle = 0.0
    return {
        "goal": w.lambda_g * (d_before - d_now),
        "yaw": w.lambda_a * (w.t_r - abs(err)) * math.exp(-w.epsilon * d_now / nm_to_m(1.0)),
        "obstacle": obstacle,
    }


@pytest.mark.parametrize("task_name", ALL)
def test_reward_terms_follow_from_the_physics_state(task_name):
    env = _env(task_name)
    w = env.task.config.reward
    rng = np.random.default_rng(5)
    env.reset()
    for _ in range(N_STEPS):
        target = np.array(env.task.virtual_target("own"), dtype=float)
        xy_before = np.asarray(env.physics.position_xy("own"), dtype=float).copy()
        ts = env.step(rng.uniform(-1.0, 1.0, size=1))
        terms = env.task.reward_terms
        expect = _reward_oracle(env, target, xy_before)
        for name, value in expect.items():
            assert terms[name] == pytest.approx(value, rel=1e-9, abs=1e-9), name
        outcome = env.task.outcome
        terminal = {"sailing": 0.0, "arrived": w.reach}.get(outcome, w.collision)
        assert terms["terminal"] == terminal
        if w.clearance == 0.0:
            assert terms["clearance"] == 0.0
        rest = sum(v for k, v in terms.items() if k not in (*expect, "terminal"))
        assert ts.reward == pytest.approx(sum(expect.values()) + terminal + rest, abs=1e-9)
        if ts.last():
            break


@pytest.mark.parametrize("task_name", ALL)
def test_same_seed_same_episode_and_seeds_differ(task_name):
    env = _env(task_name)
    a = _rollout(env, seed=7)
    b = _rollout(env, seed=7)
    for x, y in zip(a, b, strict=True):
        np.testing.assert_array_equal(x, y)
    if _randomised(env):
        _reseed(env, 11)
        first = smasv_gym.flatten(env.reset().observation)
        _reseed(env, 12)
        second = smasv_gym.flatten(env.reset().observation)
        obstacles_11 = None
        _reseed(env, 11)
        env.reset()
        obstacles_11 = env.task.unknown_obstacles
        _reseed(env, 12)
        env.reset()
        obstacles_12 = env.task.unknown_obstacles
        assert not (np.array_equal(first, second) and np.array_equal(obstacles_11, obstacles_12)), (
            "different seeds gave identical resets"
        )


@pytest.mark.parametrize("task_name", ALL)
def test_nan_action_is_refused_with_a_clear_error(task_name):
    env = _env(task_name)
    env.reset()
    with pytest.raises(ValueError, match="finite"):
        env.step(np.array([np.nan]))
    with pytest.raises(ValueError, match="finite"):
        env.step(np.array([np.inf]))


def test_out_of_range_actions_are_clipped_to_the_spec():
    env = _env("env_train_fixed")
    _reseed(env, 3)
    env.reset()
    env.step(np.array([5.0]))
    assert env.physics.rudder_command("own") == pytest.approx(np.deg2rad(20.0))
    env.step(np.array([-5.0]))
    assert env.physics.rudder_command("own") == pytest.approx(-np.deg2rad(20.0))


@pytest.mark.parametrize("task_name", ["env_train", "env_train_fixed", "dover"])
def test_gymnasium_env_checker_passes(task_name):
    import gymnasium
    from gymnasium.utils.env_checker import check_env

    env = gymnasium.make(smasv_gym.env_id(task_name))
    check_env(env.unwrapped, skip_render_check=True)
    obs, info = env.reset(seed=0)
    assert env.observation_space.contains(obs)
    env.close()


def test_gymnasium_terminated_vs_truncated():
    """A collision terminates (discount 0); the time limit truncates (discount 1)."""
    env = smasv_gym.make("env_train_fixed", seed=0, time_limit_min_s=20.0, time_limit_factor=1e-6)
    env.reset(seed=0)
    terminated = truncated = False
    for _ in range(100):
        _, _, terminated, truncated, info = env.step(np.zeros(1, dtype=np.float32))
        if terminated or truncated:
            break
    assert truncated and not terminated
    assert info["outcome"] == "time_limit"


def test_unknown_task_and_bad_option_raise():
    with pytest.raises(ValueError, match="unknown task"):
        smasv_mj.load("no_such_sea")
    with pytest.raises(ValueError, match="unknown task option"):
        smasv_mj.load("env_train", rudder_gain=3)
    with pytest.raises(ValueError, match="observation"):
        smasv_mj.load("env_train", observation="pixels")


def test_an_unknown_obstacle_placed_at_reset_is_seen_and_hit():
    """Unknown obstacles are moved at reset: the lidar must see them and the hull must
    collide with them (MuJoCo's static-geometry midphase, built at compile time, missed
    them: a route-following ship sailed straight through)."""
    env = smasv_mj.load("env_train_fixed", seed=1, unknown_obstacles=(1, 1))
    env.reset()
    ((ox, oy, r),) = env.task.unknown_obstacles
    physics = env.physics
    ahead = r + 300.0  # put the ship 300 m short of the cylinder, heading at it (north)
    physics.set_ship_state("own", ox, oy - ahead, 0.0, physics.speed("own"))
    physics.forward()
    assert physics.lidar_ranges("own")[0] == pytest.approx(ahead - r, abs=2.0)
    for _ in range(60):
        ts = env.step(np.zeros(1))
        if ts.last():
            break
    assert env.task.outcome == "collision"
    assert ts.discount == 0.0
    assert env.task.reward_terms["terminal"] == -1000.0


@pytest.mark.parametrize("gap_m, speed_ms", [(3.0, 6.0), (0.5, 1.3), (1.5, 2.0)])
def test_a_hull_that_touches_and_bounces_clear_inside_one_control_step_has_collided(
    gap_m, speed_ms
):
    """Contacts are read at every physics step: reading them only at the end of the 2 s
    control step missed a bow-on hit at 12 kn (the hull bounced back, clear of the cylinder,
    within the step) and let trained policies learn to nudge obstacles aside."""
    env = smasv_mj.load("env_train_fixed", seed=1, unknown_obstacles=(1, 1))
    env.reset()
    ((ox, oy, r),) = env.task.unknown_obstacles
    physics = env.physics
    physics.set_ship_state("own", ox, oy - r - 58.0 - gap_m, 0.0, speed_ms)
    physics.forward()
    ts = env.step(np.zeros(1))
    assert physics.nu("own")[0] < 0.5 * speed_ms  # it did hit: the surge speed is gone
    assert env.task.outcome == "collision" and ts.discount == 0.0
    # Placing the ship elsewhere clears the record; a clean step does not collide.
    physics.set_ship_state("own", ox, oy - r - 2000.0, 0.0, speed_ms)
    assert not physics.in_contact("own")


@pytest.mark.parametrize("task_name", ["env_train", "dover"])
def test_every_episode_gets_its_unknown_obstacles_clear_of_start_and_goal(task_name):
    """The configured (min, max) unknown cylinders are placed in every episode, short random
    training routes included, each at least the safe distance S1 clear of the start and the
    goal (a 3 S1 margin used to leave a third of env_train episodes without any)."""
    env = smasv_mj.load(task_name, seed=3)
    lo, hi = env.task.config.unknown_obstacles
    s1 = env.task.config.reward.safe_distance_m
    counts = []
    for _ in range(25):
        env.reset()
        own = env.task.world.own
        start, goal = np.asarray(own.start_xy), np.asarray(own.waypoints[-1])
        obstacles = env.task.unknown_obstacles
        counts.append(len(obstacles))
        for x, y, r in obstacles:
            assert np.hypot(x - start[0], y - start[1]) >= s1 + r
            assert np.hypot(x - goal[0], y - goal[1]) >= s1 + r
    assert min(counts) >= lo and max(counts) <= hi, counts
    assert len(set(counts)) > 1  # the count itself is random


def test_proximity_observation_and_clearance_term_read_the_hull_gap():
    """The ``proximity`` channel is exp(-gap / L) per beam, gap = range less the hull's extent
    along the beam; the clearance term (ours, opt-in) reads the smallest gap."""
    from smasv_mj.scene.hull import beam_hull_extent_m
    from smasv_mj.tasks import reward as rw

    weights = {"clearance": -100.0, "clearance_distance_m": 463.0}
    env = smasv_mj.load("env_train_fixed", seed=1, unknown_obstacles=(1, 1), reward=weights)
    env.reset()
    ((ox, oy, r),) = env.task.unknown_obstacles
    physics = env.physics
    ahead = r + 300.0  # the hull's bow 300 - 58 = 242 m from the cylinder, heading at it
    physics.set_ship_state("own", ox, oy - ahead, 0.0, physics.speed("own"))
    physics.forward()
    obs = env.task.get_observation(physics)
    extent = beam_hull_extent_m()
    assert obs["proximity"][0] == pytest.approx(math.exp(-(300.0 - 58.0) / 116.0), abs=0.02)
    assert obs["proximity"][12] < 1e-20  # nothing astern within the radar radius
    ts = env.step(np.zeros(1))
    gap = float(np.min(physics.lidar_ranges("own") - extent))
    assert 200.0 < gap < 300.0 - 58.0
    w = env.task.config.reward
    assert env.task.reward_terms["clearance"] == pytest.approx(rw.clearance_term(w, gap))
    assert env.task.reward_terms["clearance"] < -10.0
    assert ts.reward == pytest.approx(sum(env.task.reward_terms.values()))
    # The paper's weights leave the term at zero.
    plain = smasv_mj.load("env_train_fixed", seed=1, unknown_obstacles=(1, 1))
    plain.reset()
    plain.physics.set_ship_state("own", ox, oy - ahead, 0.0, plain.physics.speed("own"))
    plain.step(np.zeros(1))
    assert plain.task.reward_terms["clearance"] == 0.0


def test_target_distance_saturates_where_env_train_legs_end():
    """A leg longer than any of env_train's reads as env_train's farthest target: the cap is
    above every training episode's target distance (so training observations are unchanged)
    and is what a 26+ km COLREG leg reads."""
    from smasv_mj.tasks.navigation import TARGET_DISTANCE_CAP

    env = smasv_mj.load("env_train", seed=3)
    farthest = 0.0
    for _ in range(40):
        farthest = max(farthest, float(env.reset().observation["target"][0]))
    assert 0.8 < farthest < TARGET_DISTANCE_CAP
    long_leg = smasv_mj.load("env4_colregs", seed=0)
    target = long_leg.reset().observation["target"]
    d = np.hypot(*(long_leg.task.virtual_target() - long_leg.physics.position_xy("own")))
    scale = long_leg.task.config.position_scale_m
    assert d / scale > TARGET_DISTANCE_CAP and target[0] == TARGET_DISTANCE_CAP


@pytest.mark.parametrize(
    "option, message",
    [
        # Before: "no" (a non-empty string) silently switched the speed action on.
        ({"speed_action": "no"}, "TaskConfig.speed_action must be true or false, got str 'no'"),
        ({"traffic_contacts": "off"}, "TaskConfig.traffic_contacts must be true or false"),
        # Before: AttributeError deep in the reward ('int' object has no attribute ...).
        ({"reward": 5}, "TaskConfig.reward must be a table of RewardWeights fields, got int 5"),
        # Before: TypeErrors ("cannot unpack non-iterable int", "'<=' not supported").
        ({"unknown_obstacles": 5}, "TaskConfig.unknown_obstacles must be a list of 2 integers"),
        ({"unknown_obstacles": [0, 1, 2]}, "must be a list of 2 integers, got list [0, 1, 2]"),
        ({"goal_radius_m": "5"}, "TaskConfig.goal_radius_m must be a number, got str '5'"),
        ({"unknown_obstacle_radius_m": [True, 3.0]}, "must be a list of 2 numbers"),
        ({"traffic_kinds": "head_on"}, "TaskConfig.traffic_kinds must be a list of strings"),
    ],
)
def test_task_options_of_the_wrong_type_are_refused_naming_the_field(option, message):
    from smasv_mj.tasks.config import TaskConfig

    with pytest.raises(ValueError) as info:
        TaskConfig(**option)
    assert message in str(info.value), str(info.value)


@pytest.mark.parametrize("task_name", ["env_train", "chesapeake"])
def test_a_random_route_episode_reports_its_own_route_length(task_name):
    """With ``random_routes`` every reset draws a new start, goal and A* route; the world's
    ``route_length_m`` is that route's, not the first episode's (or the chart default's)."""
    env = smasv_mj.load(task_name, seed=4, random_routes=True)  # env_train's own default too
    lengths = []
    for _ in range(3):
        env.reset()
        world = env.task.world
        w = np.asarray(world.own.waypoints, dtype=float)
        assert world.route_length_m == pytest.approx(
            np.sum(np.linalg.norm(np.diff(w, axis=0), axis=1))
        )
        lengths.append(world.route_length_m)
    assert len(set(lengths)) == 3


def test_route_options_on_a_scenario_task_are_refused_not_ignored():
    with pytest.raises(ValueError, match="scenario file: its routes are the file's"):
        smasv_mj.load("head_on_000", random_routes=True)
