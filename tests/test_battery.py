"""The COLREG battery, the sea-area legs and episodes as scenario files
(``smasv_mj.evaluation.battery``, ``.legs``, ``.scenario_files``)."""

from __future__ import annotations

import math
import sys

import numpy as np
import pytest

from smasv_mj.colregs import SAFE_DISTANCE_M, ShipState, encounter_geometry
from smasv_mj.evaluation import policy_source
from smasv_mj.evaluation.battery import (
    EPISODE_TYPES,
    GIVE_WAY_KINDS,
    KINDS,
    STAND_ON_KINDS,
    battery_episodes,
    report_markdown,
    run_battery,
)
from smasv_mj.evaluation.scenario_files import to_toml, without_targets, write_scenario
from smasv_mj.traffic import load_scenario
from smasv_mj.units import nm_to_m

if sys.version_info >= (3, 11):
    import tomllib
else:  # pragma: no cover - Python 3.10
    import tomli as tomllib


def test_battery_episodes_are_drawn_from_the_seed_and_load_as_scenarios(tmp_path):
    eps = battery_episodes(2, seed=5)
    assert [t for t, _ in eps] == [t for t in EPISODE_TYPES for _ in range(2)]
    again = battery_episodes(2, seed=5)
    assert [d for _, d in eps] == [d for _, d in again]  # the seed fixes the geometry
    other = battery_episodes(2, seed=6)
    assert [d["targets"] for _, d in eps] != [d["targets"] for _, d in other]
    # A subset of types draws the same episodes as the full battery.
    sub = battery_episodes(2, seed=5, types=("conflicting_duties",))
    assert [d for _, d in sub] == [d for t, d in eps if t == "conflicting_duties"]
    for episode_type, data in eps:
        sc = load_scenario(write_scenario(data, tmp_path, data["name"]))
        kinds = [t.label.value for t in sc.targets]
        if episode_type in KINDS:
            assert kinds == [episode_type]
        elif episode_type == "two_ships":
            assert len(set(kinds)) == 2
        elif episode_type == "three_ships":
            assert len(set(kinds)) == 3
        else:
            assert kinds[0] in GIVE_WAY_KINDS and kinds[1] in STAND_ON_KINDS
        own = sc.own.initial
        for t in sc.targets:
            # Closing with risk of collision: the straight-line miss is under the safe distance.
            g = t.initial
            dn, de = g.north - own.north, g.east - own.east
            vn = g.speed * math.cos(g.heading) - own.speed
            ve = g.speed * math.sin(g.heading)
            tcpa = -(dn * vn + de * ve) / (vn * vn + ve * ve)
            lo, hi = (9.0, 15.0) if episode_type in KINDS else (7.0, 17.0)
            assert lo * 60 - 1 <= tcpa <= hi * 60 + 1
            assert math.hypot(dn + vn * tcpa, de + ve * tcpa) < SAFE_DISTANCE_M
            # The classifier sees the kind the file says when the target comes into range.
            for s in np.arange(0.0, tcpa, 10.0):
                o, gg = own.advanced(s), g.advanced(s)
                if math.hypot(gg.north - o.north, gg.east - o.east) <= nm_to_m(3.5):
                    assert encounter_geometry(o, gg).value == t.label.value
                    break


def _dist(a: ShipState, b: ShipState) -> float:
    return math.hypot(a.north - b.north, a.east - b.east)


class _StarboardWhenClose:
    """Turns hard to starboard while another ship is within 2 nm (read from the physics),
    else steers like the autopilot: a policy whose first manoeuvre is to starboard."""

    name = "starboard-when-close"

    def __init__(self, env):
        from smasv_mj.evaluation import AutopilotPolicy

        self.auto = AutopilotPolicy(env)
        self.env = env

    def reset(self):
        self.auto.reset()

    def __call__(self, obs):
        ph = self.env.physics
        x, y = ph.position_xy("own")
        near = [
            math.hypot(*(np.asarray(ph.position_xy(n)) - (x, y)))
            for n in ph.ship_names()
            if n != "own"
        ]
        return np.array([1.0]) if min(near, default=np.inf) < nm_to_m(2.0) else self.auto(obs)


class _Source:
    label = "starboard-when-close"

    def make(self, env, ship):
        return _StarboardWhenClose(env)


