"""``python -m smasv_mj.evaluate`` and the pieces it is made of: the autopilot baseline, the
episode record, the encounter analysis."""

from __future__ import annotations

import json
import subprocess
import sys

import numpy as np
import pytest

import smasv_mj
from smasv_mj.evaluate import COLREG_SCENARIOS, MULTI_SHIP_SCENARIOS, sea_areas
from smasv_mj.evaluation import AutopilotPolicy, RandomPolicy, policy_source, run_episode
from smasv_mj.evaluation.counterfactual import first_manoeuvre, stand_on_hold
from smasv_mj.evaluation.encounters import encounter_with


def test_evaluate_quick_writes_every_section_of_the_report_json_and_figures(tmp_path):
    out = tmp_path / "eval"
    res = subprocess.run(
        [sys.executable, "-m", "smasv_mj.evaluate", "--policy", "autopilot", "--quick",
         "--max-steps", "30", "--out", str(out)],
        capture_output=True, text=True, timeout=300,
    )  # fmt: skip
    assert res.returncode == 0, res.stderr[-3000:]
    report = (out / "report.md").read_text()
    for heading in (
        "## 1. Generalisation: sea areas with unknown obstacles",
        "## 2. COLREG verification scenarios (paper Table 4)",
        "## 3. Multi-ship encounters (every ship runs the policy)",
    ):
        assert heading in report
    data = json.loads((out / "results.json").read_text())
    assert list(data["areas"]) == sea_areas() and len(sea_areas()) == 9
    assert "chesapeake" in data["areas"]
    for area, r in data["areas"].items():
        assert f"| {area} | 1 |" in report
        if not r["error"]:
            (ep,) = r["episodes"]
            assert ep["steps"] == 30 and ep["ended_by"] == "max_steps"
            assert (out / "figures" / f"area_{area}.png").stat().st_size > 10_000
    for name in COLREG_SCENARIOS:
        assert f"| {name} |" in report and name in data["colregs"]
        r = data["colregs"][name]
        assert not r["error"], r["error"]
        assert r["targets"] and all("compliance" in t for t in r["targets"])
        # The autopilot ignores other ships: its heading never parts from the no-target run.
        assert r["first_manoeuvre"]["side"] == "none"
    for name in MULTI_SHIP_SCENARIOS:
        assert f"| {name} |" in report and name in data["multi_ship"]
        r = data["multi_ship"][name]
        if not r["error"]:
            assert set(r["policy_ships"]) == set(r["outcomes"])  # every ship on the policy


def test_autopilot_sails_the_a_star_route_to_the_goal_on_open_water():
    env = smasv_mj.load("env_train", seed=1, unknown_obstacles=(0, 0))
    rec = run_episode(env, AutopilotPolicy(env), seed=1)
    s = rec.summary()
    assert s["outcome"] == "arrived" and s["ended_by"] == "terminal"
    # LOS cuts corners inside the circle of acceptance: a little shorter, never much longer.
    assert 0.93 < s["sailed_over_route"] < 1.02
    assert np.abs(rec.rudder_rad).max() <= np.radians(20.0) + 1e-9


def test_record_distances_match_the_geometry_of_the_recorded_track():
    env = smasv_mj.load("env_train_fixed", seed=3)
    rec = run_episode(env, AutopilotPolicy(env), max_steps=50)
    xy = rec.xy("own")
    c = rec.cylinders
    k = len(xy) // 2
    expect = min(np.hypot(*(xy[k] - c[i, :2])) - c[i, 2] for i in range(len(c)))
    assert rec.d_cylinder_m[k] == pytest.approx(expect)
    assert rec.steps == 50 and len(rec.t_s) == 51
    assert rec.ended_by == "max_steps"
    # The task's reward is the sum of its terms, and the record keeps both.
    total = sum(rec.terms[t] for t in rec.terms)
    np.testing.assert_allclose(rec.reward[1:], total[1:], rtol=1e-9, atol=1e-9)


