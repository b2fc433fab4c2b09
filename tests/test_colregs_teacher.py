"""The COLREGs teacher (smasv_mj.tasks.colregs_teacher): who must act, to which side, and
that its rudder, driving the ship, keeps the Rules on real battery episodes."""

from __future__ import annotations

import math

import numpy as np
import pytest
import torch

from smasv_mj.colregs import ShipState, cpa, relative_bearing
from smasv_mj.tasks.colregs_teacher import ColregsTeacher
from smasv_mj.units import deg_to_rad, kn_to_ms, nm_to_m

KEYS = ("target", "lidar", "proximity", "velocity", "rudder", "traffic")
SIZES = (3, 24, 24, 3, 1, 30)
U = kn_to_ms(12.0)
RADAR = nm_to_m(3.5)
S1 = nm_to_m(0.5)


def traffic_row(me: ShipState, other: ShipState) -> list[float]:
    """One row of the task's traffic observation (Navigation.traffic_observation's layout)."""
    beta = relative_bearing(me, other)
    dpsi = other.heading - me.heading
    vn = other.speed * math.cos(other.heading) - me.speed * math.cos(me.heading)
    ve = other.speed * math.sin(other.heading) - me.speed * math.sin(me.heading)
    c, s = math.cos(me.heading), math.sin(me.heading)
    dcpa, tcpa = cpa(me, other)
    d = math.hypot(other.north - me.north, other.east - me.east)
    return [
        1.0,
        d / RADAR,
        math.sin(beta),
        math.cos(beta),
        math.sin(dpsi),
        math.cos(dpsi),
        (vn * c + ve * s) / U,
        (-vn * s + ve * c) / U,
        min(1.0, dcpa / (4 * S1)),
        max(-1.0, min(1.0, tcpa / 600.0)),
    ]


def observation(others=(), route_rad: float = 0.0, me: ShipState | None = None) -> np.ndarray:
    """A flat observation: own ship at the origin heading north at 12 kn (or ``me``), the
    route bearing ``route_rad`` from the bow, the given ships in the traffic rows."""
    me = me or ShipState(0.0, 0.0, 0.0, U)
    parts = {k: np.zeros(n) for k, n in zip(KEYS, SIZES, strict=True)}
    parts["target"][:] = (1.0, math.sin(route_rad), math.cos(route_rad))
    parts["velocity"][:] = (me.speed / U, 0.0, 0.0)
    rows = sorted(others, key=lambda o: math.hypot(o.north - me.north, o.east - me.east))
    for k, o in enumerate(rows[:3]):
        parts["traffic"][10 * k : 10 * k + 10] = traffic_row(me, o)
    return np.concatenate([parts[k] for k in KEYS])


@pytest.fixture(scope="module")
def teacher():
    return ColregsTeacher(KEYS, SIZES)


def at(range_nm, bearing_deg, heading_deg, speed_kn):
    b = deg_to_rad(bearing_deg)
    r = nm_to_m(range_nm)
    return ShipState(r * math.cos(b), r * math.sin(b), deg_to_rad(heading_deg), kn_to_ms(speed_kn))


def test_no_ship_no_teaching(teacher):
    a, acts = teacher(observation())
    assert not acts and a[0] == 0.0


@pytest.mark.parametrize(
    "target",
    [
        at(3.0, 0.0, 180.0, 12.0),  # head-on (Rule 14)
        at(3.0, 2.0, 182.0, 12.0),  # nearly head-on, a little to starboard
        at(3.0, 45.0, 270.0, 12.0),  # crossing from starboard (Rule 15): give way
        at(1.5, 0.0, 0.0, 5.0),  # overtaking a slow ship ahead (Rule 13)
    ],
    ids=["head_on", "head_on_offset", "crossing_give_way", "overtaking"],
)
def test_give_way_turns_to_starboard(teacher, target):
    assert cpa(ShipState(0, 0, 0, U), target)[0] < S1  # a real risk of collision
    a, acts = teacher(observation([target]))
    assert acts and a[0] > 0.5


def test_stand_on_holds_until_rule_17_a_ii(teacher):
    me = ShipState(0, 0, 0, U)
    far = at(3.0, -45.0, 90.0, 12.0)  # crossing from port: the other ship must give way
    assert cpa(me, far)[0] < S1
    a, acts = teacher(observation([far]))
    assert not acts  # Rule 17(a)(i): keep course and speed
    near = at(0.9, -45.0, 90.0, 12.0)  # still on collision course within 1 nm: it failed to act
    a, acts = teacher(observation([near]))
    assert acts and a[0] > 0.0  # Rule 17(c): not to port for a vessel on the port side


