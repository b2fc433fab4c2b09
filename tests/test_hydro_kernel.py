"""The compiled hull-force callback: bit-identical to the Python one, isolated, optional."""

from __future__ import annotations

import ctypes
import gc
import json
import math
import os
import subprocess
import sys

import mujoco
import numpy as np
import pytest

from smasv_mj.hydro import paper_hull
from smasv_mj.scene.hull import single_hull_scene_xml
from smasv_mj.sim import HydroForces, ShipPhysics, kernel
from smasv_mj.tasks.physics import NavigationPhysics

P = paper_hull()
HAVE_KERNEL = kernel.load() is not None
needs_kernel = pytest.mark.skipif(not HAVE_KERNEL, reason=f"{kernel.unavailable_reason()}")

# Four hulls converging on a point with two cylinders between them: collisions happen.
SHIPS = (
    ("own", 0.0, -600.0, 0.0),
    ("ts01", 600.0, 0.0, 1.5 * math.pi),
    ("ts02", 0.0, 650.0, math.pi),
    ("ts03", -700.0, 0.0, 0.5 * math.pi),
)
CYLINDERS = (
    '<geom name="cyl_a" type="cylinder" size="30 10" pos="0 -250 0" contype="1" conaffinity="0"/>'
    '<geom name="cyl_b" type="cylinder" size="30 10" pos="250 0 0" contype="1" conaffinity="0"/>'
)


def _scene(physics_cls=ShipPhysics, backend="auto", lidar=True):
    xml = single_hull_scene_xml(
        ships=SHIPS, lidar=lidar, timestep_s=0.05, extra_worldbody=CYLINDERS
    )
    return physics_cls.from_xml_string(xml, hydro_backend=backend)


