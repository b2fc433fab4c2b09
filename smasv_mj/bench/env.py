"""``python -m smasv_mj.bench env``: control steps/s per task against the raw MuJoCo loop.

For each task, in one run: (a) the full dm_control environment stepped with random actions
(hydrodynamics callback, steering gear, lidar once per control step, reward terms, waypoint
switching, collision checks, episode resets included), with the compiled hull-force kernel
(the default) and with the Python callback; (b) the same compiled scene stepped by bare
``mujoco.mj_step`` for the same number of physics steps per control step, without the callback
and with the same sensors in every step — what MuJoCo alone costs — and, for reference, with the
rangefinders once per control step as the task runs them. The raw loops start from the
episode's first state with gravity off (no buoyancy without the callback: the hulls stay on
the waterline, the rays see the scene) and return to it every ``RAW_EPISODE_STEPS`` control
steps. Every round takes each way in turn; the best of ``--repeats`` rounds is printed.
Targets on ``env_train``: >= 3,000 control steps/s and >= 0.5x the raw loop (rays every step).
"""

from __future__ import annotations

import os
import time

import numpy as np

TARGET_STEPS_PER_S = 3000.0
TARGET_RATIO = 0.5
"""env_train control steps/s over the raw MuJoCo loop of the same scene (issue 13)."""
RAW_EPISODE_STEPS = 100
"""Control steps after which the raw loops return to the episode's first state."""


def add_arguments(parser) -> None:
    parser.add_argument(
        "--tasks",
        default="env_train,env_train_fixed,dover,chesapeake,env3_colregs",
        help="comma-separated task names (default: a training, a coastline, the ENC and a "
        "COLREG scenario task); 'all' for every registered task",
    )
    parser.add_argument("--steps", type=int, default=3000, help="control steps per task")
    parser.add_argument("--repeats", type=int, default=2, help="best of this many rounds")
    parser.add_argument("--seed", type=int, default=0)


def _env_rate(env, steps: int, seed: int) -> float:
    rng = np.random.default_rng(seed)
    actions = rng.uniform(-1.0, 1.0, size=(steps, 1))
    env.reset()
    t0, c0 = time.perf_counter(), time.process_time()
    for a in actions:
        if env.step(a).last():
            env.reset()
    return steps / (time.perf_counter() - t0), steps / (time.process_time() - c0)


def _raw_rate(env, steps: int, sensors_every_step: bool = True) -> float:
    import mujoco

    physics = env.physics
    m, d = physics.model.ptr, physics.data.ptr
    n_sub = int(round(env.control_timestep() / m.opt.timestep))
    env.reset()
    start = (d.qpos.copy(), d.qvel.copy(), d.act.copy(), d.time)
    gravity_off = int(mujoco.mjtDisableBit.mjDSBL_GRAVITY)
    sensor_off = int(mujoco.mjtDisableBit.mjDSBL_SENSOR)
    flags = m.opt.disableflags
    m.opt.disableflags = flags | gravity_off
    try:
        t0, c0 = time.perf_counter(), time.process_time()
        done = 0
        while done < steps:
            d.qpos[:], d.qvel[:], d.act[:] = start[:3]
            d.time = start[3]
            chunk = min(RAW_EPISODE_STEPS, steps - done)
            if sensors_every_step:
                mujoco.mj_step(m, d, chunk * n_sub)
            else:
                for _ in range(chunk):
                    m.opt.disableflags |= sensor_off
                    mujoco.mj_step(m, d, n_sub)
                    m.opt.disableflags &= ~sensor_off
                    mujoco.mj_fwdPosition(m, d)
                    mujoco.mj_sensorPos(m, d)
            done += chunk
        rate = steps / (time.perf_counter() - t0), steps / (time.process_time() - c0)
    finally:
        m.opt.disableflags = flags
    env.reset()
    return rate


def measure(name: str, steps: int, repeats: int, seed: int) -> dict:
    """Control steps/s of task ``name``: env with either backend, the raw loops."""
    import smasv_mj

    env = smasv_mj.load(name, seed=seed)
    physics = env.physics
    n_sub = int(round(env.control_timestep() / physics.model.opt.timestep))
    backend = physics.hydro.backend

    def with_backend(which):
        def run():
            physics.set_hydro_backend(which)
            try:
                return _env_rate(env, steps, seed)
            finally:
                physics.set_hydro_backend("auto")

        return run

    ways = {
        "env": lambda: _env_rate(env, steps, seed),
        "env_python": with_backend("python"),
        "raw": lambda: _raw_rate(env, steps, True),
        "raw_rays_per_control_step": lambda: _raw_rate(env, steps, False),
    }
    best = {}
    for _ in range(repeats):
        for key, run in ways.items():
            wall, cpu = run()
            best[key] = max(best.get(key, 0.0), wall)
            best[f"{key}_cpu"] = max(best.get(f"{key}_cpu", 0.0), cpu)
    return {"task": name, "substeps": n_sub, "backend": backend, **best}


def main(args) -> int:
    import smasv_mj

    names = list(smasv_mj.ALL_TASKS) if args.tasks == "all" else args.tasks.split(",")
    threads = os.environ.get("OMP_NUM_THREADS", "unset")
    load = os.getloadavg()[0]
    print(f"cpus={os.cpu_count()} OMP_NUM_THREADS={threads} load average (1 min) {load:.2f}")
    print(
        "control steps/s (wall clock), best of "
        f"{args.repeats}: env = the dm_control environment with the C kernel, env (Py) with "
        "the Python callback; raw = bare mj_step, no callback, rays every step (rays/ctrl: "
        "once per control step); env/raw CPU = the ratio in process CPU time (less sensitive "
        "to other processes on the cores)"
    )
    cols = ("env", "env (Py)", "raw", "rays/ctrl", "env/raw", "Py/raw", "env/raw CPU")
    print(f"{'task':18s} {'substeps':>8s}" + "".join(f" {c:>11s}" for c in cols))
    ok_rate = ok_ratio = True
    backend = None
    for name in names:
        r = measure(name, args.steps, args.repeats, args.seed)
        backend = r["backend"]
        raw = r["raw"]
        cells = (
            f"{r['env']:11,.0f}",
            f"{r['env_python']:11,.0f}",
            f"{raw:11,.0f}",
            f"{r['raw_rays_per_control_step']:11,.0f}",
            f"{r['env'] / raw:11.2f}",
            f"{r['env_python'] / raw:11.2f}",
            f"{r['env_cpu'] / r['raw_cpu']:11.2f}",
        )
        print(f"{name:18s} {r['substeps']:8d} " + " ".join(cells))
        if name == "env_train":
            ok_rate = r["env"] >= TARGET_STEPS_PER_S
            ok_ratio = r["env"] / raw >= TARGET_RATIO
    print(f"hydrodynamics backend: {backend}; load average (1 min) now {os.getloadavg()[0]:.2f}")
    for label, ok in (
        (f">= {TARGET_STEPS_PER_S:,.0f} control steps/s on env_train", ok_rate),
        (f">= {TARGET_RATIO}x the raw loop on env_train", ok_ratio),
    ):
        print(f"target: {label} — {'meets' if ok else 'MISSES'} it")
    return 0
