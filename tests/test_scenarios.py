"""Scenario files: every shipped file loads and classifies as labelled; placement maths; errors."""

from __future__ import annotations

import math

import numpy as np
import pytest

from smasv_mj import chart, planning
from smasv_mj.colregs import (
    Encounter,
    ShipState,
    classify_encounter,
    cpa,
    distance,
    encounter_geometry,
    relative_bearing,
)
from smasv_mj.traffic import (
    OPEN_SEA,
    SCENARIO_DIR,
    ConstantCourse,
    NonCompliant,
    PolicyDriven,
    RuleFollowing,
    ScenarioError,
    WaypointRoute,
    known_charts,
    list_scenarios,
    load_scenario,
    make_behaviour,
    parse_scenario,
)
from smasv_mj.units import deg_to_rad, kn_to_ms, nm_to_m, rad_to_deg

SCENARIOS = list_scenarios()


def test_battery_covers_every_encounter_kind_at_several_angles():
    kinds = {}
    for name in SCENARIOS:
        sc = load_scenario(name, chart_defaults=lambda c: ((0.0, 0.0), (1.0e5, 0.0)))
        for t in sc.targets:
            kinds.setdefault(t.label, set()).add(name)
    for enc in Encounter:
        assert len(kinds.get(enc, ())) >= (1 if enc is Encounter.NONE else 3), enc
    assert {"env3_colregs", "env4_colregs", "env7_colregs", "multi_ship_3", "multi_ship_4"} <= set(
        SCENARIOS
    )


@pytest.mark.parametrize("name", SCENARIOS)
def test_shipped_scenario_loads_and_classifies_as_labelled(name):
    sc = load_scenario(name)
    own = sc.own.initial
    assert sc.targets, "every shipped scenario has traffic"
    for t in sc.targets:
        assert t.label is not None, f"{name}/{t.name} has no label"
        dcpa, tcpa = cpa(own, t.initial)
        if t.label is Encounter.NONE:
            assert classify_encounter(own, t.initial, max_range_m=None) is Encounter.NONE
            continue
        assert encounter_geometry(own, t.initial) is t.label, f"{name}/{t.name}"
        assert dcpa < sc.safe_distance_m and tcpa > 0.0  # a real risk once in radar range
        # Still the same encounter when it first comes within radar range (3.5 nm).
        times = np.arange(0.0, tcpa, 5.0)
        first = next(x for x in times if distance(own.advanced(x), t.initial.advanced(x)) < 6482)
        held = classify_encounter(own.advanced(first), t.initial.advanced(first))
        assert held is t.label, f"{name}/{t.name} at {first} s"


def test_known_charts_are_the_chart_modules_named_areas():
    assert set(known_charts()) == set(chart.list_charts()) | {OPEN_SEA}


@pytest.mark.parametrize("name", ["env3_colregs", "env4_colregs", "env7_colregs"])
def test_paper_scenarios_keep_every_ship_on_water_until_its_cpa(name):
    sc = load_scenario(name)
    c = chart.load(sc.chart)
    own = sc.own.initial
    route = planning.plan_route(c, c.default_start, c.default_goal)
    first_leg = route.waypoints[1] - route.waypoints[0]  # (x, y)
    assert own.heading == pytest.approx(math.atan2(first_leg[0], first_leg[1]) % (2 * math.pi))
    for t in sc.targets:
        _, tcpa = cpa(own, t.initial)
        for x in np.linspace(0.0, tcpa + 300.0, 40):
            for s in (own.advanced(x), t.initial.advanced(x)):
                assert c.navigable_xy(s.east, s.north), f"{name}/{t.name} on land at {x:.0f} s"


def test_paper_table4_encounter_angles_and_roles():
    """ENV3 0/150/110, ENV4 357/230/280, ENV7 355/200/85 (Cui et al. 2023, Table 4).

    Head-on and crossing angles are own ship's relative bearing of the target; the overtaking
    angle is the bearing of own ship from the target (the sector the paper measures "abaft her
    beam"), since the paper's own ship is the overtaking, give-way vessel."""
    table = {
        "env3_colregs": (0.0, 150.0, 110.0, "crossing_give_way"),
        "env4_colregs": (357.0, 230.0, 280.0, "crossing_stand_on"),
        "env7_colregs": (355.0, 200.0, 85.0, "crossing_give_way"),
    }
    for name, (a1, a2, a3, kind3) in table.items():
        sc = load_scenario(name, chart_defaults=lambda c: ((0.0, 0.0), (5.0e5, 2.0e5)))
        own = sc.own.initial
        ts1, ts2, ts3 = (sc.target(n) for n in ("ts01", "ts02", "ts03"))
        assert _same_angle(ts1.encounter_angle, a1)
        assert _same_angle(relative_bearing(ts2.initial, own), a2)
        assert _same_angle(ts3.encounter_angle, a3)
        assert (ts1.label, ts2.label, ts3.label) == (
            Encounter.HEAD_ON,
            Encounter.OVERTAKING,
            Encounter(kind3),
        )
    env4 = load_scenario("env4_colregs", chart_defaults=lambda c: ((0.0, 0.0), (1.0, 1.0)))
    assert env4.target("ts03").behaviour == "non_compliant"  # "TS03 did not follow the COLREGs"


