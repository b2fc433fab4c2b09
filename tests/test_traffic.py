"""Target-ship behaviours on a Nomoto stand-in and on the real hull (smasv_mj.hydro)."""

from __future__ import annotations

import math

import numpy as np
import pytest

from smasv_mj import hydro
from smasv_mj.colregs import (
    SAFE_DISTANCE_M,
    Encounter,
    ShipState,
    distance,
    encounter_geometry,
    relative_bearing,
    score_encounter,
)
from smasv_mj.traffic import (
    ConstantCourse,
    HeadingAutopilot,
    LineOfSight,
    NonCompliant,
    PolicyDriven,
    RuleFollowing,
    WaypointRoute,
    pd_gains,
)
from smasv_mj.traffic.placement import place_collision_bearing
from smasv_mj.units import deg_to_rad, kn_to_ms, nm_to_m, wrap_to_pi

U = kn_to_ms(12.0)
MAX_RUDDER = deg_to_rad(35.0)
RUDDER_RATE = deg_to_rad(2.3)


class NomotoShip:
    """Test stand-in only: first-order Nomoto yaw (K = 0.1 1/s, T = 30 s), constant speed,
    rate-limited rudder (2.3 deg/s, 35 deg). Not the project's hull model."""

    K, T = 0.1, 30.0

    def __init__(self, s: ShipState):
        self.n, self.e, self.psi, self.u = s.north, s.east, s.heading, s.speed
        self.r = 0.0
        self.delta = 0.0

    def state(self) -> ShipState:
        return ShipState(self.n, self.e, self.psi, self.u)

    def step(self, cmd: float, dt: float, sub: int = 5) -> None:
        h = dt / sub
        cmd = max(-MAX_RUDDER, min(MAX_RUDDER, cmd))
        for _ in range(sub):
            self.delta += max(-RUDDER_RATE * h, min(RUDDER_RATE * h, cmd - self.delta))
            self.r += h * (self.K * self.delta - self.r) / self.T
            self.psi += h * self.r
            self.n += h * self.u * math.cos(self.psi)
            self.e += h * self.u * math.sin(self.psi)


class HullShip:
    """The project's 3-DOF Fossen hull (smasv_mj.hydro) with its steering gear, RK2."""

    def __init__(self, s: ShipState):
        self.p = hydro.paper_hull()
        self.hull = hydro.ScalarHull(self.p)
        self.gear = hydro.SteeringGear(self.p)
        self.x = [s.north, s.east, s.heading, s.speed, 0.0, 0.0]
        self.delta = 0.0

    def state(self) -> ShipState:
        n, e, psi, u, v, _ = self.x
        return ShipState(n, e, psi, math.hypot(u, v))

    def _f(self, x, delta):
        n, e, psi, u, v, r = x
        c, s = math.cos(psi), math.sin(psi)
        ud, vd, rd = self.hull.nu_dot(u, v, r, delta)
        return [u * c - v * s, u * s + v * c, r, ud, vd, rd]

    def step(self, cmd: float, dt: float, sub: int = 5) -> None:
        h = dt / sub
        for _ in range(sub):
            self.delta = self.gear.step(self.delta, cmd, h)
            k1 = self._f(self.x, self.delta)
            mid = [a + 0.5 * h * b for a, b in zip(self.x, k1, strict=True)]
            k2 = self._f(mid, self.delta)
            self.x = [a + h * b for a, b in zip(self.x, k2, strict=True)]


def simulate(ships, behaviours, t_end, dt=1.0):
    """Step every ship with its behaviour; returns times and per-ship state lists."""
    ts, tracks = [], [[] for _ in ships]
    for t in np.arange(0.0, t_end, dt):
        states = [s.state() for s in ships]
        ts.append(t)
        cmds = []
        for i, b in enumerate(behaviours):
            tracks[i].append(states[i])
            others = [s for j, s in enumerate(states) if j != i]
            cmds.append(b.rudder_command(float(t), states[i], others) if b else 0.0)
        for s, c in zip(ships, cmds, strict=True):
            s.step(c, dt)
    return np.array(ts), tracks


def heading_change(track, start=0):
    return np.array([wrap_to_pi(s.heading - track[start].heading) for s in track])


def test_pd_gains_place_the_nomoto_poles():
    kp, kd = pd_gains(0.05, 0.9, K=0.1, T=30.0)
    assert kp == pytest.approx(0.75) and kd == pytest.approx(17.0)