def test_random_policy_is_reproducible_per_seed_and_in_range():
    a, b = RandomPolicy(4), RandomPolicy(4)
    xa = np.array([a() for _ in range(50)])
    xb = np.array([b() for _ in range(50)])
    np.testing.assert_array_equal(xa, xb)
    assert np.all(np.abs(xa) <= 1.0) and xa.std() > 0.3
    assert policy_source("random", seed=2).make(None, "ts01")() != pytest.approx(
        policy_source("random", seed=2).make(None, "own")()
    )


def test_missing_policy_file_is_a_clear_error():
    with pytest.raises(FileNotFoundError, match="no such policy file"):
        policy_source("/nonexistent/policy.pt")


class _Rec:
    """The parts of an EpisodeRecord that the encounter and counterfactual readings use."""

    def __init__(self, t, own, tgt=None):
        self.t_s = t
        self.ships = {"own": own} if tgt is None else {"own": own, "ts01": tgt}
        self.target_labels = {}

    def sailing_or_last(self, name):
        return np.ones(len(self.t_s), bool)


def _sail(t, psi, v=6.0):
    """(n, 4) north, east, heading, speed of a ship sailing headings ``psi`` from (0, 0)."""
    dt = t[1] - t[0]
    s = np.zeros((len(t), 4))
    s[:, 2], s[:, 3] = psi, v
    for k in range(1, len(t)):
        s[k, 0] = s[k - 1, 0] + v * np.cos(psi[k - 1]) * dt
        s[k, 1] = s[k - 1, 1] + v * np.sin(psi[k - 1]) * dt
    return s


def _head_on(turn_deg: float):
    # Own ship north at 6 m/s; the target 6 nm ahead heading south. After 10 min own ship
    # turns ``turn_deg`` (starboard positive; ramped over 2 min) and passes. The no-target twin
    # holds course throughout.
    t = np.arange(0.0, 1800.0, 10.0)
    psi = np.clip((t - 600.0) / 120.0, 0.0, 1.0) * np.radians(turn_deg)
    own = _sail(t, psi)
    tgt = np.zeros((len(t), 4))
    tgt[:, 0] = 6 * 1852.0 - 6.0 * t
    tgt[:, 2], tgt[:, 3] = np.pi, 6.0
    return _Rec(t, own, tgt), _Rec(t, _sail(t, np.zeros_like(t)))


def test_encounter_reading_sees_the_head_on_its_cpa_and_the_starboard_turn():
    rec, free = _head_on(40.0)
    e = encounter_with(rec, "ts01")
    assert e.detected == "head_on" and e.encounter == "head_on" and e.role == "give_way"
    rng = np.hypot(*(rec.ships["ts01"][:, :2] - rec.ships["own"][:, :2]).T)
    assert e.cpa_m == pytest.approx(rng.min()) and e.cpa_m > 1000.0
    assert 0.0 <= e.compliance <= 1.0
    fm = first_manoeuvre(rec, free)
    # 5 deg of the 40 deg ramp (3 deg/10 s) is passed at 610 s; the target is then 6 nm less
    # the closing of 610 s at 12 m/s away.
    assert fm.side == "starboard" and fm.t_s == pytest.approx(620.0, abs=10.0)
    assert fm.range_m["ts01"] == pytest.approx(6 * 1852.0 - 12.0 * fm.t_s, rel=0.02)
    assert np.degrees(fm.max_starboard_rad) == pytest.approx(40.0, abs=0.5)
    port = first_manoeuvre(*_head_on(-20.0))
    assert port.side == "port" and np.degrees(port.max_port_rad) == pytest.approx(20.0, abs=0.5)
    # A swing the twin makes too (the policy's own wandering) is no manoeuvre.
    assert first_manoeuvre(rec, rec).side == "none"
    small = first_manoeuvre(*_head_on(4.0))
    assert small.side == "none" and small.t_s is None


