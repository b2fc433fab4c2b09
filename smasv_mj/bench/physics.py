"""``python -m smasv_mj.bench physics``: physics steps/s of the hull scene with the Fossen
callback, against the same scene stepped by MuJoCo without hydrodynamic forces, in one run.

The scene is the open-water hull with 24 rangefinders (3.5 nm) and a ring of cylinders
around it (9 by default, the RL task's count). Five figures, each the best of ``repeats``
rounds that take every way in turn (so a busy machine slows them alike):
``ShipPhysics.step()`` called once per physics step (what the IMO trials do) and
``mj_step(m, d, n)`` with the callback installed (the callback's own cost), each with the
compiled C kernel and with the Python callback, and bare ``mj_step`` with no callback and the
same sensors (MuJoCo alone; gravity off, so that without buoyancy the hull stays on the
waterline and the rays see the same scene).
"""

from __future__ import annotations

import json
import math
import os
import time

import mujoco

from smasv_mj.scene.hull import single_hull_scene_xml
from smasv_mj.units import deg_to_rad

TARGET_STEPS_PER_S = 30_000.0
"""Target with the hydrodynamics on (issue 2)."""


def bench_scene_xml(n_cylinders: int = 9, lidar: bool = True, dt_s: float = 0.05) -> str:
    """Open water, the hull ``own`` heading north, ``n_cylinders`` cylinders 1-5 km around it."""
    cyl = []
    for k in range(n_cylinders):
        bearing = 2.0 * math.pi * k / max(1, n_cylinders)
        dist = 1000.0 + 4000.0 * k / max(1, n_cylinders)
        x, y = dist * math.sin(bearing), dist * math.cos(bearing)
        cyl.append(
            f'<geom name="cyl_{k:02d}" type="cylinder" size="40 10" pos="{x:.3f} {y:.3f} 0" '
            'contype="1" conaffinity="0" rgba="0.8 0.4 0.1 1"/>'
        )
    return single_hull_scene_xml("own", lidar=lidar, timestep_s=dt_s, extra_worldbody="".join(cyl))


def _rates(ways: dict, n: int, repeats: int) -> dict:
    """Best steps/s of each way over ``repeats`` rounds, every round taking each way in turn;
    a way is ``(reset, run)``."""
    best = dict.fromkeys(ways, 0.0)
    for _ in range(repeats):
        for key, (reset, run) in ways.items():
            reset()
            t0 = time.perf_counter()
            run(n)
            best[key] = max(best[key], n / (time.perf_counter() - t0))
    return best