@pytest.mark.parametrize("model", [NomotoShip, HullShip])
def test_autopilot_course_change_settles_without_large_overshoot(model):
    ship = model(ShipState(0.0, 0.0, 0.0, U))
    t, (track,) = simulate([ship], [ConstantCourse(deg_to_rad(40.0))], 600.0)
    err = np.degrees([wrap_to_pi(deg_to_rad(40.0) - s.heading) for s in track])
    assert err.min() > -6.0  # overshoot below 6 deg
    assert np.all(np.abs(err[t >= 400.0]) < 1.0)  # settled within 1 deg by 400 s


@pytest.mark.parametrize("model", [NomotoShip, HullShip])
def test_route_follows_two_legs(model):
    wps = [(0.0, 0.0), (3000.0, 0.0), (3000.0, 3000.0)]
    ship = model(ShipState(0.0, -200.0, 0.0, U))  # starts 200 m off the first leg
    t, (track,) = simulate([ship], [WaypointRoute(wps)], 1400.0)
    end = track[-1]
    assert abs(end.north - 3000.0) < 60.0  # on the second leg (cross-track)
    assert end.east > 1500.0 and abs(wrap_to_pi(end.heading - math.pi / 2)) < deg_to_rad(3.0)


def test_line_of_sight_points_back_to_the_path():
    los = LineOfSight([(0.0, 0.0), (1000.0, 0.0)], lookahead_m=400.0)
    assert los.desired_heading(100.0, 400.0) == pytest.approx(-math.pi / 4)  # starboard of path
    assert los.desired_heading(100.0, -400.0) == pytest.approx(math.pi / 4)
    with pytest.raises(ValueError):
        LineOfSight([(0.0, 0.0)])


def _crossing_pair():
    """Ship A (north-bound) has ship B on its starboard bow, collision course, CPA in 900 s."""
    a = ShipState(0.0, 0.0, 0.0, U)
    b = place_collision_bearing(a, deg_to_rad(45.0), 900.0, U)
    assert encounter_geometry(a, b) is Encounter.CROSSING_GIVE_WAY
    assert encounter_geometry(b, a) is Encounter.CROSSING_STAND_ON
    return a, b


@pytest.mark.parametrize("model", [NomotoShip, HullShip])
def test_rule_following_give_way_turns_to_starboard_and_clears(model):
    a, b = _crossing_pair()
    ships = [model(a), model(b)]
    behaviours = [RuleFollowing(ConstantCourse(a.heading)), ConstantCourse(b.heading)]
    t, (ta, tb) = simulate(ships, behaviours, 1500.0)
    dchi = heading_change(ta)
    assert dchi.max() >= deg_to_rad(30.0) - deg_to_rad(2.0)  # apparent starboard alteration
    assert dchi.min() > -deg_to_rad(2.0)  # never to port
    sep = min(distance(x, y) for x, y in zip(ta, tb, strict=True))
    assert sep >= 0.9 * SAFE_DISTANCE_M
    # A passes astern of B, and resumes its course once past and clear.
    assert abs(dchi[-1]) < deg_to_rad(3.0)
    score = score_encounter(t, ta, tb)
    assert score.encounter is Encounter.CROSSING_GIVE_WAY
    assert score.penalties["crossed_ahead"] == 0.0 and score.score > 0.8


def test_non_compliant_holds_course_where_it_should_give_way():
    a, b = _crossing_pair()
    ships = [NomotoShip(a), NomotoShip(b)]
    behaviours = [NonCompliant(ConstantCourse(a.heading)), ConstantCourse(b.heading)]
    t, (ta, tb) = simulate(ships, behaviours, 1200.0)
    assert np.abs(heading_change(ta)).max() < deg_to_rad(0.5)
    assert min(distance(x, y) for x, y in zip(ta, tb, strict=True)) < 0.2 * SAFE_DISTANCE_M


def test_stand_on_keeps_course_until_action_is_needed_then_turns_starboard():
    a, b = _crossing_pair()
    # B stands on (A on its port side); A does not give way.
    ships = [NomotoShip(a), NomotoShip(b)]
    behaviours = [NonCompliant(ConstantCourse(a.heading)), RuleFollowing(ConstantCourse(b.heading))]
    t, (ta, tb) = simulate(ships, behaviours, 1500.0)
    dchi = heading_change(tb)
    rng = np.array([distance(x, y) for x, y in zip(ta, tb, strict=True)])
    first_turn = int(np.argmax(np.abs(dchi) > deg_to_rad(1.0)))
    assert first_turn > 0
    # Held course until close quarters (1 nm, or 240 s to CPA: 2 km at this closing speed).
    assert nm_to_m(3.0) > rng[first_turn - 1] and rng[first_turn] < nm_to_m(1.2)
    assert np.abs(dchi[:first_turn]).max() < deg_to_rad(1.0)
    assert dchi.max() > deg_to_rad(25.0) and dchi.min() > -deg_to_rad(2.0)  # starboard
    assert rng.min() > 0.9 * SAFE_DISTANCE_M  # the late action still kept clear