def _same_angle(rad: float, deg: float) -> bool:
    return abs((rad_to_deg(rad) - deg + 180.0) % 360.0 - 180.0) < 1e-9


BASE = {
    "chart": "open_sea",
    "bounds": {"north_min_nm": -10, "north_max_nm": 10, "east_min_nm": -10, "east_max_nm": 10},
    "own": {"start": {"north_m": 0, "east_m": 0}, "goal": {"north_nm": 5, "east_nm": 0}},
}


def _with_target(**target):
    return {**BASE, "targets": [{"name": "ts01", "behaviour": "constant_course", **target}]}


@pytest.mark.parametrize(
    "placement",
    [
        {"bearing_deg": 40.0, "tcpa_min": 10.0},
        {"bearing_deg": 300.0, "tcpa_s": 500.0, "dcpa_nm": 0.3},
        {"bearing_deg": 10.0, "tcpa_s": 700.0, "closing": "slow"},
        {"aspect_deg": 170.0, "tcpa_s": 600.0, "dcpa_m": -200.0},
        {"bearing_deg": 60.0, "tcpa_s": 800.0, "course_deg": 250.0},
    ],
)
def test_tcpa_placement_meets_own_ship_at_the_given_time(placement):
    speed_kn = 6.0 if "aspect_deg" in placement or placement.get("closing") else 12.0
    sc = parse_scenario(_with_target(speed_kn=speed_kn, **placement))
    own, tgt = sc.own.initial, sc.targets[0].initial
    tcpa_s = placement.get("tcpa_s", placement.get("tcpa_min", 0.0) * 60.0)
    dcpa, tcpa = cpa(own, tgt)
    assert tcpa == pytest.approx(tcpa_s)
    # Both ships hold course and speed for tcpa_s: the range is then the DCPA, and a minimum.
    r = [distance(own.advanced(x), tgt.advanced(x)) for x in (tcpa_s - 5, tcpa_s, tcpa_s + 5)]
    assert r[1] == pytest.approx(dcpa, abs=1e-6) and r[1] <= min(r[0], r[2])
    want = abs(placement.get("dcpa_m", placement.get("dcpa_nm", 0.0) * 1852.0))
    if "course_deg" not in placement:
        assert dcpa == pytest.approx(want, abs=1e-6)
    if "dcpa_m" not in placement and "dcpa_nm" not in placement and "bearing_deg" in placement:
        assert _same_angle(sc.targets[0].encounter_angle, placement["bearing_deg"])
    if "aspect_deg" in placement and "dcpa_m" not in placement:
        assert _same_angle(relative_bearing(tgt, own), placement["aspect_deg"])


def test_positive_dcpa_passes_port_to_port_head_on():
    sc = parse_scenario(_with_target(speed_kn=12.0, bearing_deg=0.0, tcpa_s=600.0, dcpa_nm=0.25))
    own, tgt = sc.own.initial, sc.targets[0].initial
    at_cpa = relative_bearing(own.advanced(600.0), tgt.advanced(600.0))
    assert math.sin(at_cpa) < -0.99  # abeam to port
    assert encounter_geometry(own, tgt) is Encounter.HEAD_ON


def test_slow_and_fast_roots_give_overtaking_and_head_on():
    fast = parse_scenario(_with_target(speed_kn=6.0, bearing_deg=0.0, tcpa_s=600.0))
    slow = parse_scenario(_with_target(speed_kn=6.0, bearing_deg=0.0, tcpa_s=600.0, closing="slow"))
    assert encounter_geometry(fast.own.initial, fast.targets[0].initial) is Encounter.HEAD_ON
    assert encounter_geometry(slow.own.initial, slow.targets[0].initial) is Encounter.OVERTAKING


