"""The MuJoCo adapter: nu from the free joint, the applied force, callback isolation, state."""

from __future__ import annotations

import math
import xml.etree.ElementTree as ET

import mujoco
import numpy as np
import pytest

from smasv_mj.hydro import nu_dot, paper_hull
from smasv_mj.scene.hull import N_BEAMS, hull_xml, single_hull_scene_xml
from smasv_mj.sim import HydroForces, ShipPhysics, nu_from_free_joint
from smasv_mj.units import deg_to_rad, heading_to_yaw

P = paper_hull()


def _physics(**kw) -> ShipPhysics:
    return ShipPhysics.from_xml_string(single_hull_scene_xml(**kw))


def _set_state(ph, name, x, y, psi, u, v, r, delta=0.0, thrust=None):
    """Place a hull with Fossen nu = (u, v, r), rudder angle delta and effective thrust
    (default: the service thrust, commanded to hold the service speed)."""
    i = ph.model.ptr.jnt_qposadr[ph.model.ptr.body(f"{name}/hull").jntadr[0]]
    j = ph.model.ptr.jnt_dofadr[ph.model.ptr.body(f"{name}/hull").jntadr[0]]
    th = heading_to_yaw(psi)
    ph.data.qpos[i : i + 7] = (x, y, 0.0, math.cos(th / 2), 0.0, 0.0, math.sin(th / 2))
    c, s = math.cos(th), math.sin(th)
    # body (x fwd, y port) velocity (u, -v) to world; body-frame angular z = -r
    ph.data.qvel[j : j + 6] = (c * u + s * v, s * u - c * v, 0.0, 0.0, 0.0, -r)
    act = ph.model.ptr.actuator_actadr[ph.model.ptr.actuator(f"{name}/rudder").id]
    ph.data.act[act] = delta
    p = ph.hull_parameters(name)
    ph.data.act[ph.model.ptr.actuator_actadr[ph.model.ptr.actuator(f"{name}/thrust").id]] = (
        p.thrust_N if thrust is None else thrust
    )
    ph.set_speed_command(name, p.service_speed_ms)


def test_nu_rebuilt_from_free_joint_velocities():
    # A hull heading east (psi = 90 deg) moving north-east: u, v from the world velocity.
    th = heading_to_yaw(math.pi / 2)  # MuJoCo yaw 0: body x = world east
    quat = (math.cos(th / 2), 0, 0, math.sin(th / 2))
    u, v, r = nu_from_free_joint(quat, (3.0, 4.0, 0.0, 0.0, 0.0, 0.02))
    # world north (+y) is port of an east-heading ship: v = -4 (Fossen v is to starboard)
    assert (u, v, r) == pytest.approx((3.0, -4.0, -0.02))
    ph = _physics(lidar=False)
    rng = np.random.default_rng(0)
    for _ in range(20):
        psi, nu = rng.uniform(0, 2 * math.pi), rng.normal(size=3) * [5, 1, 0.02]
        _set_state(ph, "own", 0, 0, psi, *nu)
        assert ph.nu("own") == pytest.approx(tuple(nu), abs=1e-12)
        assert ph.heading("own") == pytest.approx(psi % (2 * math.pi), abs=1e-12)


def _fossen_accel_from_mujoco(ph, name):
    """Fossen nu_dot from MuJoCo's qacc (world linear, body angular) after mj_forward."""
    i, j = 0, 0
    w, z = ph.data.qpos[i + 3], ph.data.qpos[i + 6]
    th = 2 * math.atan2(z, w)
    c, s = math.cos(th), math.sin(th)
    ax, ay = ph.data.qacc[j], ph.data.qacc[j + 1]
    vx, vy = ph.data.qvel[j], ph.data.qvel[j + 1]
    wz = ph.data.qvel[j + 5]
    vbx, vby = c * vx + s * vy, -s * vx + c * vy
    # d/dt of body-frame velocity: R^T a - omega x v_b
    dbx = c * ax + s * ay + wz * vby
    dby = -s * ax + c * ay - wz * vbx
    return np.array([dbx, -dby, -ph.data.qacc[j + 5]])