def test_stand_on_hold_measures_the_deviation_before_action_is_permitted():
    # A target crossing from port, on a collision course at 6 m/s; own ship turns 40 deg to
    # starboard from 10 min (too early: action is permitted only inside 1 nm or TCPA 4 min).
    t = np.arange(0.0, 1800.0, 10.0)
    hit = 6.0 * 1200.0  # own ship would be here at 20 min
    tgt = np.zeros((len(t), 4))
    tgt[:, 0], tgt[:, 1] = hit, -6.0 * 1200.0 + 6.0 * t
    tgt[:, 2], tgt[:, 3] = np.pi / 2, 6.0
    free = _Rec(t, _sail(t, np.zeros_like(t)))
    early = _Rec(t, _sail(t, np.clip((t - 600.0) / 120.0, 0, 1) * np.radians(40.0)), tgt)
    late = _Rec(t, _sail(t, np.clip((t - 1100.0) / 60.0, 0, 1) * np.radians(40.0)), tgt)
    assert encounter_with(early, "ts01").encounter == "crossing_stand_on"
    so = stand_on_hold(early, free, "ts01")
    assert not so.held and np.degrees(so.max_deviation_rad) > 30.0
    so_late = stand_on_hold(late, free, "ts01")
    assert so_late.held and so_late.t_critical_s < 1100.0
    assert np.degrees(so_late.max_deviation_rad) < 1.0


def test_held_since_risk_leaves_out_an_alteration_made_before_the_stand_on_situation_began():
    """Own ship turns 40 deg to starboard in its first 2 min (for nothing the reading sees)
    and then keeps its course; a ship crossing from port meets its new track at 25 min. Risk
    appears minutes after the turn: the strict reading (against the twin from the start) says
    not held, the reading since risk says held. A turn after risk fails both."""
    from smasv_mj.evaluation.encounters import encounter_with

    t = np.arange(0.0, 2400.0, 10.0)

    def crossing_onto(own):
        k = int(np.searchsorted(t, 1500.0))
        chi = own[k, 2] + np.pi / 2
        tgt = np.zeros((len(t), 4))
        tgt[:, 0] = own[k, 0] + 6.0 * (t - 1500.0) * np.cos(chi)
        tgt[:, 1] = own[k, 1] + 6.0 * (t - 1500.0) * np.sin(chi)
        tgt[:, 2], tgt[:, 3] = chi, 6.0
        return tgt

    free = _Rec(t, _sail(t, np.zeros_like(t)))
    own = _sail(t, np.clip(t / 120.0, 0.0, 1.0) * np.radians(40.0))
    rec = _Rec(t, own, crossing_onto(own))
    assert encounter_with(rec, "ts01").encounter == "crossing_stand_on"
    so = stand_on_hold(rec, free, "ts01")
    assert so.t_risk_s > 300.0  # well after the turn
    assert not so.held and np.degrees(so.max_deviation_rad) > 39.0
    assert so.held_since_risk and np.degrees(so.max_deviation_since_risk_rad) < 0.5
    assert so.as_dict()["held_since_risk"] is True
    # The same turn made after risk appeared (from 15 min): not held on either reading.
    psi = np.clip((t - 900.0) / 120.0, 0.0, 1.0) * np.radians(40.0)
    late_own = _sail(t, psi)
    late = stand_on_hold(_Rec(t, late_own, crossing_onto(_sail(t, np.zeros_like(t)))), free, "ts01")
    assert late.t_risk_s is not None and late.t_risk_s < 900.0
    assert not late.held and not late.held_since_risk