def test_units_are_converted_once_and_agree():
    a = parse_scenario(
        _with_target(speed_kn=10.0, position={"north_nm": 2, "east_nm": 1}, course_deg=270.0)
    )
    b = parse_scenario(
        _with_target(
            speed_ms=kn_to_ms(10.0),
            position={"north_m": 3704.0, "east_m": 1852.0},
            course_deg=-90.0,
        )
    )
    ta, tb = a.targets[0].initial, b.targets[0].initial
    assert (ta.north, ta.east, ta.speed) == pytest.approx((tb.north, tb.east, tb.speed))
    assert ta.heading == pytest.approx(tb.heading) == pytest.approx(deg_to_rad(270.0))
    assert a.own.goal == (nm_to_m(5.0), 0.0) and a.own.initial.speed == pytest.approx(6.1733, 1e-3)


def test_own_start_from_chart_defaults():
    data = {"chart": "dover", "own": {"heading_deg": 10.0}, "targets": []}
    sc = parse_scenario(data, chart_defaults=lambda c: ((100.0, 200.0), (1100.0, 1200.0)))
    assert sc.own.start_from_chart and sc.own.goal == (1100.0, 1200.0)
    assert (sc.own.initial.north, sc.own.initial.east) == (100.0, 200.0)
    assert sc.own.initial.heading == pytest.approx(deg_to_rad(10.0))
    sc = parse_scenario({"chart": "dover"}, chart_defaults=lambda c: ((0.0, 0.0), (1.0, 1.0)))
    assert sc.own.initial.heading == pytest.approx(math.pi / 4)


def _broken():
    def boom(chart):
        raise RuntimeError("no such area")

    return boom


@pytest.mark.parametrize(
    "edit, key, problem",
    [
        (lambda d: d.update(colour="red"), "colour", "unknown key"),
        (lambda d: d["own"].update(speed_kn="fast"), "own.speed_kn", "expected a number"),
        (lambda d: d["own"].update(speed_kn=90), "own.speed_kn", "out of range"),
        (lambda d: d["own"]["start"].update(north_nm=0), "own.start", "only one of"),
        (lambda d: d.pop("bounds"), "bounds", "required"),
        (lambda d: d.update(chart="atlantis"), "chart", "unknown chart"),
        (lambda d: d["bounds"].update(north_max_nm=-20), "bounds", "north_min < north_max"),
        (lambda d: d["own"].update(goal={"north_nm": 50, "east_nm": 0}), "own.goal", "outside"),
        (lambda d: d["own"].update(heading_deg=400), "own.heading_deg", "angle out of range"),
        (lambda d: d["own"].update(route=[]), "own", "exactly one of goal or route"),
        (lambda d: d.update(name="Bad Name"), "name", "snake_case"),
        (lambda d: d.update(time_limit_s=-3), "time_limit_s", "positive"),
        (
            lambda d: d.update(obstacles=[{"north_m": 0, "east_m": 0, "radius_m": 0}]),
            "obstacles[0].radius_m",
            "positive",
        ),
    ],
)
def test_validation_errors_name_the_file_key_and_problem(tmp_path, edit, key, problem):
    import copy

    data = copy.deepcopy(BASE)
    edit(data)
    with pytest.raises(ScenarioError) as info:
        parse_scenario(data, name="bad", path=tmp_path / "bad.toml")
    msg = str(info.value)
    assert str(tmp_path / "bad.toml") in msg and key in msg and problem in msg, msg


@pytest.mark.parametrize(
    "target, key, problem",
    [
        ({"speed_kn": 12, "bearing_deg": 0, "tcpa_s": 600, "wake": 1}, "wake", "unknown key"),
        ({"speed_kn": 12, "tcpa_s": 600}, "targets[0]", "exactly one of position"),
        (
            {"speed_kn": 12, "bearing_deg": 0, "aspect_deg": 0, "tcpa_s": 1},
            "targets[0]",
            "exactly one of position",
        ),
        ({"speed_kn": 12, "bearing_deg": 0}, "bearing_deg", "exactly one of range"),
        ({"speed_kn": 12, "bearing_deg": 0, "range_nm": 2}, "course_deg", "required"),
        (
            {"speed_kn": 12, "bearing_deg": 0, "tcpa_s": 60, "course_deg": 0, "dcpa_m": 5},
            "dcpa",
            "only when course_deg is left out",
        ),
        (
            {"speed_kn": 12, "bearing_deg": 0, "tcpa_s": 60, "course_deg": 0},
            "bearing_deg",
            "never closes",
        ),
        ({"speed_kn": 6, "bearing_deg": 90, "tcpa_s": 60}, "bearing_deg", "too slow"),
        ({"speed_kn": 12, "bearing_deg": 0, "tcpa_min": 90}, "bearing_deg", "outside the bounds"),
        (
            {"speed_kn": 12, "bearing_deg": 0, "tcpa_s": 60, "behaviour": "drunk"},
            "behaviour",
            "unknown behaviour",
        ),
        (
            {"speed_kn": 12, "bearing_deg": 0, "tcpa_s": 60, "label": "t_bone"},
            "label",
            "unknown encounter",
        ),
        (
            {"speed_kn": 12, "bearing_deg": 0, "tcpa_s": 60, "behaviour": "policy"},
            "goal",
            "needs a goal",
        ),
        (
            {"speed_kn": 12, "bearing_deg": 0, "tcpa_s": 60, "behaviour": "route"},
            "route",
            "required",
        ),
        ({"speed_kn": True, "bearing_deg": 0, "tcpa_s": 60}, "speed_kn", "expected a number"),
        ({"speed_kn": 12, "position": {"north_m": 1, "east_m": 1}}, "course_deg", "required"),
    ],
)
def test_target_validation_errors(target, key, problem):
    data = {**BASE, "targets": [{"name": "ts01", "behaviour": "constant_course", **target}]}
    with pytest.raises(ScenarioError) as info:
        parse_scenario(data, name="t")
    msg = str(info.value)
    assert "targets[0]" in msg and key in msg and problem in msg, msg