def test_overtaken_from_starboard_quarter_turns_away_to_port(teacher):
    me = ShipState(0, 0, 0, U)
    fast = ShipState(-nm_to_m(0.6), nm_to_m(0.05), 0.0, kn_to_ms(20.0))
    assert 112.5 < math.degrees(relative_bearing(me, fast)) < 180.0
    a, acts = teacher(observation([fast]))
    assert acts and a[0] < 0.0


@pytest.fixture(scope="module")
def teacher_13d_17b():
    return ColregsTeacher(KEYS, SIZES, rules_13d_17b=True)


def test_overtaker_stays_overtaking_after_the_own_ship_turned_away(teacher_13d_17b, teacher):
    """Rule 13(d): the own ship has turned 35 deg to port, away from a ship overtaking on its
    starboard quarter. Judged on the route (now 35 deg to starboard of the bow) that ship
    reads forward of the route's 22.5-deg-abaft-beam line, a crossing from starboard, and a
    route-frame teacher turned back to starboard into it; it is still the overtaking ship
    until it is past the own beam, so the teaching stays "away, to port"."""
    me = ShipState(0, 0, deg_to_rad(-35.0), U)
    fast = at(0.6, 100.0, -20.0, 19.0)
    obs = observation([fast], route_rad=deg_to_rad(35.0), me=me)
    assert 90.0 < math.degrees(relative_bearing(me, fast)) < 180.0  # abaft the own beam
    assert cpa(ShipState(0, 0, 0.0, U), fast)[0] < S1  # on the route: a risk of collision
    a, acts = teacher_13d_17b(obs)
    assert acts and a[0] < 0.0
    a0, acts0 = teacher(obs)  # the default (the shipped policy's) teacher: the route frame
    assert acts0 and a0[0] > 0.0
    g = teacher._geometry(obs[None])
    assert g["give_way_cross"][0, 0] and not g["overtaken"][0, 0]  # the route-frame reading
    assert teacher._still_overtaken(g)["overtaken"][0, 0]
    # Drawn forward of the own beam it is past: the route-frame reading stands again.
    ahead = at(0.6, 40.0, -20.0, 19.0)
    assert math.degrees(relative_bearing(me, ahead)) < 90.0
    g = teacher._geometry(observation([ahead], route_rad=deg_to_rad(35.0), me=me)[None])
    assert not teacher._still_overtaken(g)["overtaken"][0, 0]


def test_stand_on_acting_late_takes_the_alteration_that_best_aids(teacher_13d_17b, teacher):
    """Rule 17(b): acting as the stand-on vessel (a give-way ship crossing from port that has
    not acted, inside 1 nm), the teacher steers for the alteration whose closest CPA is
    the largest, not the smallest one that would clear a give-way vessel acting early. The
    own ship is already 60 deg to starboard of its route, so the two differ in the rudder."""
    me = ShipState(0, 0, deg_to_rad(60.0), U)
    crossing = at(0.9, -70.0, 105.0, 14.0)  # from port, inside 1 nm, on collision course
    obs = observation([crossing], route_rad=deg_to_rad(-60.0), me=me)
    g = teacher._geometry(obs[None])
    assert g["stand_on_cross"][0, 0]
    worst = []
    for dchi in teacher.alterations:  # own ship on the route's course + dchi (Rule 17(c))
        chi = g["chi_r"][0, 0] + dchi
        wx = g["vtx"][0, 0] - g["s_own"][0, 0] * math.cos(chi)
        wy = g["vty"][0, 0] - g["s_own"][0, 0] * math.sin(chi)
        dc, tc = teacher._cpa(g["px"][0, 0], g["py"][0, 0], wx, wy)
        worst.append(math.inf if tc < 0 else float(dc))
    worst = np.array(worst)
    smallest = int(np.argmax(worst >= teacher.clear_m))
    assert worst[smallest] >= teacher.clear_m and worst.argmax() > smallest
    a, acts = teacher_13d_17b(obs)
    assert acts

    def rudder(k):
        desired = g["chi_r"][0, 0] + teacher.alterations[k]
        return float(np.clip(teacher.kp * desired / teacher.max_rudder_rad, -1.0, 1.0))

    assert rudder(int(worst.argmax())) != pytest.approx(rudder(smallest))
    assert a[0] == pytest.approx(rudder(int(worst.argmax())))
    assert teacher(obs)[0][0] == pytest.approx(rudder(smallest))  # the default teacher's