@pytest.mark.parametrize("model", [NomotoShip, HullShip])
def test_head_on_both_rule_following_pass_port_to_port(model):
    a = ShipState(0.0, 0.0, 0.0, U)
    b = ShipState(nm_to_m(4.0), 30.0, math.pi, U)
    ships = [model(a), model(b)]
    behaviours = [
        RuleFollowing(ConstantCourse(a.heading)),
        RuleFollowing(ConstantCourse(b.heading)),
    ]
    t, (ta, tb) = simulate(ships, behaviours, 1200.0)
    rng = np.array([distance(x, y) for x, y in zip(ta, tb, strict=True)])
    k = int(np.argmin(rng))
    assert rng[k] >= 0.9 * SAFE_DISTANCE_M
    assert math.sin(relative_bearing(ta[k], tb[k])) < 0.0  # B on A's port side at CPA
    assert heading_change(ta).max() > deg_to_rad(28.0) and heading_change(tb).max() > deg_to_rad(
        28.0
    )


def test_policy_driven_scales_clips_and_rejects_nan():
    seen = []

    def obs_fn(t, me, others):
        seen.append((t, len(others)))
        return np.array([me.heading, len(others)], dtype=np.float32)

    b = PolicyDriven(lambda o: np.array([0.5]), obs_fn)
    me = ShipState(0.0, 0.0, 0.0, U)
    assert b.rudder_command(1.0, me, [me]) == pytest.approx(0.5 * deg_to_rad(20.0))
    assert seen == [(1.0, 1)]
    assert PolicyDriven(lambda o: 3.0, obs_fn).rudder_command(0.0, me, []) == deg_to_rad(20.0)
    with pytest.raises(ValueError, match="non-finite"):
        PolicyDriven(lambda o: float("nan"), obs_fn).rudder_command(0.0, me, [])
    with pytest.raises(ValueError, match="one action"):
        PolicyDriven(lambda o: np.zeros(2), obs_fn).rudder_command(0.0, me, [])


def test_autopilot_rate_estimate_resets():
    ap = HeadingAutopilot()
    ap.command(0.0, 0.0, 0.0)
    ap.command(1.0, 0.1, 0.1)  # turning at 0.1 rad/s: derivative term opposes
    assert ap.command(2.0, 0.2, 0.2) < 0.0
    ap.reset()
    assert ap.command(3.0, 0.2, 0.2) == 0.0


@pytest.mark.parametrize("name", ["env3_colregs", "env4_colregs", "env7_colregs"])
def test_paper_scenarios_run_with_their_behaviours(name):
    """All ships of a paper scenario under their behaviours; own ship holds course (no agent).

    The head-on TS01 (rule-following) gives way to starboard; ENV4's non-compliant TS03 never
    alters course; stand-on targets keep course until close quarters."""
    from smasv_mj.traffic import load_scenario, make_behaviour

    sc = load_scenario(name, chart_defaults=lambda c: ((0.0, 0.0), (2.0e5, 1.0e5)))
    ships = [NomotoShip(sc.own.initial)] + [NomotoShip(t.initial) for t in sc.targets]
    behaviours = [ConstantCourse(sc.own.initial.heading)] + [make_behaviour(t) for t in sc.targets]
    t, tracks = simulate(ships, behaviours, sc.time_limit_s, dt=2.0)
    own = tracks[0]
    by_name = {tg.name: tr for tg, tr in zip(sc.targets, tracks[1:], strict=True)}
    ts01 = heading_change(by_name["ts01"])
    assert ts01.max() > deg_to_rad(28.0) and ts01.min() > -deg_to_rad(2.0)
    rng01 = np.array([distance(a, b) for a, b in zip(own, by_name["ts01"], strict=True)])
    assert rng01.min() > 0.9 * SAFE_DISTANCE_M  # its alteration alone clears own ship
    if name == "env4_colregs":
        assert np.abs(heading_change(by_name["ts03"])).max() < deg_to_rad(0.5)
    for tg in sc.targets:
        tr = by_name[tg.name]
        rng = np.array([distance(a, b) for a, b in zip(own, tr, strict=True)])
        dchi = np.abs(heading_change(tr))
        if tg.behaviour == "rule_following" and encounter_geometry(tg.initial, sc.own.initial) in (
            Encounter.CROSSING_STAND_ON,
            Encounter.OVERTAKEN,
        ):
            turned = np.flatnonzero(dchi > deg_to_rad(1.0))
            assert turned.size, f"{tg.name} never acted although own ship did not give way"
            assert rng[turned[0]] < nm_to_m(1.2), f"{tg.name} left its course too early"