def test_battery_reads_no_manoeuvre_for_the_autopilot_and_starboard_for_a_starboard_turner():
    types = ("head_on", "crossing_stand_on")
    auto = run_battery(policy_source("autopilot"), 1, seed=3, log=lambda *_: None, types=types)
    assert auto["twin_runs"] == 1  # one no-target run serves every battery episode
    assert [e["type"] for e in auto["episodes"]] == list(types)
    for ep in auto["episodes"]:
        assert ep["first_manoeuvre"]["side"] == "none"
        (t,) = ep["targets"]
        assert t["encounter_detected"] == t["kind"] == ep["type"]
        # Holding course, the CPA is the drawn miss distance (both ships keep their speed).
        miss = abs(float(ep["scenario"]["description"].split("miss ")[1].split(" m")[0]))
        assert t["cpa_m"] == pytest.approx(miss, abs=60.0)
    (so,) = auto["episodes"][1]["targets"]
    assert so["stand_on"]["held"]  # the autopilot never leaves its course
    assert not so["stand_on"]["with_give_way_duty"]  # one target: no duty pulls against it
    assert auto["overall"]["stand_on_only_encounters"] == 1
    assert auto["overall"]["stand_on_only_held_share"] == 1.0
    turner = run_battery(_Source(), 1, seed=3, log=lambda *_: None, types=types)
    head_on = turner["episodes"][0]
    assert head_on["first_manoeuvre"]["side"] == "starboard"
    # It turns when the target comes within 2 nm; 5 deg off the twin's heading soon after.
    assert nm_to_m(1.5) < head_on["targets"][0]["range_at_first_manoeuvre_m"] < nm_to_m(2.0)
    assert turner["by_type"]["head_on"]["first_starboard_share"] == 1.0
    md = report_markdown(turner)
    assert "| head_on | 1 | 1 |" in md and "## Per encounter kind" in md


def test_scenario_tables_round_trip_through_toml(tmp_path):
    data = {
        "name": "x",
        "description": 'a "quoted" text',
        "chart": "open_sea",
        "time_limit_min": 30.0,
        "bounds": {"north_min_nm": -3.0, "north_max_nm": 14.0, "east_min_nm": -8.0,
                   "east_max_nm": 8.0},
        "own": {"start": {"north_m": 0.0, "east_m": 0.0}, "goal": {"north_nm": 6.0, "east_m": 0.1}},
        "targets": [
            {"name": "ts01", "behaviour": "constant_course", "speed_kn": 12.0,
             "position": {"north_m": 4000.123456789, "east_m": 0.0}, "course_deg": 180.0},
        ],
    }  # fmt: skip
    assert tomllib.loads(to_toml(data)) == data
    free = without_targets(data)
    assert "targets" not in free and free["own"] == data["own"]
    sc = load_scenario(write_scenario(data, tmp_path, "round_trip"))
    assert sc.name == "round_trip" and sc.targets[0].initial.north == pytest.approx(4000.123456789)


def test_legs_on_chesapeake_start_and_end_on_free_water_at_the_asked_distance():
    from smasv_mj.chart import load
    from smasv_mj.evaluation.legs import inflated_grid, leg_scenario, sample_leg

    chart = load("chesapeake")
    free = ~inflated_grid(chart)
    lo, hi = nm_to_m(10.0), nm_to_m(30.0)
    rng = np.random.default_rng(0)
    legs = [sample_leg(chart, rng, (lo, hi)) for _ in range(5)]
    for leg in legs:
        for x, y in (leg.start_xy, leg.goal_xy):
            row, col = chart.cell_of(x, y)
            assert free[row, col]
        assert lo - chart.cell_m <= leg.straight_m <= hi + chart.cell_m
        assert leg.route_length_m >= leg.straight_m - 1.0
    assert len({leg.start_xy for leg in legs}) == 5
    again = sample_leg(chart, np.random.default_rng(0), (lo, hi))
    assert again == legs[0]
    sc = leg_scenario("chesapeake", legs[0], "leg")
    assert sc["own"]["start"]["east_m"] == legs[0].start_xy[0]