def test_opening_ship_needs_nothing(teacher):
    past = at(1.0, 180.0, 180.0, 12.0)  # astern, sailing away
    assert not teacher(observation([past]))[1]


def test_alteration_is_held_while_the_route_is_not_clear(teacher):
    """The encounter is judged on the route's course: a ship already 40 deg to starboard of
    its route for a head-on target keeps being taught (it does not turn back into it)."""
    me = ShipState(0, 0, deg_to_rad(40.0), U)
    target = at(2.0, 0.0, 180.0, 12.0)
    a, acts = teacher(observation([target], route_rad=deg_to_rad(-40.0), me=me))
    assert acts and a[0] > -0.2  # holding (or widening) the starboard alteration


def test_two_threats_still_starboard(teacher):
    """Two give-way threats at once (head-on and crossing from starboard): still starboard."""
    ships = [at(3.0, 0.0, 180.0, 12.0), at(3.0, 40.0, 260.0, 12.0)]
    a, acts = teacher(observation(ships))
    assert acts and a[0] > 0.0


def test_batch_equals_rows(teacher):
    obs = np.stack(
        [
            observation(),
            observation([at(3.0, 0.0, 180.0, 12.0)]),
            observation([at(3.0, -45.0, 90.0, 12.0)]),
            observation([at(1.5, 0.0, 0.0, 5.0), at(2.0, 90.0, 270.0, 10.0)]),
        ]
    )
    a, acts = teacher(obs)
    for i in range(len(obs)):
        ai, ki = teacher(obs[i])
        assert ki == acts[i] and ai[0] == pytest.approx(a[i, 0])
    assert list(acts) == [False, True, False, True]


def test_refuses_an_observation_without_traffic():
    with pytest.raises(ValueError, match="traffic"):
        ColregsTeacher(("target", "velocity"), (3, 3))
    with pytest.raises(ValueError, match="inputs"):
        ColregsTeacher(KEYS, SIZES)(np.zeros(10))


def test_matches_the_task_observation():
    """The teacher reads the real task's observation: its keys, sizes and traffic rows (the
    synthetic rows above are the same layout)."""
    import smasv_mj
    from smasv_mj.evaluation.battery import TASK_OPTIONS, battery_episodes
    from smasv_mj.evaluation.scenario_files import write_scenario

    (_, data), *_ = battery_episodes(1, 5, ("head_on",))
    import tempfile

    env = smasv_mj.load(
        str(write_scenario(data, tempfile.mkdtemp(), data["name"])), seed=5, **TASK_OPTIONS
    )
    spec = env.observation_spec()
    assert tuple(spec) == KEYS and tuple(int(np.prod(v.shape)) for v in spec.values()) == SIZES
    physics, task = env.physics, env.task
    ts = env.reset()
    while ts.observation["traffic"][0] == 0.0:  # until the target is inside radar range
        ts = env.step(np.zeros(1))
    for _ in range(5):
        ts = env.step(np.array([0.3]))  # a turn: bearing, heading and velocity all change
    me = physics.ship_state("own")
    name = next(p.name for p in task.world.ships if p.name != "own")
    row = traffic_row(me, physics.ship_state(name))
    np.testing.assert_allclose(ts.observation["traffic"][:10], row, atol=1e-9)


def _drive(episode_type, seed, teacher_on):
    """Run one battery episode with the teacher where it acts and a straight-to-target
    steering elsewhere; returns (record, teacher's first action time or None)."""
    import tempfile

    import smasv_mj
    from smasv_mj.evaluation.battery import TASK_OPTIONS, battery_episodes
    from smasv_mj.evaluation.episode import run_episode
    from smasv_mj.evaluation.scenario_files import write_scenario

    (_, data), *_ = battery_episodes(1, seed, (episode_type,))
    env = smasv_mj.load(
        str(write_scenario(data, tempfile.mkdtemp(), data["name"])), seed=seed, **TASK_OPTIONS
    )
    t = ColregsTeacher(KEYS, SIZES)
    first = []

    def controller(obs):
        flat = np.concatenate([np.asarray(v, float).ravel() for v in obs.values()])
        a, acts = t(flat)
        if acts and teacher_on:
            first.append(env.physics.data.time)
            return a
        # Elsewhere: steer for the virtual target (the route), a plain P law.
        err = math.atan2(obs["target"][1], obs["target"][2])
        return np.array([max(-1.0, min(1.0, 2.0 * err))])

    rec = run_episode(env, controller, seed=seed)
    return rec, (first[0] if first else None)