@pytest.mark.parametrize("x_g", [0.0, 4.0])
def test_applied_force_makes_mujoco_produce_fossen_nu_dot(x_g):
    """tau_RB = M_RB M^-1 f + C_RB nu: MuJoCo's rigid body then has Fossen's full nu_dot."""
    params = P if x_g == 0.0 else P.replace(x_g_m=x_g)
    xml = single_hull_scene_xml(lidar=False)
    if x_g:
        # Move the CoG: MJCF inertia about the CoG is I_z(CO) - m x_g^2.
        root = ET.fromstring(xml)
        inertial = root.find(".//inertial")
        inertial.set("pos", f"{x_g} 0 0")
        ixx, iyy, _ = inertial.get("diaginertia").split()
        izz = params.inertia_z_kgm2 - params.mass_kg * x_g**2
        inertial.set("diaginertia", f"{ixx} {iyy} {izz!r}")
        xml = ET.tostring(root, encoding="unicode")
    ph = ShipPhysics.from_xml_string(xml, hull_params=params)
    rng = np.random.default_rng(1)
    for _ in range(10):
        psi, nu = rng.uniform(0, 2 * math.pi), rng.normal(size=3) * [5, 1, 0.02]
        delta = rng.uniform(-0.6, 0.6)
        _set_state(ph, "own", 0, 0, psi, *nu, delta=delta)
        with ph.hydro.installed():
            mujoco.mj_forward(ph.model.ptr, ph.data.ptr)
        want = nu_dot(nu, delta, params)
        got = _fossen_accel_from_mujoco(ph, "own")
        np.testing.assert_allclose(got, want, rtol=1e-9, atol=1e-12)


def test_mjcf_mass_must_match_parameters():
    ph = _physics(lidar=False)
    with pytest.raises(ValueError, match="mass"):
        ph.set_hull_parameters(P.replace(mass_kg=P.mass_kg * 1.1))
    with pytest.raises(ValueError, match="x_g"):
        ShipPhysics.from_xml_string(single_hull_scene_xml(), hull_params=P.replace(x_g_m=3.0))


def test_copy_keeps_hull_parameters_and_state():
    params = P.replace(N_r=P.N_r * 2.0)
    ph = ShipPhysics.from_xml_string(single_hull_scene_xml(lidar=False), hull_params=params)
    ph.set_pose("own", 0, 0, 0, P.service_speed_ms)
    ph.set_rudder_command("own", 0.3)
    ph.step(50)
    cp = ph.copy()
    assert cp.hull_parameters("own") == params
    ph.step(200)
    cp.step(200)
    np.testing.assert_array_equal(cp.get_state(), ph.get_state())


def test_callback_does_not_touch_another_model_and_is_uninstalled():
    ph = _physics(lidar=False)
    other = mujoco.MjModel.from_xml_string(
        '<mujoco><worldbody><body><freejoint/><geom size="1" mass="1"/></body></worldbody></mujoco>'
    )
    od = mujoco.MjData(other)
    ref = mujoco.MjData(other)
    calls = []
    previous = lambda m, d: calls.append(m)  # noqa: E731
    mujoco.set_mjcb_control(previous)
    try:
        with ph.hydro.installed():
            assert mujoco.get_mjcb_control() is ph.hydro
            mujoco.mj_step(other, od, 50)
        assert mujoco.get_mjcb_control() is previous
        # the other model was handed to the previous callback, untouched by ours
        assert len(calls) == 50 and all(m is other for m in calls)
        assert not od.qfrc_applied.any()
        mujoco.set_mjcb_control(None)
        mujoco.mj_step(other, ref, 50)
        np.testing.assert_array_equal(od.qpos, ref.qpos)
    finally:
        mujoco.set_mjcb_control(None)
    ph.step(3)
    assert mujoco.get_mjcb_control() is None


