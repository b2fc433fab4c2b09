"""Physics consistency of the propulsion: a commanded speed is the speed the ship sails."""

from __future__ import annotations

import math

import pytest

from smasv_mj.hydro import ScalarHull, paper_hull
from smasv_mj.maneuver import single_hull_scene_xml
from smasv_mj.sim import ShipPhysics
from smasv_mj.units import deg_to_rad, kn_to_ms, ms_to_kn

DT_S = 0.1


def _physics(params=None):
    ph = ShipPhysics.from_xml_string(single_hull_scene_xml("own", lidar=False, timestep_s=DT_S))
    if params is not None:
        ph.set_hull_parameters(params)
    return ph


def _sail(ph, start_kn, command_kn, duration_s, rudder_deg=0.0):
    """Speeds (kn) every 2 s after posing at ``start_kn`` and commanding ``command_kn``."""
    with ph.reset_context():
        ph.set_pose("own", 0.0, 0.0, 0.0, kn_to_ms(start_kn))
    ph.set_speed_command("own", kn_to_ms(command_kn))
    ph.set_rudder_command("own", deg_to_rad(rudder_deg))
    n = int(round(2.0 / DT_S))
    out = []
    for _ in range(int(duration_s / 2.0)):
        ph.step(n)
        out.append(ms_to_kn(ph.speed("own")))
    return out


def test_steady_thrust_balances_the_surge_resistance():
    p = paper_hull()
    hull = ScalarHull(p)
    assert hull.steady_thrust(p.service_speed_ms) == p.thrust_N
    for kn in (5.0, 8.4, 16.0, 20.0):
        u = kn_to_ms(kn)
        x, _, _ = hull.net_force(u, 0.0, 0.0, 0.0, hull.steady_thrust(u))
        assert abs(x) < 1e-6 * p.thrust_N, kn


@pytest.mark.parametrize(("start_kn", "command_kn"), [(12, 6), (12, 8.4), (8.4, 12), (12, 20)])
def test_commanded_speed_is_held_within_0p3_kn(start_kn, command_kn):
    speeds = _sail(_physics(), start_kn, command_kn, 1500.0)
    # steady state over the last 5 minutes, within the issue's +-0.3 kn
    assert max(abs(s - command_kn) for s in speeds[-150:]) < 0.3


def test_acceleration_is_a_ships_not_a_cars():
    # 0 -> 12 kn: a 7,000 t ship takes minutes, not seconds, to reach 90 % of its speed.
    speeds = _sail(_physics(), 0.0, 12.0, 900.0)
    t90 = 2.0 * next(i + 1 for i, s in enumerate(speeds) if s >= 0.9 * 12.0)
    assert 60.0 <= t90 <= 600.0
    # and it never overshoots by more than the tolerance
    assert max(speeds) < 12.3


def test_speed_is_lost_in_a_turn_even_under_speed_control():
    speeds = _sail(_physics(), 12.0, 12.0, 900.0, rudder_deg=20.0)
    steady = sum(speeds[-60:]) / 60
    assert 6.0 < steady < 11.5  # the drift angle's added resistance outruns the controller


def test_fixed_engine_setting_keeps_the_service_thrust():
    p = paper_hull().replace(speed_gain_per_s=0.0)
    ph = _physics(p)
    _sail(ph, 12.0, 12.0, 120.0, rudder_deg=35.0)
    assert ph.thrust("own") == pytest.approx(p.thrust_N, rel=1e-12)


def test_speed_command_is_validated():
    ph = _physics()
    for bad in (math.nan, -1.0, math.inf):
        with pytest.raises(ValueError, match="speed command"):
            ph.set_speed_command("own", bad)