@pytest.mark.parametrize("episode_type", ["head_on", "crossing_give_way"])
def test_teacher_driving_keeps_clear_to_starboard(episode_type):
    from smasv_mj.evaluation.encounters import target_encounters

    rec, t_first = _drive(episode_type, 11, teacher_on=True)
    base, _ = _drive(episode_type, 11, teacher_on=False)
    assert t_first is not None and rec.outcome == "arrived"
    (enc,) = target_encounters(rec)
    (enc0,) = target_encounters(base)
    assert enc.cpa_m >= S1 > enc0.cpa_m  # the route alone would pass inside S1
    # The first deviation from the teacher-free run is to starboard.
    own, own0 = rec.ships["own"], base.ships["own"]
    n = min(len(own), len(own0))
    dpsi = np.array(
        [math.remainder(a - b, 2 * math.pi) for a, b in zip(own[:n, 2], own0[:n, 2], strict=True)]
    )
    k = int(np.flatnonzero(np.abs(dpsi) > deg_to_rad(5.0))[0])
    assert dpsi[k] > 0.0


SMALL = {"actor_hidden": [32, 32], "critic_hidden": [32, 32]}


@pytest.fixture(autouse=True)
def _one_torch_thread():
    """Small nets: one thread is fastest, and immune to a busy machine's other processes."""
    n = torch.get_num_threads()
    torch.set_num_threads(1)
    yield
    torch.set_num_threads(n)


def _small_sac(obs_dim, teacher, **cfg):
    """A small SAC learning from its first update, with ``teacher`` as its COLREGs teacher."""
    from smasv_mj.agents.sac import SAC, SACConfig

    agent = SAC(obs_dim, 1, SACConfig(learning_starts=0, **SMALL, **cfg), "cpu", 0)
    agent.teacher = teacher
    return agent


def test_sac_teacher_term_pulls_the_actor_where_the_teacher_acts():

    torch.manual_seed(0)
    obs_dim = 4
    gen = torch.Generator().manual_seed(2)
    obs = torch.randn(64, obs_dim, generator=gen)
    act = torch.rand(64, 1, generator=gen) * 2 - 1
    rew = torch.zeros(64)

    class FakeTeacher:  # acts on the states with x0 > 0, asks for full starboard there
        def label(self, x):
            mask = x[:, 0] > 0
            none = np.zeros(len(x), dtype=bool)
            return np.where(mask[:, None], 1.0, 0.0), mask, none, none

    means = {}
    for w in (0.0, 5.0):
        agent = _small_sac(obs_dim, FakeTeacher(), teacher_weight=w, batch_size=64)
        for _ in range(200):
            losses = agent.update(obs, act, rew, obs, torch.full((64,), 0.99))
        assert (float(losses["losses/bc"]) > 0) == (w > 0)
        with torch.no_grad():
            mu = agent.actor.deterministic(obs)[:, 0]
        means[w] = (float(mu[obs[:, 0] > 0].mean()), float(mu[obs[:, 0] <= 0].mean()))
    assert means[5.0][0] > 0.5 and means[5.0][0] > means[0.0][0] + 0.3
    assert abs(means[5.0][1] - means[0.0][1]) < means[5.0][0] - means[0.0][0]