def test_callback_uninstalled_after_an_exception():
    ph = _physics(lidar=False)
    with pytest.raises(RuntimeError):
        with ph.hydro.installed():
            raise RuntimeError("boom")
    assert mujoco.get_mjcb_control() is None


def test_model_without_hull_is_refused():
    m = mujoco.MjModel.from_xml_string("<mujoco><worldbody/></mujoco>")
    with pytest.raises(ValueError, match="no hull"):
        HydroForces(m)


def test_rudder_state_lives_in_mjdata():
    ph = _physics(lidar=False)
    ph.set_pose("own", 0, 0, 0, P.service_speed_ms)
    ph.set_rudder_command("own", deg_to_rad(20))
    ph.step(100)  # 5 s at 2.5 deg/s
    assert ph.rudder_angle("own") == pytest.approx(deg_to_rad(12.5), abs=1e-9)
    state = ph.get_state()
    cmd = ph.rudder_command("own")
    ph.step(100)
    after = (ph.get_state().copy(), ph.rudder_angle("own"))
    ph.set_state(state)
    ph.set_rudder_command("own", cmd)
    assert ph.rudder_angle("own") == pytest.approx(deg_to_rad(12.5), abs=1e-9)
    ph.step(100)
    np.testing.assert_array_equal(ph.get_state(), after[0])
    ph.reset()
    assert ph.rudder_angle("own") == 0.0 and ph.rudder_command("own") == 0.0


def test_command_is_saturated():
    ph = _physics(lidar=False)
    ph.set_rudder_command("own", 2.0)
    assert ph.rudder_command("own") == pytest.approx(P.max_rudder_rad)
    with pytest.raises(ValueError):
        ph.set_rudder_command("own", float("nan"))


def test_heave_roll_pitch_stay_put_and_recover():
    ph = _physics(lidar=False)
    ph.set_pose("own", 0, 0, 0.5, P.service_speed_ms)
    ph.set_rudder_command("own", deg_to_rad(35))
    ph.step(2000)
    q = ph.data.qpos
    assert abs(q[2]) < 1e-3  # heave, m
    assert abs(q[4]) < 1e-9 and abs(q[5]) < 1e-9  # quaternion x, y: roll, pitch
    # a kick in heave, roll and pitch (as a contact would give) dies out
    ph.data.qvel[2:5] = (0.5, 0.05, 0.02)
    ph.step(1200)  # 60 s
    assert abs(ph.data.qpos[2]) < 1e-2
    assert np.abs(ph.data.qvel[2:5]).max() < 1e-3
    assert abs(ph.data.qpos[4]) < 1e-3 and abs(ph.data.qpos[5]) < 1e-3


def test_no_mujoco_warnings_in_a_busy_scene():
    ships = (("own", 0.0, 0.0, 0.0), ("ts01", 800.0, 800.0, 4.0), ("ts02", -600.0, 900.0, 2.0))
    cyl = "".join(
        f'<geom name="c{k}" type="cylinder" size="30 10" pos="{300 * k - 1200} 1500 0" contype="1"'
        ' conaffinity="0"/>'
        for k in range(9)
    )
    ph = ShipPhysics.from_xml_string(single_hull_scene_xml(ships=ships, extra_worldbody=cyl))
    rng = np.random.default_rng(3)
    for name, x, y, h in ships:
        ph.set_pose(name, x, y, h, P.service_speed_ms)
    for _ in range(60):
        for name in ph.ship_names():
            ph.set_rudder_command(name, rng.uniform(-0.7, 0.7))
        ph.step(20)
    assert not ph.data.warning.number.any()
    assert np.isfinite(ph.data.qpos).all()