def test_file_level_errors(tmp_path):
    bad = tmp_path / "broken.toml"
    bad.write_text("chart = ")
    with pytest.raises(ScenarioError, match="broken.toml: not valid TOML"):
        load_scenario(bad)
    with pytest.raises(ScenarioError, match="no such scenario file"):
        load_scenario(tmp_path / "missing.toml")
    two = {**BASE, "targets": [_with_target(speed_kn=1, bearing_deg=0, tcpa_s=9)["targets"][0]] * 2}
    with pytest.raises(ScenarioError, match="used twice"):
        parse_scenario(two)
    with pytest.raises(ScenarioError, match="defaults unavailable: no such area"):
        parse_scenario({"chart": "dover"}, chart_defaults=_broken())
    with pytest.raises(ScenarioError, match="only for chart"):
        parse_scenario({**BASE, "chart": "dover"}, chart_defaults=lambda c: ((0, 0), (1, 1)))


def test_make_behaviour_builds_each_kind():
    sc = load_scenario("env4_colregs", chart_defaults=lambda c: ((0.0, 0.0), (5.0e5, 2.0e5)))
    assert isinstance(make_behaviour(sc.target("ts01")), RuleFollowing)
    assert isinstance(make_behaviour(sc.target("ts03")), NonCompliant)
    battery = load_scenario("head_on_000")
    b = make_behaviour(battery.targets[0])
    assert isinstance(b, ConstantCourse) and b.course == pytest.approx(math.pi)
    multi = load_scenario("multi_ship_4")
    with pytest.raises(ValueError, match="policy"):
        make_behaviour(multi.targets[0])
    p = make_behaviour(multi.targets[0], policy=lambda o: 0.0, observation_fn=lambda t, m, o: 0)
    assert isinstance(p, PolicyDriven)
    assert multi.targets[1].goal == pytest.approx((-nm_to_m(4.0), 0.0), abs=1e-3)
    routed = parse_scenario(
        _with_target(
            speed_kn=10,
            behaviour="route",
            position={"north_m": 0, "east_m": 500},
            route=[{"north_m": 1000, "east_m": 500}, {"north_m": 1000, "east_m": 3000}],
        )
    )
    r = make_behaviour(routed.targets[0])
    assert isinstance(r, WaypointRoute) and routed.targets[0].initial.heading == 0.0
    me = ShipState(0.0, 500.0, 0.0, 5.0)
    assert r.rudder_command(0.0, me, []) == pytest.approx(0.0)


def test_scenario_dir_has_a_readme_describing_the_schema():
    text = (SCENARIO_DIR / "README.md").read_text()
    for word in ("bearing_deg", "aspect_deg", "tcpa_min", "dcpa_nm", "open_sea", "behaviour"):
        assert word in text


def _target_at(name, north_m, east_m, **extra):
    return {
        "name": name,
        "behaviour": "constant_course",
        "speed_kn": 10,
        "position": {"north_m": north_m, "east_m": east_m},
        "course_deg": 270,
        **extra,
    }