def measure(
    steps: int = 20_000,
    dt_s: float = 0.05,
    n_cylinders: int = 9,
    lidar: bool = True,
    repeats: int = 3,
) -> dict:
    """Steps/s of the ways of stepping the same scene (best of ``repeats`` rounds).

    ``hydro_*`` keys are the default backend (the C kernel where it builds, ``backend``
    says), ``python_*`` the Python callback."""
    from smasv_mj.sim import ShipPhysics

    xml = bench_scene_xml(n_cylinders, lidar, dt_s)
    physics = {
        "hydro": ShipPhysics.from_xml_string(xml),
        "python": ShipPhysics.from_xml_string(xml, hydro_backend="python"),
    }
    gravity_off = int(mujoco.mjtDisableBit.mjDSBL_GRAVITY)

    def reset_of(ph):
        def reset():
            with ph.reset_context():
                ph.set_pose("own", 0.0, 0.0, 0.0, ph.hull_parameters("own").service_speed_ms)
            ph.set_rudder_command("own", deg_to_rad(20.0))

        return reset

    def per_call(ph):
        def run(n):
            step = ph.step
            for _ in range(n):
                step()

        return reset_of(ph), run

    def batched(ph):
        m, d = ph.model.ptr, ph.data.ptr

        def run(n):
            with ph.hydro.installed():
                mujoco.mj_step(m, d, n)

        return reset_of(ph), run

    def bare(ph):
        m, d = ph.model.ptr, ph.data.ptr

        def run(n):
            m.opt.disableflags |= gravity_off
            try:
                mujoco.mj_step(m, d, n)
            finally:
                m.opt.disableflags &= ~gravity_off

        return reset_of(ph), run

    ways = {
        "hydro_step_per_call": per_call(physics["hydro"]),
        "python_step_per_call": per_call(physics["python"]),
        "hydro_mj_step_n": batched(physics["hydro"]),
        "python_mj_step_n": batched(physics["python"]),
        "mujoco_only": bare(physics["hydro"]),
    }
    rates = _rates(ways, steps, repeats)
    out = {
        "steps": steps,
        "dt_s": dt_s,
        "n_cylinders": n_cylinders,
        "lidar_beams": 24 if lidar else 0,
        "backend": physics["hydro"].hydro.backend,
        "load_average_1min": os.getloadavg()[0],
        "cpus": os.cpu_count(),
    }
    out.update({f"{key}_steps_per_s": v for key, v in rates.items()})
    out["warnings"] = int(sum(int(sum(ph.data.warning.number)) for ph in physics.values()))
    raw = out["mujoco_only_steps_per_s"]
    out["ratio_hydro_over_mujoco"] = out["hydro_step_per_call_steps_per_s"] / raw
    out["ratio_python_over_mujoco"] = out["python_step_per_call_steps_per_s"] / raw
    out["target_steps_per_s"] = TARGET_STEPS_PER_S
    out["meets_target"] = out["hydro_step_per_call_steps_per_s"] >= TARGET_STEPS_PER_S
    return out


def add_arguments(parser) -> None:
    """Flags of ``python -m smasv_mj.bench physics``."""
    parser.add_argument("--steps", type=int, default=20_000, help="physics steps per measurement")
    parser.add_argument("--dt", type=float, default=0.05, help="physics step, s")
    parser.add_argument("--cylinders", type=int, default=9, help="cylinders in the scene")
    parser.add_argument("--no-lidar", action="store_true", help="compile the 24 rangefinders out")
    parser.add_argument("--repeats", type=int, default=3, help="best of this many runs")
    parser.add_argument("--json", action="store_true", help="print one JSON object")


def main(args) -> int:
    """Run the benchmark and print figures and ratio side by side."""
    r = measure(args.steps, args.dt, args.cylinders, not args.no_lidar, args.repeats)
    if args.json:
        print(json.dumps(r))
        return 0
    print(
        f"physics: hull + {r['n_cylinders']} cylinders + {r['lidar_beams']} rays, "
        f"dt {r['dt_s']} s, {r['steps']} steps, best of {args.repeats}; "
        f"cpus={r['cpus']} load average (1 min) {r['load_average_1min']:.2f}"
    )
    print(f"  hydrodynamics backend: {r['backend']}")
    raw = r["mujoco_only_steps_per_s"]
    rows = (
        ("ShipPhysics.step(), C kernel", r["hydro_step_per_call_steps_per_s"]),
        ("ShipPhysics.step(), Python callback", r["python_step_per_call_steps_per_s"]),
        ("mj_step(n), C kernel", r["hydro_mj_step_n_steps_per_s"]),
        ("mj_step(n), Python callback", r["python_mj_step_n_steps_per_s"]),
        ("mj_step(n), no callback (MuJoCo alone)", raw),
    )
    if not r["backend"].startswith("C kernel"):
        rows = ((label.replace("C kernel", "default"), v) for label, v in rows)
    for label, value in rows:
        print(f"  {label:40s}: {value:10.0f} steps/s  {value / raw:6.3f}x MuJoCo alone")
    verdict = "meets" if r["meets_target"] else "BELOW"
    print(f"  target {r['target_steps_per_s']:.0f} steps/s with hydrodynamics: {verdict}")
    return 0