def test_a_stand_on_encounter_during_a_give_way_duty_is_marked_conflicting():
    from smasv_mj.evaluation.counterfactual import give_way_duty_during

    so = {"target": "ts01", "role": "stand_on", "t_cpa_s": 900.0,
          "stand_on": {"t_risk_s": 100.0, "t_critical_s": 600.0}}  # fmt: skip
    during = {"target": "ts02", "role": "give_way", "detected_at_s": 300.0, "t_cpa_s": 700.0}
    before = {"target": "ts03", "role": "give_way", "detected_at_s": 0.0, "t_cpa_s": 80.0}
    after = {"target": "ts04", "role": "give_way", "detected_at_s": 650.0, "t_cpa_s": 1000.0}
    other_stand_on = {"target": "ts05", "role": "stand_on", "detected_at_s": 0.0, "t_cpa_s": 700.0}
    assert give_way_duty_during(so, [so, during])
    assert not give_way_duty_during(so, [so, before, after, other_stand_on])
    # No critical moment before the CPA: the window runs to the CPA.
    so_open = {**so, "stand_on": {"t_risk_s": 100.0, "t_critical_s": None}}
    assert give_way_duty_during(so_open, [so_open, after])
    # Never at risk: nothing to hold, no conflict.
    so_none = {**so, "stand_on": {"t_risk_s": None, "t_critical_s": None}}
    assert not give_way_duty_during(so_none, [so_none, during])


def test_a_ship_given_way_to_before_risk_showed_still_makes_the_stand_on_beside_it_conflicting():
    """The own ship turns 60 deg to starboard at once for a ship 8 nm ahead on a reciprocal
    course: in the episode risk with it never appears; in the situation before it acted (the
    twin's straight track) it is a head-on give-way encounter. A ship crossing from port later
    is stood on for while that duty lasts: conflicting."""
    from smasv_mj.evaluation.counterfactual import read_against_twin
    from smasv_mj.evaluation.encounters import target_encounters

    t = np.arange(0.0, 2400.0, 10.0)
    own = _sail(t, np.clip(t / 120.0, 0.0, 1.0) * np.radians(60.0))
    ahead = np.zeros((len(t), 4))
    ahead[:, 0], ahead[:, 2], ahead[:, 3] = 8 * 1852.0 - 6.0 * t, np.pi, 6.0
    # Crossing from port onto the own ship's new track, meeting it at 25 min.
    k = int(np.searchsorted(t, 1500.0))
    chi = own[k, 2] + np.pi / 2  # from the own port beam towards starboard
    port = np.zeros((len(t), 4))
    port[:, 0] = own[k, 0] + 6.0 * (t - 1500.0) * np.cos(chi)
    port[:, 1] = own[k, 1] + 6.0 * (t - 1500.0) * np.sin(chi)
    port[:, 2], port[:, 3] = chi, 6.0

    class Rec(_Rec):
        def __init__(self, t, ships):
            super().__init__(t, ships["own"])
            self.ships = ships
            self.encounters = target_encounters(self)

    rec = Rec(t, {"own": own, "ts01": port, "ts02": ahead})
    free = _Rec(t, _sail(t, np.zeros_like(t)))
    _, rows = read_against_twin(rec, free)
    by = {a["target"]: a for a in rows}
    assert by["ts02"]["role"] == "none"  # the episode never saw risk with it
    assert by["ts02"]["twin"]["role"] == "give_way"  # the situation before the turn did
    assert by["ts01"]["role"] == "stand_on"
    assert by["ts01"]["stand_on"]["with_give_way_duty"]
    # The episode's reading alone would not have counted it.
    from smasv_mj.evaluation.counterfactual import give_way_duty_during

    untwinned = [{k: v for k, v in a.items() if k != "twin"} for a in rows]
    assert not give_way_duty_during(untwinned[[a["target"] for a in rows].index("ts01")], untwinned)