def test_sac_teacher_late_weight_weighs_only_the_late_states():
    """The late states' share of the teacher term is multiplied; the others' is unchanged."""
    from smasv_mj.agents.common import ConfigError
    from smasv_mj.agents.sac import SACConfig

    with pytest.raises((ConfigError, ValueError), match="teacher_late_weight"):
        SACConfig(teacher_late_weight=0.5).validate()
    with pytest.raises((ConfigError, ValueError), match="teacher_late_weight"):
        SACConfig(teacher_late_weight=5.0).validate()  # with no teacher term to weigh
    gen = torch.Generator().manual_seed(3)
    obs = torch.randn(64, 4, generator=gen)
    q = torch.tensor(1.0)

    def fake(late_rows):
        class FakeTeacher:  # acts everywhere towards full starboard; late where asked
            def label(self, x):
                acts = np.ones(len(x), dtype=bool)
                late = np.zeros(len(x), dtype=bool)
                late[late_rows] = True
                return np.ones((len(x), 1)), acts, np.zeros(len(x), dtype=bool), late

        return FakeTeacher()

    terms = {}
    for w, rows in ((1.0, []), (1.0, list(range(16))), (5.0, []), (5.0, list(range(16)))):
        torch.manual_seed(0)
        agent = _small_sac(4, fake(rows), teacher_weight=1.0, teacher_late_weight=w)
        terms[w, len(rows)] = float(agent._bc_terms(obs, q))
    with torch.no_grad():
        torch.manual_seed(0)
        agent = _small_sac(4, fake([]), teacher_weight=1.0)
        gap = (agent.actor.deterministic(obs) - 1.0).pow(2).sum(-1)
    assert terms[1.0, 0] == pytest.approx(float(gap.mean()), rel=1e-5)
    assert terms[1.0, 16] == pytest.approx(terms[1.0, 0]) == pytest.approx(terms[5.0, 0])
    expected = float((gap.sum() + 4.0 * gap[:16].sum()) / 64)  # 16 late rows weigh 5 times
    assert terms[5.0, 16] == pytest.approx(expected, rel=1e-5)


def test_late_states_are_those_acting_for_a_ship_the_own_ship_stands_on_for(teacher):
    far_port = at(3.0, -45.0, 90.0, 12.0)  # crossing from port, far: stand on (silent)
    near_port = at(0.9, -45.0, 90.0, 12.0)  # within 1 nm, still on collision course: act
    stbd = at(3.0, 45.0, 270.0, 12.0)  # crossing from starboard: give way
    astern = at(0.8, 180.0, 0.0, 18.0)  # overtaking from dead astern, inside 1 nm: act
    batch = np.stack(
        [observation([far_port]), observation([near_port]), observation([stbd]),
         observation([astern]), observation()]
    )  # fmt: skip
    _, acts, _, late = teacher.label(batch)
    assert acts.tolist() == [False, True, True, True, False]
    assert late.tolist() == [False, True, False, True, False]
    assert not (late & ~acts).any()


def test_sac_teacher_weight_needs_a_teacher():
    from smasv_mj.agents.sac import SAC, SACConfig

    agent = SAC(
        4, 1, SACConfig(teacher_weight=1.0, batch_size=8, learning_starts=0, **SMALL), "cpu", 0
    )
    x = torch.zeros(8, 4)
    with pytest.raises(RuntimeError, match="teacher"):
        agent.update(x, torch.zeros(8, 1), torch.zeros(8), x, torch.full((8,), 0.99))


def test_update_every_halves_the_updates():
    from smasv_mj.agents.sac import SAC, SACConfig

    counts = {}
    for every in (1, 2):
        cfg = SACConfig(
            batch_size=8, learning_starts=8, update_every=every, buffer_size=100, **SMALL
        )
        agent = SAC(3, 1, cfg, torch.device("cpu"), 0)
        for _ in range(40):
            agent.observe(np.zeros(3), np.zeros(1), 0.0, np.zeros(3), False, False)
        counts[every] = agent.updates
    assert counts[1] == 33 and counts[2] == 17


def test_vectorised_classification_agrees_with_the_colregs_module(teacher):
    """The teacher's batch classification is the twin of colregs.encounter_geometry: on 2,000
    random geometries (own ship on its route) every ship gets the same encounter type."""
    from smasv_mj.colregs import Encounter, encounter_geometry

    rng = np.random.default_rng(3)
    obs, expected = [], []
    for _ in range(2000):
        own_speed = kn_to_ms(rng.uniform(4.0, 20.0))
        me = ShipState(0.0, 0.0, rng.uniform(0.0, 2 * math.pi), own_speed)
        b, r = rng.uniform(0.0, 2 * math.pi), rng.uniform(100.0, RADAR)
        other = ShipState(
            r * math.cos(b),
            r * math.sin(b),
            rng.uniform(0, 2 * math.pi),
            kn_to_ms(rng.uniform(2, 25)),
        )
        obs.append(observation([other], me=me))
        expected.append(encounter_geometry(me, other))
    got = teacher.encounters(np.stack(obs))[:, 0]
    agree = np.array([g is e for g, e in zip(got, expected, strict=True)])
    assert agree.mean() == 1.0, [
        (g, e) for g, e, a in zip(got, expected, agree, strict=True) if not a
    ][:5]
    assert {e for e in expected} >= set(Encounter) - {Encounter.NONE}  # every type was drawn


