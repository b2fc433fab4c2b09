"""The teacher's Rule 13(b) hold and the layer's give-way plan (smasv_mj.tasks.colregs_teacher
``overtaken_hold``, smasv_mj.agents.rule_17_manoeuvre ``give_way_plan``): a ship crossing from
just abaft the starboard beam is a crossing the own ship gives way to, an overtaker stays one,
the plan takes the rudder only where the learned turn falls short, the policy-file entries and
the command, and the repository's crossing from 110 deg passed clear to starboard where the
file without them (FB) stands on and turns to port."""

from __future__ import annotations

import pytest

import smasv_mj
from smasv_mj.agents.checkpoint import CheckpointError, load_policy_file, save_checked
from smasv_mj.agents.policy import PRETRAINED_PATH, load_policy
from smasv_mj.agents.rule_17_manoeuvre import (
    GIVE_WAY_PLAN_KEY,
    MANOEUVRE_KEY,
    Rule17Manoeuvre,
    manoeuvre_for,
)
from smasv_mj.agents.stand_on_gate import HOLD_KEY, main
from smasv_mj.colregs import SAFE_DISTANCE_M, ShipState
from smasv_mj.evaluation import policy_source, run_episode
from smasv_mj.evaluation.counterfactual import read_against_twin, twin_environment
from smasv_mj.tasks.colregs_teacher import ColregsTeacher
from smasv_mj.traffic.placement import place_collision_bearing
from smasv_mj.units import deg_to_rad, kn_to_ms
from tests.test_colregs_teacher import (  # noqa: F401 (_one_torch_thread: autouse fixture)
    KEYS,
    SIZES,
    _one_torch_thread,
    at,
)
from tests.test_colregs_teacher import observation as _observation

U = kn_to_ms(12.0)
ME = ShipState(0.0, 0.0, 0.0, U)


def observation(others=(), route_rad=0.0):
    """The teacher tests' observation with open water on every lidar beam."""
    obs = _observation(others, route_rad=route_rad)
    obs[3:27] = 1.0
    return obs


def _observation_from(me, ship):
    """``observation`` seen from ``me`` on its route (the route bearing dead ahead)."""
    obs = _observation([ship], me=me)
    obs[3:27] = 1.0
    return obs


def crossing(bearing_deg, speed_kn, tcpa_s):
    """A ship on a collision course first seen ``bearing_deg`` from the own bow."""
    return place_collision_bearing(ME, deg_to_rad(bearing_deg), tcpa_s, kn_to_ms(speed_kn))


@pytest.mark.parametrize("bearing_deg", [95.0, 100.0, 105.0, 110.0])
def test_a_faster_ship_crossing_from_just_abaft_the_starboard_beam_is_a_crossing(bearing_deg):
    obs = observation([crossing(bearing_deg, 18.0, 600.0)])
    beam = ColregsTeacher(KEYS, SIZES, rules_13d_17b=True)
    rule_13b = ColregsTeacher(KEYS, SIZES, rules_13d_17b=True, overtaken_hold="rule_13b")
    _, acts, stand_on, _ = beam.label(obs[None])
    assert stand_on[0] and not acts[0]  # the stateless hold reads it as overtaking
    a, acts, stand_on, _ = rule_13b.label(obs[None])
    assert acts[0] and not stand_on[0] and a[0, 0] > 0.0  # Rule 15: give way, to starboard


def test_an_overtaker_stays_one_after_the_own_ship_turned_away_from_it():
    # A faster ship on the starboard quarter, the own ship turned 35 deg to port away from it:
    # the route's bearing is now 35 deg to starboard and the ship reads forward of the route's
    # beam, but on the present heading it is still well abaft the beam and gaining.
    ship = at(0.8, 140.0, -20.0, 20.0)
    obs = observation([ship], route_rad=deg_to_rad(35.0))
    for hold in ("beam", "rule_13b"):
        t = ColregsTeacher(KEYS, SIZES, rules_13d_17b=True, overtaken_hold=hold)
        g, _ = t.reading(obs[None])
        assert g["overtaken"][0, 0] and not g["give_way_cross"][0, 0]
    with pytest.raises(ValueError, match="overtaken_hold must be one of"):
        ColregsTeacher(KEYS, SIZES, overtaken_hold="quarter")