def test_a_leg_episode_sails_its_a_star_route_not_the_straight_line_to_its_goal(tmp_path):
    """A scenario file's own ship sails straight between the points it is given: a leg written
    with its goal alone sent the ship across the land its A* route goes round."""
    from smasv_mj.chart import load
    from smasv_mj.evaluation.legs import leg_scenario, sample_leg
    from smasv_mj.evaluation.scenario_files import write_scenario
    from smasv_mj.planning.route import line_of_sight
    from smasv_mj.tasks.config import TaskConfig
    from smasv_mj.tasks.worlds import scenario_world

    chart = load("chesapeake")
    blocked = np.asarray(chart.grid, dtype=bool)
    rng = np.random.default_rng(3)
    bends = 0
    for i in range(4):
        leg = sample_leg(chart, rng, (nm_to_m(10.0), nm_to_m(30.0)))
        path = write_scenario(leg_scenario("chesapeake", leg, f"leg{i}"), tmp_path, f"leg{i}")
        world = scenario_world(str(path), TaskConfig())
        w = np.asarray(world.own.waypoints, float)
        assert np.allclose(w[0], leg.start_xy) and np.allclose(w[-1], leg.goal_xy)
        assert np.allclose(w[1:], leg.waypoints_xy)
        assert world.route_length_m == pytest.approx(leg.route_length_m, rel=1e-9)
        for a, b in zip(w[:-1], w[1:], strict=True):
            assert line_of_sight(blocked, tuple(a), tuple(b), chart.origin_xy_m, chart.cell_m)
        bends += len(w) > 2
    assert bends >= 2  # the bay bends: most 10-30 nm legs need more than one straight leg


def test_evaluate_command_line_errors_and_failed_tasks_exit_non_zero(tmp_path, capsys):
    from smasv_mj.evaluate import main

    assert main(["--battery", "colregs", "--per-type", "0", "--policy", "autopilot"]) == 2
    err = capsys.readouterr().err
    assert err.strip().count("\n") == 0 and "--per-type must be >= 1" in err
    assert main(["--leg-nm", "30,10", "--policy", "autopilot", "--out", str(tmp_path / "a")]) == 2
    assert "--leg-nm" in capsys.readouterr().err
    # A negative seed stops before anything runs (it reached every task as a numpy error).
    for cmd in (["--battery", "colregs"], ["--quick", "--out", str(tmp_path / "s")]):
        assert main([*cmd, "--seed", "-3", "--policy", "autopilot"]) == 2
        assert "--seed must be >= 0" in capsys.readouterr().err
    assert not (tmp_path / "s").exists()
    failed = main(
        ["--policy", "autopilot", "--areas", "balearic", "--episodes", "1", "--max-steps", "3",
         "--colregs", "no_such_scenario", "--multi", "multi_ship_3", "--no-figures",
         "--out", str(tmp_path / "b")]
    )  # fmt: skip
    assert failed == 1
    assert "no_such_scenario" in capsys.readouterr().err
    assert "no_such_scenario" in (tmp_path / "b" / "report.md").read_text()


def test_twin_of_a_random_traffic_task_keeps_the_route_and_obstacles_without_ships():
    import smasv_mj
    from smasv_mj.evaluation import AutopilotPolicy, run_episode
    from smasv_mj.evaluation.counterfactual import twin_environment

    env = smasv_mj.load("env_train_traffic", seed=0, traffic=(2, 2))
    twin = twin_environment("env_train_traffic", seed=0, traffic=(2, 2))
    rec = run_episode(env, AutopilotPolicy(env), seed=11, max_steps=5)
    free = run_episode(twin, AutopilotPolicy(twin), seed=11, max_steps=5)
    assert len([e for e in rec.encounters if e.samples]) == 2 and list(free.ships) == ["own"]
    np.testing.assert_array_equal(rec.route_xy, free.route_xy)
    np.testing.assert_array_equal(rec.unknown_obstacles, free.unknown_obstacles)