# --------------------------------------------------------------------------- standing on
def test_stand_on_states_are_those_before_rule_17_a_ii(teacher):
    far_port = at(3.0, -45.0, 90.0, 12.0)  # crossing from port: the other ship gives way
    near_port = at(0.9, -45.0, 90.0, 12.0)  # within 1 nm, still on collision course
    stbd = at(3.0, 45.0, 270.0, 12.0)  # crossing from starboard: the own ship gives way
    batch = np.stack(
        [observation(), observation([far_port]), observation([near_port]), observation([stbd])]
    )
    assert teacher.stand_on(batch).tolist() == [False, True, False, False]
    action, acts, stand_on, late = teacher.label(batch)  # the learner's one-pass reading
    assert np.array_equal(stand_on, teacher.stand_on(batch))
    assert np.array_equal(acts, teacher(batch)[1]) and np.array_equal(action, teacher(batch)[0])
    # A give-way duty to another ship overrides standing on (the teacher acts there).
    both = observation([far_port, stbd])
    assert not teacher.stand_on(both)[0] and teacher(both)[1]


def test_without_traffic_clears_only_the_beams_that_return_from_a_ship(teacher):
    from smasv_mj.tasks.navigation import BEAM_HULL_EXTENT_M, PROXIMITY_SCALE_M

    ahead = at(0.3, 0.0, 180.0, 12.0)  # 556 m dead ahead: beam 0 returns from its hull
    obs = observation([ahead])
    lid = slice(3, 27)
    prox = slice(27, 51)
    lidar = np.ones(24)
    lidar[0] = (nm_to_m(0.3) - 40.0) / RADAR  # the ship's near side
    lidar[6] = 500.0 / RADAR  # a cylinder abeam to starboard, nothing to do with the ship
    obs[lid] = lidar
    gap = np.maximum(lidar * RADAR - BEAM_HULL_EXTENT_M, 0.0)
    obs[prox] = np.exp(-gap / PROXIMITY_SCALE_M)
    free = teacher.without_traffic(obs)[0]
    assert free[lid][0] == 1.0 and free[lid][6] == obs[lid][6]
    assert np.array_equal(free[lid][7:], obs[lid][7:])
    assert free[prox][0] < obs[prox][0] and free[prox][6] == obs[prox][6]
    assert not free[-30:].any()  # the traffic rows are gone
    # A beam that reads much shorter than the ship (something nearer on the same bearing)
    # is not the ship's: it stays.
    obs[lid.start] = 100.0 / RADAR
    assert teacher.without_traffic(obs)[0][lid][0] == obs[lid][0]


def test_sac_hold_term_pulls_the_actor_to_its_own_no_ship_action():

    torch.manual_seed(0)
    obs_dim = 4
    gen = torch.Generator().manual_seed(3)
    obs = torch.randn(128, obs_dim, generator=gen)
    obs[:, 1] *= 3.0  # the "ship" input: the reward makes the action follow it
    act = torch.rand(128, 1, generator=gen) * 2 - 1
    rew = (act[:, 0] * obs[:, 1]).clamp(-3, 3)

    class FakeTeacher:  # stands on where x0 > 0; with no ship, x1 reads 0
        def label(self, x):
            none = np.zeros(len(x), dtype=bool)
            return np.zeros((len(x), 1)), none, x[:, 0] > 0, none

        def without_traffic(self, x):
            out = np.array(x)
            out[:, 1] = 0.0
            return out

    gaps = {}
    for w in (0.0, 5.0):
        agent = _small_sac(obs_dim, FakeTeacher(), hold_weight=w, batch_size=128)
        for _ in range(300):
            agent.update(obs, act, rew, obs, torch.full((128,), 0.99))
        free = obs.clone()
        free[:, 1] = 0.0
        with torch.no_grad():
            gap = (agent.actor.deterministic(obs) - agent.actor.deterministic(free)).abs()[:, 0]
        m = obs[:, 0] > 0
        gaps[w] = (float(gap[m].mean()), float(gap[~m].mean()))
    # Where it stands on, the actor ignores the ship input; elsewhere it still follows it.
    assert gaps[0.0][0] > 0.2
    assert gaps[5.0][0] < 0.5 * gaps[0.0][0]
    assert gaps[5.0][0] < 0.5 * gaps[5.0][1], gaps