def test_lidar_beams_geometry_and_own_hull_invisible():
    # a cylinder 500 m out on each of a few bearings from a ship heading 30 deg
    psi = deg_to_rad(30)
    rng_m = 1000.0
    for k in (0, 3, 6, 13, 21):
        bearing = psi + deg_to_rad(15 * k)
        x, y = 500 * math.sin(bearing), 500 * math.cos(bearing)
        cyl = f'<geom type="cylinder" size="20 10" pos="{x} {y} 0" contype="1" conaffinity="0"/>'
        ph = ShipPhysics.from_xml_string(
            single_hull_scene_xml(
                ships=(("own", 0, 0, psi),), extra_worldbody=cyl, lidar_range_m=rng_m
            )
        )
        ph.forward()
        r = ph.lidar_ranges("own")
        assert r.shape == (N_BEAMS,)
        assert r[k] == pytest.approx(480.0, abs=0.05)
        others = np.delete(r, k)
        assert (others == rng_m).all()  # own hull never seen; no hit reads the range limit
        assert ph.lidar_range_m("own") == rng_m


def test_other_hull_is_seen_and_collides():
    ships = (("own", 0.0, 0.0, 0.0), ("ts01", 300.0, 0.0, 0.0))  # ts01 300 m east, heading north
    ph = ShipPhysics.from_xml_string(single_hull_scene_xml(ships=ships))
    ph.forward()
    assert ph.lidar_ranges("own")[6] == pytest.approx(300.0 - 9.0, abs=0.05)  # its port side
    ph.set_pose("ts01", 10.0, 0.0, 0.0)
    ph.forward()
    assert ph.data.ncon > 0
    cyl = '<geom type="cylinder" size="20 10" pos="0 60 0" contype="1" conaffinity="0"/>'
    ph2 = ShipPhysics.from_xml_string(single_hull_scene_xml(extra_worldbody=cyl))
    ph2.forward()
    assert ph2.data.ncon > 0  # bow (58 m ahead) inside a 20 m cylinder 60 m north


def test_hull_xml_names_pose_and_cutoff():
    h = hull_xml("ts07", 10.0, -20.0, math.pi, lidar_range_m=1234.0)
    body = ET.fromstring(h.body)
    assert body.get("name") == "ts07/hull"
    assert [float(a) for a in body.get("pos").split()] == [10.0, -20.0, 0.0]
    names = {e.get("name") for e in body.iter() if e.get("name")}
    assert {f"ts07/rf_{k:02d}" for k in range(24)} <= names
    assert all(n.startswith("ts07/") for n in names)
    sensors = ET.fromstring(f"<sensor>{h.sensor}</sensor>")
    assert [s.get("cutoff") for s in sensors] == ["1234.0"] * 24
    assert all(s.get("site").startswith("ts07/") for s in sensors)
    assert hull_xml("a", 0, 0, 0, lidar=False).sensor == ""
    with pytest.raises(ValueError):
        hull_xml("bad/name", 0, 0, 0)


def test_menagerie_scene_loads_and_runs_without_warnings():
    from pathlib import Path

    scene = Path(__file__).resolve().parents[1] / "assets" / "mjcf" / "smasv" / "scene.xml"
    m = mujoco.MjModel.from_xml_path(str(scene))
    d = mujoco.MjData(m)
    assert {m.camera(i).name for i in range(m.ncam)} == {"top", "chase"}
    assert m.nsensor == N_BEAMS
    rng = np.random.default_rng(0)
    for _ in range(200):
        d.ctrl[:] = rng.uniform(m.actuator_ctrlrange[:, 0], m.actuator_ctrlrange[:, 1])
        mujoco.mj_step(m, d)
    assert not d.warning.number.any()
    assert np.isfinite(d.qpos).all()


def test_a_new_mujoco_warning_in_step_is_a_physics_error():
    from dm_control.rl.control import PhysicsError

    ph = _physics(lidar=False)
    ph.set_pose("own", 0, 0, 0, P.service_speed_ms)
    ph.step(5)  # no warning: no error
    ph.data.qvel[0] = float("nan")
    with pytest.raises(PhysicsError, match="BADQVEL"):
        ph.step(5)
    ph.data.qvel[0] = float("nan")
    with ph.suppress_physics_errors():
        ph.step(5)  # logged, not raised
    assert mujoco.get_mjcb_control() is None