def _run_four_ships(backend: str, steps: int = 10_000, substeps: int = 10):
    """Rudder and speed commands changed every control step; returns the state history."""
    ph = _scene(backend=backend)
    rng = np.random.default_rng(7)
    for name, x, y, psi in SHIPS:
        ph.set_pose(name, x, y, psi, rng.uniform(3.0, 8.0))
    qpos, qvel, act, touched = [], [], [], []
    for _ in range(steps // substeps):
        for name in ph.ship_names():
            ph.set_rudder_command(name, rng.uniform(-0.7, 0.7))
            ph.set_speed_command(name, rng.uniform(0.0, 10.0))
        ph.hydro.clear_contacts()
        ph.step(substeps)
        qpos.append(ph.data.qpos.copy())
        qvel.append(ph.data.qvel.copy())
        act.append(ph.data.act.copy())
        touched.append([ph.hydro.touched(n) for n in ph.ship_names()])
    assert ph.hydro.last_backend.startswith("C kernel" if backend == "c" else "Python")
    return np.array(qpos), np.array(qvel), np.array(act), np.array(touched)


@needs_kernel
def test_ten_thousand_steps_of_four_ships_are_bit_identical_on_both_backends():
    c = _run_four_ships("c")
    py = _run_four_ships("python")
    for got, want in zip(c, py, strict=True):
        np.testing.assert_array_equal(got, want)
    # the run exercised what it claims: turning, speed changes, contacts, all finite
    qvel, touched = c[1], c[3]
    assert np.isfinite(c[0]).all() and np.abs(qvel[:, 5::6]).max() > 0.01
    assert touched.any() and not touched.all()


@needs_kernel
def test_forces_at_one_state_are_bit_identical():
    """The kernel writes the same qfrc_applied and the same rate commands as apply()."""
    out = {}
    for backend in ("c", "python"):
        ph = _scene(backend=backend, lidar=False)
        rng = np.random.default_rng(3)
        for name, x, y, psi in SHIPS:
            ph.set_pose(name, x, y, psi + rng.normal(), rng.uniform(0.0, 9.0))
            ph.set_rudder_command(name, rng.uniform(-0.6, 0.6))
            ph.set_speed_command(name, rng.uniform(0.0, 11.0))
        ph.data.qvel[:] += rng.normal(size=ph.model.nv) * 0.1
        ph.data.act[:] += rng.normal(size=ph.model.na) * 0.05
        with ph.hydro.installed():
            mujoco.mj_forward(ph.model.ptr, ph.data.ptr)
        out[backend] = (ph.data.qfrc_applied.copy(), ph.data.ctrl.copy())
    np.testing.assert_array_equal(out["c"][0], out["python"][0])
    np.testing.assert_array_equal(out["c"][1], out["python"][1])
    assert np.abs(out["c"][0]).max() > 0.0


@needs_kernel
def test_contact_flags_match_a_check_after_every_physics_step():
    """The flag the kernel sets is what reading d.contact after each mj_step gives."""
    ph = _scene(NavigationPhysics, backend="c")
    for name, x, y, psi in SHIPS:
        ph.set_pose(name, x, y, psi, 8.0)
    hull_body = {n: ph.model.ptr.body(f"{n}/hull").id for n in ph.ship_names()}
    seen_any = False
    for _ in range(300):
        after = set()

        def record(d, after=after):
            bodies = ph.model.ptr.geom_bodyid
            for c in range(d.ncon):
                for g in d.contact.geom[c]:
                    after.add(int(bodies[g]))

        ph.hydro.clear_contacts()
        ShipPhysics.step(ph, 10, after_each=record)
        for name, body in hull_body.items():
            assert ph.hydro.touched(name) == (body in after)
        seen_any |= bool(after)
    assert seen_any


@needs_kernel
def test_two_physics_objects_sharing_a_model_keep_their_own_parameters():
    base = _scene(lidar=False)
    slow = base.copy(share_model=True)
    slow.set_hull_parameters(P.replace(N_r=P.N_r * 3.0))
    assert slow.model.ptr is base.model.ptr
    ref_base, ref_slow = _scene(lidar=False), _scene(lidar=False)
    ref_slow.set_hull_parameters(P.replace(N_r=P.N_r * 3.0))
    for ph in (base, slow, ref_base, ref_slow):
        ph.set_pose("own", 0, -600, 0, 7.0)
        ph.set_rudder_command("own", 0.5)
    for _ in range(20):  # interleaved: each step re-points the kernel at its own hull table
        base.step(10)
        slow.step(10)
    ref_base.step(200)
    ref_slow.step(200)
    np.testing.assert_array_equal(base.get_state(), ref_base.get_state())
    np.testing.assert_array_equal(slow.get_state(), ref_slow.get_state())
    assert not np.array_equal(base.get_state(), slow.get_state())


@needs_kernel
def test_kernel_acts_only_on_registered_models_and_chains_to_a_previous_c_callback():
    ph = _scene(lidar=False)
    other = mujoco.MjModel.from_xml_string(
        '<mujoco><worldbody><body><freejoint/><geom size="1" mass="1"/></body></worldbody></mujoco>'
    )
    od = mujoco.MjData(other)
    seen = []
    foreign = kernel.CALLBACK_TYPE(lambda m, d: seen.append(m))
    mujoco.set_mjcb_control(foreign)
    try:
        with ph.hydro.installed():
            assert mujoco.get_mjcb_control() is kernel.callback()
            mujoco.mj_step(other, od, 20)  # not ours: handed to the foreign C callback
            mujoco.mj_step(ph.model.ptr, ph.data.ptr, 5)  # ours: not handed over
        assert ph.hydro.last_backend == "C kernel"
        assert mujoco.get_mjcb_control() is foreign
        assert seen == [other._address] * 20
        assert not od.qfrc_applied.any()
        # the kernel forgot the foreign callback with the block
        mujoco.set_mjcb_control(kernel.callback())
        mujoco.mj_step(other, od, 3)
        assert len(seen) == 20
    finally:
        mujoco.set_mjcb_control(None)


@needs_kernel
def test_over_a_python_callback_the_python_backend_runs_with_the_same_numbers():
    ref = _scene(lidar=False)
    ph = _scene(lidar=False)
    for p in (ph, ref):
        p.set_pose("own", 0, -600, 0, 7.0)
        p.set_rudder_command("own", -0.4)
    calls = []
    previous = lambda m, d: calls.append(m)  # noqa: E731
    mujoco.set_mjcb_control(previous)
    try:
        ph.step(50)
        assert ph.hydro.last_backend.startswith("Python (a Python mjcb_control")
        assert mujoco.get_mjcb_control() is previous
    finally:
        mujoco.set_mjcb_control(None)
    ref.step(50)
    assert ref.hydro.last_backend == "C kernel"
    assert calls == []  # only our own model was stepped
    np.testing.assert_array_equal(ph.get_state(), ref.get_state())


@needs_kernel
def test_a_collected_physics_leaves_the_kernel_table():
    lib = kernel.load()
    before = lib.smasv_hydro_registered()
    ph = _scene(lidar=False)
    ph.step(1)
    assert lib.smasv_hydro_registered() == before + 1
    del ph
    gc.collect()
    assert lib.smasv_hydro_registered() == before


def test_python_backend_is_selectable_and_named():
    ph = _scene(backend="python", lidar=False)
    assert ph.hydro.backend.startswith("Python")
    ph.step(3)
    assert ph.hydro.last_backend.startswith("Python")
    with pytest.raises(ValueError, match="backend"):
        HydroForces(ph.model.ptr, backend="fortran")


def test_kernel_source_is_package_data():
    src = kernel.source()
    assert "void smasv_hydro_control(const mjModel *m, mjData *d)" in src
    assert f"#define SMASV_HYDRO_ABI {kernel.ABI}" in src


_PROBE = (
    "from smasv_mj.sim import ShipPhysics; from smasv_mj.scene.hull import single_hull_scene_xml;"
    "ph = ShipPhysics.from_xml_string(single_hull_scene_xml(lidar=False)); ph.step(2);"
    "print(ph.hydro.backend)"
)


@pytest.mark.parametrize(
    ("extra_env", "reason"),
    [({"CC": "/nonexistent/cc"}, "C kernel unavailable"), ({"SMASV_HYDRO_PURE": "1"}, "is set")],
)
def test_without_a_compiler_the_python_callback_runs_with_the_reason(tmp_path, extra_env, reason):
    env = {k: v for k, v in os.environ.items() if k != "SMASV_HYDRO_PURE"}
    env.update(XDG_CACHE_HOME=str(tmp_path), MUJOCO_GL="egl", **extra_env)
    res = subprocess.run(
        [sys.executable, "-c", _PROBE], env=env, capture_output=True, text=True, timeout=120
    )
    assert res.returncode == 0, res.stderr
    assert res.stdout.startswith("Python (") and reason in res.stdout
    # backend='c' refuses instead of falling back
    res = subprocess.run(
        [sys.executable, "-c", _PROBE.replace("lidar=False)", "lidar=False), hydro_backend='c'")],
        env=env,
        capture_output=True,
        text=True,
        timeout=120,
    )
    assert res.returncode != 0 and "backend='c'" in res.stderr


@needs_kernel
def test_turning_circle_figures_are_the_same_on_both_backends(tmp_path):
    cmd = [sys.executable, "-m", "smasv_mj.maneuver", "turning-circle", "--json", "--no-plot"]
    outs = {}
    for label, extra in (("c", {}), ("python", {"SMASV_HYDRO_PURE": "1"})):
        env = {k: v for k, v in os.environ.items() if k != "SMASV_HYDRO_PURE"}
        env.update(MUJOCO_GL="egl", **extra)
        res = subprocess.run(
            cmd, env=env, capture_output=True, text=True, timeout=600, cwd=tmp_path
        )
        assert res.returncode == 0, res.stderr
        outs[label] = json.loads(res.stdout)
    assert outs["c"] == outs["python"]
    assert outs["c"]["tactical_diameter_m"] > 0.0


def test_c_callback_pointer_helper():
    assert kernel.c_address(lambda m, d: None) is None
    thunk = kernel.CALLBACK_TYPE(lambda m, d: None)
    assert kernel.c_address(thunk) == ctypes.cast(thunk, ctypes.c_void_p).value