def test_sac_hold_weight_is_validated_and_needs_a_teacher():
    from smasv_mj.agents.common import ConfigError
    from smasv_mj.agents.sac import SAC, SACConfig

    with pytest.raises((ConfigError, ValueError), match="hold_weight"):
        SACConfig(hold_weight=-1.0).validate()
    agent = SAC(
        4, 1, SACConfig(hold_weight=1.0, batch_size=8, learning_starts=0, **SMALL), "cpu", 0
    )
    x = torch.zeros(8, 4)
    with pytest.raises(RuntimeError, match="hold_weight"):
        agent.update(x, torch.zeros(8, 1), torch.zeros(8), x, torch.full((8,), 0.99))


def test_sac_takes_both_terms_from_the_real_teacher_in_one_pass(teacher):
    # Stand-on, give-way and empty states in one replay batch, the real teacher's labels.
    far_port, stbd = at(3.0, -45.0, 90.0, 12.0), at(3.0, 45.0, 270.0, 12.0)
    rows = [observation(), observation([far_port]), observation([stbd])] * 4
    obs = torch.tensor(np.stack(rows), dtype=torch.float32)
    n = len(rows)
    agent = _small_sac(obs.shape[1], teacher, teacher_weight=1.0, hold_weight=1.0, batch_size=n)
    losses = agent.update(obs, torch.zeros(n, 1), torch.ones(n), obs, torch.full((n,), 0.99))
    assert float(losses["losses/bc"]) > 0.0


@pytest.mark.parametrize("on", [False, True])
def test_the_config_option_reaches_the_runners_teacher(on, tmp_path):
    """SACConfig.teacher_13d_17b builds the training run's teacher with the two readings
    (off, the default: the teacher the shipped policy was trained with)."""
    from smasv_mj.agents.runner import RunConfig, Trainer
    from smasv_mj.agents.sac import SACConfig

    assert SACConfig().teacher_13d_17b is False
    run = RunConfig(task="env_train_traffic", progress=False, device="cpu", torch_threads=1)
    sac = SACConfig(teacher_weight=1.0, teacher_13d_17b=on, **SMALL)
    trainer = Trainer(run, sac, tmp_path / "run", command="test")
    assert trainer.agent.teacher.rules_13d_17b is on


# ---- the lidar-aware alterations (obstacle_clearance_m) ----------------------------------


def _with_lidar(obs: np.ndarray, hits: dict[int, float] | None = None) -> np.ndarray:
    """``obs`` with open water on every beam (1.0) but ``hits``: beam -> range, m."""
    out = obs.copy()
    lidar = np.ones(24)
    for beam, r in (hits or {}).items():
        lidar[beam] = r / RADAR
    out[3:27] = lidar
    return out


@pytest.fixture(scope="module")
def teacher_obstacles():
    return ColregsTeacher(KEYS, SIZES, rules_13d_17b=True, obstacle_clearance_m=S1)


def test_obstacle_aware_teacher_gives_way_as_before_in_open_water(teacher_obstacles):
    plain = ColregsTeacher(KEYS, SIZES, rules_13d_17b=True)
    for target in (at(3.0, 45.0, 270.0, 12.0), at(3.0, 0.0, 180.0, 12.0)):
        obs = _with_lidar(observation([target]))
        a, acts = teacher_obstacles(obs)
        a0, acts0 = plain(obs)
        assert acts and acts0 and a[0] == a0[0] > 0.5


def test_obstacle_on_the_starboard_arc_silences_the_teacher(teacher_obstacles):
    """A cylinder 600 m off the starboard bow (beam 2, 30 deg): every starboard alteration sweeps
    through it, so the teacher falls silent (Rule 2(b)) and the obstacle-avoiding policy steers;
    the same cylinder to port (beam 22) changes nothing; one beyond the clearance neither."""
    plain = ColregsTeacher(KEYS, SIZES, rules_13d_17b=True)
    obs = observation([at(3.0, 45.0, 270.0, 12.0)])  # crossing from starboard: give way
    blocked = _with_lidar(obs, {2: 600.0})
    assert plain(blocked)[1]  # the lidar-blind teacher would turn into it
    assert not teacher_obstacles(blocked)[1]
    to_port = _with_lidar(obs, {22: 600.0})
    far = _with_lidar(obs, {2: 1.5 * S1})
    for o in (to_port, far):
        a, acts = teacher_obstacles(o)
        assert acts and a[0] == plain(o)[0][0] > 0.5