@pytest.mark.parametrize("name", ["head_on_000", "overtaken_180", "crossing_give_way_090"])
def test_twin_of_a_scenario_ending_before_its_goal_keeps_its_time_limit(name, tmp_path):
    """The single-encounter scenarios end (30 min) before the own ship could reach its goal:
    valid for the file, whose time limit covers its target's CPA. Their no-target twin failed
    to load ("time limit too short"), so `evaluate --colregs head_on_000` could not read any
    of them against a counterfactual run. The twin names its original and keeps the limit."""
    import smasv_mj
    from smasv_mj.evaluation.counterfactual import twin_environment
    from smasv_mj.traffic import ScenarioError, load_scenario

    env = smasv_mj.load(name, seed=0)
    twin = twin_environment(name, seed=0, folder=tmp_path)
    assert twin.task.world.scenario.time_limit_s == env.task.world.scenario.time_limit_s
    assert not twin.task.world.scenario.targets
    (written,) = tmp_path.glob("*.toml")
    assert f'counterfactual_of = "{name}"' in written.read_text()
    # Without the key, the same file is refused as before: the check still guards user files.
    plain = tmp_path / "plain.toml"
    plain.write_text(written.read_text().replace(f'counterfactual_of = "{name}"', ""))
    with pytest.raises(ScenarioError, match="too short"):
        load_scenario(plain)
    # And the key cannot switch the check off for a file with targets.
    from smasv_mj.traffic.scenario import scenario_path

    original = scenario_path(name).read_text()
    marked = tmp_path / "marked.toml"
    marked.write_text(f'counterfactual_of = "{name}"\n' + original)
    with pytest.raises(ScenarioError, match="counterfactual_of.*has targets"):
        load_scenario(marked)


def test_a_target_colliding_with_another_target_is_told_from_one_hitting_the_own_ship():
    from smasv_mj.evaluation.battery import _traffic_contact

    class Rec:
        def __init__(self, outcomes, ends):
            self.outcomes = outcomes
            n = 10
            self.ships = {k: np.zeros((n, 4)) for k in outcomes}
            self.sailing = {k: np.arange(n) < ends.get(k, n) for k in outcomes}

    both = Rec({"own": "collision", "ts01": "collision", "ts02": "sailing"}, {"own": 6, "ts01": 6})
    assert not _traffic_contact(both)  # the own ship and ts01 hit each other
    pair = Rec({"own": "sailing", "ts01": "collision", "ts02": "collision"}, {"ts01": 4, "ts02": 4})
    assert _traffic_contact(pair)
    later = Rec({"own": "collision", "ts01": "collision", "ts02": "collision"},
                {"own": 8, "ts01": 3, "ts02": 3})  # fmt: skip
    assert _traffic_contact(later)


def test_the_teacher_policies_run_the_battery_and_give_way_to_starboard():
    """``--policy teacher`` / ``teacher-13d-17b``: the COLREGs teacher where it acts, the static
    policy elsewhere (the reference the READMEs quote), as a command-line policy."""
    from smasv_mj.evaluation import policy_source
    from smasv_mj.evaluation.battery import run_battery

    for spec in ("teacher", "teacher-13d-17b"):
        source = policy_source(spec)
        assert source.label.startswith(spec) and "pretrained-static" in source.label
        res = run_battery(source, 1, 0, log=lambda *a: None, types=("head_on", "overtaken"))
        head_on, overtaken = res["episodes"]
        assert head_on["first_manoeuvre"]["side"] == "starboard"
        assert not head_on["collision"] and not overtaken["collision"]
        assert head_on["targets"][0]["cpa_m"] >= 926.0


def test_the_first_manoeuvre_after_risk_is_read_per_encounter():
    """A turn made before risk with a ship appeared is not that ship's manoeuvre: the reading
    takes the deviation at risk onset out and reads the next change beyond the threshold."""
    import types

    from smasv_mj.evaluation.counterfactual import manoeuvre_after

    t = np.arange(0.0, 200.0, 2.0)
    psi0 = np.zeros_like(t)
    psi = np.where(t >= 20.0, -0.5, 0.0)  # 29 deg to port at 20 s (for some other ship)
    psi = np.where(t >= 120.0, -0.5 + 0.3, psi)  # then 17 deg to starboard at 120 s

    def rec(heading):
        ships = {"own": np.stack([t, t, heading, np.ones_like(t)], axis=1)}
        return types.SimpleNamespace(t_s=t, ships=ships)

    with_t, free = rec(psi), rec(psi0)
    early = manoeuvre_after(with_t, free, 0.0)
    assert early == {"t_s": 20.0, "side": "port"}  # the episode's first manoeuvre
    late = manoeuvre_after(with_t, free, 60.0)  # risk with the second ship from 60 s
    assert late == {"t_s": 120.0, "side": "starboard"}
    assert manoeuvre_after(with_t, free, 150.0) == {"t_s": None, "side": "none"}
    assert manoeuvre_after(with_t, free, 500.0) == {"t_s": None, "side": "none"}