def test_one_rollout_gives_the_same_episode_through_dm_control_and_gymnasium():
    from smasv_mj.tasks.gym import make

    dm = smasv_mj.load("env_train", seed=123)
    gym_env = make("env_train", seed=123)
    a = run_episode(dm, AutopilotPolicy(dm), seed=7, max_steps=40)
    b = run_episode(gym_env, AutopilotPolicy(gym_env.dm_env), seed=7, max_steps=40)
    np.testing.assert_array_equal(a.ships["own"], b.ships["own"])
    np.testing.assert_array_equal(a.unknown_obstacles, b.unknown_obstacles)
    np.testing.assert_allclose(a.reward, b.reward)
    assert a.safe_distance_m == pytest.approx(926.0) and len(a.cylinders) >= 9
    # Another seed is another episode (a new random route).
    c = run_episode(dm, AutopilotPolicy(dm), seed=8, max_steps=40)
    assert not np.allclose(c.route_xy[0], a.route_xy[0])


def test_one_rollout_runs_a_plain_gymnasium_environment():
    import gymnasium

    env = gymnasium.make("Pendulum-v1")
    rec = run_episode(env, lambda obs: np.array([0.5]), seed=0, policy_label="const")
    assert rec.steps == 200 and rec.ended_by == "time_limit" and not rec.ships
    assert rec.episode_return < 0.0 and rec.summary()["steps"] == 200


def test_policy_driven_targets_get_their_own_observation_in_the_policys_layout():
    from smasv_mj.evaluation import drive_targets_with

    # The paper's observation has absolute positions, so each ship's is its own.
    env = smasv_mj.load("multi_ship_3", seed=0, observation="paper")
    seen: dict[str, list] = {}

    class Recorder:
        def __init__(self, ship):
            self.ship = ship

        def __call__(self, obs):
            # What the task itself computes for this ship at this moment.
            expected = env.task.observation_for(env.physics, self.ship)
            seen.setdefault(self.ship, []).append((obs, expected))
            return np.zeros(1)

    class Source:
        def make(self, env_, ship):
            return Recorder(ship)

    taken = drive_targets_with(env, Source())
    assert taken == ["ts01", "ts02"]
    rec = run_episode(env, Recorder("own"), max_steps=3)
    assert rec.steps == 3 and set(seen) == {"own", "ts01", "ts02"}
    own_keys = list(seen["own"][0][0].keys())
    for ship in ("ts01", "ts02"):
        assert len(seen[ship]) == 3
        for obs, expected in seen[ship]:
            assert list(obs.keys()) == own_keys  # the layout a policy trained on own ship knows
            for k in own_keys:
                np.testing.assert_array_equal(obs[k], expected[k])
        assert not np.allclose(seen[ship][0][0]["position"], seen["own"][0][0]["position"])


@pytest.mark.parametrize(
    "argv, message",
    [
        # Before: the whole battery ran, then writing --json failed ("Is a directory").
        (["--battery", "colregs", "--per-type", "1", "--json", "{tmp}"], "is a folder"),
        (
            ["--battery", "colregs", "--per-type", "1", "--json", "{tmp}/notes.txt/b.json"],
            "notes.txt is an existing file, not a folder",
        ),
        # Before: a raw FileExistsError traceback from mkdir.
        (
            ["--quick", "--areas", "none", "--multi", "none", "--out", "{tmp}/notes.txt"],
            "--out {tmp}/notes.txt: is an existing file",
        ),  # fmt: skip
    ],
)
def test_output_paths_that_cannot_be_written_are_refused_before_any_episode(
    tmp_path, monkeypatch, capsys, argv, message
):
    import smasv_mj.evaluation.battery as battery_module
    from smasv_mj.evaluate import main

    (tmp_path / "notes.txt").write_text("keep me")

    def no_episodes(*args, **kwargs):
        raise AssertionError("an episode ran before the output path was checked")

    monkeypatch.setattr(battery_module, "run_battery", no_episodes)
    monkeypatch.setattr("smasv_mj.evaluation.policy_source", no_episodes)
    argv = ["--policy", "autopilot", *(a.replace("{tmp}", str(tmp_path)) for a in argv)]
    assert main(argv) == 2
    assert message.replace("{tmp}", str(tmp_path)) in capsys.readouterr().err
    assert (tmp_path / "notes.txt").read_text() == "keep me"