def test_obstacle_abeam_leaves_the_small_alterations_open(teacher_obstacles):
    """Blocked only abeam (beam 6, 90 deg), the small alterations' arcs (up to 60 deg, beam 5
    at most with the margin) stay open: the teacher alters as the lidar-blind one does, which
    takes the smallest clearing alteration."""
    plain = ColregsTeacher(KEYS, SIZES, rules_13d_17b=True)
    obs = _with_lidar(observation([at(3.0, 45.0, 270.0, 12.0)]), {6: 400.0})
    a, acts = teacher_obstacles(obs)
    assert acts and a[0] == plain(obs)[0][0] > 0.0


def test_the_ships_own_return_does_not_block(teacher_obstacles):
    """The give-way target itself on the lidar (beam 0, head-on at 0.3 nm) is not an obstacle."""
    plain = ColregsTeacher(KEYS, SIZES, rules_13d_17b=True)
    ahead = at(0.3, 0.0, 180.0, 12.0)
    obs = _with_lidar(observation([ahead]), {0: nm_to_m(0.3) - 40.0})
    a, acts = teacher_obstacles(obs)
    assert acts and a[0] == plain(obs)[0][0]


def test_obstacle_clearance_is_validated():
    with pytest.raises(ValueError, match="obstacle_clearance_m must be > 0"):
        ColregsTeacher(KEYS, SIZES, obstacle_clearance_m=0.0)
    keys = [k for k in KEYS if k not in ("lidar", "proximity")]
    sizes = [n for k, n in zip(KEYS, SIZES, strict=True) if k in keys]
    with pytest.raises(ValueError, match="needs the 'lidar' observation"):
        ColregsTeacher(keys, sizes, obstacle_clearance_m=S1)
    ColregsTeacher(keys, sizes)  # without the option the lidar is not needed


def test_the_obstacle_option_reaches_the_runners_teacher(tmp_path):
    from smasv_mj.agents.runner import RunConfig, Trainer
    from smasv_mj.agents.sac import SACConfig

    assert SACConfig().teacher_obstacle_m == 0.0
    from smasv_mj.agents.common import ConfigError

    with pytest.raises((ConfigError, ValueError), match="teacher_obstacle_m must be >= 0"):
        SACConfig(teacher_obstacle_m=-1.0).validate()
    run = RunConfig(task="env_train_traffic", progress=False, device="cpu", torch_threads=1)
    sac = SACConfig(teacher_weight=1.0, teacher_13d_17b=True, teacher_obstacle_m=S1, **SMALL)
    trainer = Trainer(run, sac, tmp_path / "run", command="test")
    assert trainer.agent.teacher.obstacle_clearance_m == S1
    off = Trainer(run, SACConfig(teacher_weight=1.0, **SMALL), tmp_path / "off", command="test")
    assert off.agent.teacher.obstacle_clearance_m is None


def test_the_rule_13b_hold_and_the_alteration_range_reach_the_runners_teacher(tmp_path):
    from smasv_mj.agents.common import ConfigError
    from smasv_mj.agents.runner import RunConfig, Trainer
    from smasv_mj.agents.sac import SACConfig

    assert SACConfig().teacher_overtaken_hold == "beam"
    assert SACConfig().teacher_max_alteration_deg == 90.0
    for bad, match in (
        ({"teacher_overtaken_hold": "quarter"}, "teacher_overtaken_hold must be one of"),
        ({"teacher_max_alteration_deg": 200.0}, "teacher_max_alteration_deg must be in"),
    ):
        with pytest.raises((ConfigError, ValueError), match=match):
            SACConfig(**bad).validate()
    run = RunConfig(task="env_train_traffic", progress=False, device="cpu", torch_threads=1)
    sac = SACConfig(
        teacher_weight=1.0,
        teacher_13d_17b=True,
        teacher_overtaken_hold="rule_13b",
        teacher_max_alteration_deg=150.0,
        **SMALL,
    )
    teacher = Trainer(run, sac, tmp_path / "run", command="test").agent.teacher
    assert teacher.overtaken_hold == "rule_13b"
    assert math.degrees(teacher.alterations.max()) == pytest.approx(150.0)