@pytest.mark.parametrize(
    "targets, problem",
    [
        ([_target_at("ts01", 0, 0)], "target 'ts01' starts 0 m from own ship"),
        ([_target_at("ts01", 0, 20)], "target 'ts01' starts 20 m from own ship"),
        ([_target_at("ts01", 120, 0, course_deg=0)], "its hull 4 m from the other's"),
        (
            [_target_at("ts01", 5000, 3000), _target_at("ts02", 5000, 3000)],
            "target 'ts02' starts 0 m from target 'ts01'",
        ),
    ],
)
def test_ships_starting_on_top_of_each_other_are_refused(tmp_path, targets, problem):
    # Before: the file loaded and the episode ended in a collision at its first step.
    with pytest.raises(ScenarioError) as info:
        parse_scenario({**BASE, "targets": targets}, path=tmp_path / "s.toml")
    msg = str(info.value)
    assert str(tmp_path / "s.toml") in msg and problem in msg and "at least 10 m" in msg, msg
    assert f"targets[{len(targets) - 1}]" in msg


def test_a_close_quarters_start_with_the_hulls_apart_loads_and_does_not_collide_at_once(tmp_path):
    """Only hulls that touch (or nearly) are refused: a ship 60 m abeam, or 185 m (0.1 nm)
    astern on the same course, is a close-quarters situation, not a bad file."""
    import smasv_mj
    from smasv_mj.evaluation.scenario_files import write_scenario
    from smasv_mj.traffic.scenario import hull_gap_m

    assert hull_gap_m((0, 0), 0.0, (0, 60), 0.0) == pytest.approx(42.0)
    assert hull_gap_m((0, 0), 0.0, (0, 0), 1.0) == 0.0
    abeam = _target_at("ts01", 0, 60, course_deg=0)
    astern = _target_at("ts01", -185, 0, course_deg=0)
    for target in (abeam, astern):
        data = {**BASE, "name": "cq", "targets": [target]}
        sc = parse_scenario(data, path=tmp_path / "s.toml")
        assert sc.targets[0].name == "ts01"
        env = smasv_mj.load(str(write_scenario(data, tmp_path, "cq")))
        env.reset()
        assert not env.step([0.0]).last()


@pytest.mark.parametrize(
    "extra, key",
    [
        ({"behaviour": "route", "route": [{"north_m": 5000, "east_m": 3000}]}, "route[0]"),
        ({"behaviour": "policy", "goal": {"north_m": 5000, "east_m": 3000}}, "goal"),
    ],
)
def test_a_target_route_or_goal_on_its_own_start_is_refused(extra, key):
    # Before: the route loaded; the policy goal was a raw ValueError when the task was built.
    tgt = _target_at("ts01", 5000, 3000, **extra)
    with pytest.raises(ScenarioError) as info:
        parse_scenario({**BASE, "targets": [tgt]})
    assert f"targets[0].{key}: (5000, 3000) m repeats the point before it" in str(info.value)


def _lake_chart():
    """Open-sea sized toy chart (BASE's bounds) with a closed ring of land round a lake at
    (north, east) = (0, 5 km)."""
    from shapely.geometry import Point

    ring = Point(5000, 0).buffer(2500).difference(Point(5000, 0).buffer(1500))
    half = nm_to_m(10)
    return chart.Chart.from_geometry(
        "lake", bounds_xy=(-half, -half, half, half), cell_m=100.0, land=ring, forbidden=ring
    )


def test_a_straight_leg_over_land_is_refused_naming_the_key():
    from smasv_mj.traffic.scenario import check_on_chart

    # Before: own ship got the straight start-goal leg through the land and ran aground.
    sc = parse_scenario({**BASE, "own": {**BASE["own"], "goal": {"north_m": 0, "east_m": 5000}}})
    with pytest.raises(ScenarioError, match=r"own\.goal: the straight leg .* crosses land"):
        check_on_chart(sc, _lake_chart())
    tgt = _target_at("ts01", 5000, 0, behaviour="route", route=[{"north_m": -5000, "east_m": 5000}])
    sc = parse_scenario({**BASE, "targets": [tgt]})
    with pytest.raises(ScenarioError, match=r"targets\[0\]\.route\[0\]: the straight leg"):
        check_on_chart(sc, _lake_chart())
    check_on_chart(parse_scenario(BASE), _lake_chart())  # north-bound leg: clear of the lake


def test_a_target_goal_with_no_route_to_it_is_a_scenario_error(tmp_path):
    from smasv_mj.tasks.scenario_adapter import target_plans

    # Before: a raw PlanningError from the A* when the task was built.
    tgt = _target_at("ts01", 5000, 0, behaviour="policy", goal={"north_m": 0, "east_m": 5000})
    sc = parse_scenario({**BASE, "targets": [tgt]}, path=tmp_path / "lake.toml")
    with pytest.raises(ScenarioError, match=r"lake\.toml: targets\[0\] \(ts01\)\.goal: no route"):
        target_plans(sc, _lake_chart())