def test_the_give_way_plan_takes_the_rudder_only_where_the_learned_turn_falls_short():
    near = observation([crossing(100.0, 18.0, 300.0)])  # 1.6 nm off, CPA in 5 min
    plain = Rule17Manoeuvre(KEYS, SIZES, overtaken_hold="rule_13b")
    assert plain(near) is None and plain.acts  # the teacher acts; the policy steers
    layer = Rule17Manoeuvre(KEYS, SIZES, overtaken_hold="rule_13b", give_way_plan=True)
    rudder = layer(near)
    assert rudder is not None and rudder[0] > 0.5  # hard to starboard
    assert layer.phase == "avoid" and layer.give_way_plans == layer.plans == 1
    assert layer.course >= deg_to_rad(30.0)  # readily apparent (Rule 8(b))
    assert layer.fresh().give_way_plan and layer.fresh().plans == 0
    # Farther than 2 nm: the learned turn has room; no plan.
    layer.reset()
    assert layer(observation([crossing(100.0, 18.0, 900.0)])) is None and layer.acts
    # Within range but the route already clear of it (the ship passes well ahead): no plan.
    layer.reset()
    passing = at(1.6, 60.0, 0.0, 12.0)  # forward of the beam, same course and speed: no risk
    assert layer(observation([passing])) is None and layer.give_way_plans == 1
    # A ship crossing from starboard on a collision course with the route's course, 1.3 nm off:
    # on the route the plan takes over; with the own ship already 70 deg to starboard of its
    # route (its present heading passes the ship at 1.2 km) the teacher still acts, judging on
    # the route, but the learned turn has not fallen short: no plan.
    on_route = ShipState(0.0, 0.0, deg_to_rad(-70.0), U)
    ship = place_collision_bearing(on_route, deg_to_rad(60.0), 300.0, kn_to_ms(14.0))
    layer.reset()
    assert layer(_observation_from(on_route, ship)) is not None and layer.give_way_plans == 2
    layer.reset()
    turned = observation([ship], route_rad=deg_to_rad(-70.0))
    assert layer(turned) is None and layer.acts and layer.give_way_plans == 2


def test_the_entries_are_written_by_the_command_and_checked_naming_the_file(tmp_path, capsys):
    out = tmp_path / "fw.pt"
    argv = [str(PRETRAINED_PATH), str(out), "--rule-17-manoeuvre", "--give-way-plan"]
    assert main([*argv, "--overtaken-hold", "rule-13b"]) == 0
    meta = load_policy_file(out)
    assert meta[GIVE_WAY_PLAN_KEY] is True and meta[HOLD_KEY] == "rule_13b"
    assert meta["ship_free_policy"] is not None  # the input's other entries kept
    policy = load_policy(out)
    for teacher in (policy.manoeuvre.teacher, policy.gate.teacher, policy.ship_free.teacher):
        assert teacher.overtaken_hold == "rule_13b"
    assert policy.manoeuvre.give_way_plan
    fb = load_policy(_without_additions(tmp_path))
    assert fb.manoeuvre.teacher.overtaken_hold == "beam" and not fb.manoeuvre.give_way_plan
    with pytest.raises(SystemExit):
        main([str(PRETRAINED_PATH), str(tmp_path / "x.pt"), "--give-way-plan"])
    assert "--give-way-plan needs --rule-17-manoeuvre" in capsys.readouterr().err
    shipped = load_policy_file(PRETRAINED_PATH)
    for entry, match in (
        ({HOLD_KEY: "quarter"}, "overtaken_hold must be one of"),
        ({GIVE_WAY_PLAN_KEY: "yes"}, "give_way_plan must be true or false"),
    ):
        bad = tmp_path / "bad.pt"
        save_checked({**shipped, **entry}, bad)
        with pytest.raises(CheckpointError, match=f"bad.pt.*{match}"):
            load_policy(bad)
    with pytest.raises(ValueError, match="here.*give_way_plan must be"):
        manoeuvre_for({**shipped, GIVE_WAY_PLAN_KEY: 1}, "here")
    # An option of the layer: without the layer it plans nothing.
    assert manoeuvre_for({**shipped, GIVE_WAY_PLAN_KEY: True, MANOEUVRE_KEY: False}) is None


def _without_additions(folder):
    """The shipped file without ``overtaken_hold`` and ``give_way_plan`` (FB, shipped until
    2026-12-22 10:32 UTC)."""
    meta = load_policy_file(PRETRAINED_PATH)
    out = folder / "fb.pt"
    save_checked({k: v for k, v in meta.items() if k not in (HOLD_KEY, GIVE_WAY_PLAN_KEY)}, out)
    return out


def _crossing_110(policy_file):
    """The repository's crossing from 110 deg (a 20 kn ship, CPA in 12 min): (first manoeuvre,
    the encounter's row) read against the no-target twin."""
    src = policy_source(str(policy_file))
    env = smasv_mj.load("crossing_give_way_110", seed=0)
    rec = run_episode(env, src.make(env, "own"), seed=0)
    twin = twin_environment("crossing_give_way_110", seed=0)
    free = run_episode(twin, src.make(twin, "own"), seed=0)
    fm, rows = read_against_twin(rec, free)
    return fm, rows[0]


def test_the_crossing_from_110_deg_is_given_way_to_starboard_and_passed_clear(tmp_path):
    fb = _without_additions(tmp_path)
    out = tmp_path / "fw.pt"
    argv = [str(fb), str(out), "--rule-17-manoeuvre", "--give-way-plan"]
    assert main([*argv, "--overtaken-hold", "rule-13b"]) == 0
    fm, row = _crossing_110(out)
    assert fm["side"] == "starboard" and fm["t_s"] < 60.0
    assert row["cpa_m"] >= SAFE_DISTANCE_M and row["compliance"] >= 0.9
    # So does the shipped file (it is that file); FB, without the two, stands on for it (the
    # stateless hold) and turns away to port late.
    assert _crossing_110(PRETRAINED_PATH)[0]["side"] == "starboard"
    fm0, row0 = _crossing_110(fb)
    assert fm0["side"] == "port" and fm0["t_s"] > 300.0 and row0["compliance"] < 0.7
