"""The room left to a stand-on ship at Rule 17(a)(ii) (``smasv_mj.evaluation.room_left``)."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest

import smasv_mj
from smasv_mj.colregs import SAFE_DISTANCE_M, ComplianceParams
from smasv_mj.evaluation import AutopilotPolicy, policy_source, run_episode
from smasv_mj.evaluation.battery import (
    TASK_OPTIONS,
    battery_episodes,
    report_markdown,
    run_battery,
)
from smasv_mj.evaluation.room_left import MANOEUVRES, held_track, manoeuvre_label, room_left
from smasv_mj.evaluation.scenario_files import without_targets, write_scenario
from smasv_mj.units import nm_to_m

SEED = 3


@pytest.fixture(scope="module")
def crossing(tmp_path_factory):
    """A battery crossing from port (the own ship stands on) and its no-target twin, sailed by
    the route-following autopilot (blind to the target: it holds course and speed)."""
    folder = tmp_path_factory.mktemp("room_left")
    ((_, data),) = battery_episodes(1, SEED, types=("crossing_stand_on",))
    env = smasv_mj.load(
        str(write_scenario(without_targets(data), folder, "free")), seed=SEED, **TASK_OPTIONS
    )
    free = run_episode(env, AutopilotPolicy(env), seed=SEED)
    return data, free, folder


def test_the_held_run_sails_the_no_target_twins_track_exactly(crossing):
    data, free, folder = crossing
    held, _ = held_track(data, "ts01", free, folder, SEED, TASK_OPTIONS)
    n = min(len(held.t_s), len(free.t_s))
    both = held.sailing_or_last("own")[:n] & free.sailing_or_last("own")[:n]
    both[-1] = False  # the last sample may be the end (a contact moves the ships)
    assert both.sum() > 100
    np.testing.assert_allclose(held.ships["own"][:n][both], free.ships["own"][:n][both], atol=1e-9)
    # The target is in the held run (it is not the twin).
    assert "ts01" in held.ships and "ts01" not in free.ships


def test_room_left_shrinks_as_the_rule_17_a_ii_point_comes_later(crossing):
    data, free, folder = crossing
    p = ComplianceParams()
    early = room_left(
        data, "ts01", free, folder=folder, seed=SEED, task_options=TASK_OPTIONS,
        params=dataclasses.replace(p, r_stand_on_act_m=nm_to_m(3.0), t_stand_on_act_s=900.0),
    )  # fmt: skip
    late = room_left(
        data, "ts01", free, folder=folder, seed=SEED, task_options=TASK_OPTIONS,
        params=dataclasses.replace(p, r_stand_on_act_m=nm_to_m(0.05), t_stand_on_act_s=10.0),
    )  # fmt: skip
    for r in (early, late):
        assert set(r.cpa_m) == {manoeuvre_label(*m) for m in MANOEUVRES}
        assert r.best_cpa_m == max(r.cpa_m.values())
        assert r.cpa_m[r.best_manoeuvre] == r.best_cpa_m
        assert r.held_cpa_m < SAFE_DISTANCE_M  # a battery target: a risk of collision
    # From 3 nm there is room to pass clear; from 0.05 nm / 10 s there is none.
    assert early.t_critical_s < late.t_critical_s
    assert early.range_at_critical_m > nm_to_m(2.5) > nm_to_m(0.25) > late.range_at_critical_m
    assert early.reachable and early.best_cpa_m > 2 * SAFE_DISTANCE_M
    assert not late.reachable
    assert late.as_dict()["reachable"] is False
    # Against a ship crossing from port, turning to starboard (away, Rule 17(c)) is the best
    # the early point offers; holding (no action) is worse than every manoeuvre from there.
    assert early.best_manoeuvre.startswith(("turn +", "rudder +"))
    assert min(early.cpa_m.values()) > early.held_cpa_m


def test_the_battery_reports_the_room_left_and_the_cpa_share_within_reach():
    types = ("crossing_stand_on", "crossing_give_way")
    log = []
    res = run_battery(
        policy_source("autopilot"), 1, seed=SEED, log=log.append, types=types, room_left=True
    )
    rows = [t for e in res["episodes"] for t in e["targets"]]
    so = [t for t in rows if "stand_on" in t]
    assert so and all("room_left" in t for t in so)
    assert all("room_left" not in t for t in rows if "stand_on" not in t)
    o = res["overall"]
    assert o["room_left_encounters"] == len(so)
    reach = [t["room_left"]["reachable"] for t in so]
    assert o["room_left_reachable_share"] == pytest.approx(np.mean(reach))
    # Within reach: every encounter but the stand-on ones that are not.
    assert o["cpa_safe_within_reach_share"] == pytest.approx(
        (len(rows) - reach.count(False)) / len(rows)
    )
    assert any("room left for ts01" in line for line in log)
    # Every encounter with risk carries its own first manoeuvre after that risk appeared.
    risky = [t for t in rows if t["detected_at_s"] is not None]
    assert risky and all(
        t["manoeuvre_after_risk"]["side"] in ("starboard", "port", "none") for t in risky
    )
    assert o["after_risk_encounters"] == len(risky)
    md = report_markdown(res)
    assert "## Room left at Rule 17(a)(ii)" in md and "crossing_stand_on" in md
    plain = run_battery(policy_source("autopilot"), 1, seed=SEED, log=lambda *_: None, types=types)
    assert "room_left_encounters" not in plain["overall"]
    assert "Room left" not in report_markdown(plain)


def test_the_command_takes_room_left():
    import argparse

    from smasv_mj.evaluate import add_arguments

    p = argparse.ArgumentParser()
    add_arguments(p)
    assert p.parse_args(["--battery", "colregs", "--room-left"]).room_left is True
    assert p.parse_args(["--battery", "colregs"]).room_left is False
