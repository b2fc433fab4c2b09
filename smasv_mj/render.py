"""``python -m smasv_mj.render``: a headless video of one episode, and its plots.

    python -m smasv_mj.render env_train_fixed --policy autopilot --out renders/env_train.mp4
    python -m smasv_mj.render env3_colregs --policy pretrained --camera both --overlay-route \\
        --out renders/env3.mp4
    python -m smasv_mj.render scenarios/my_case.toml --policy runs/<run>/policy.pt --plots

TASK is any name of ``smasv_mj.ALL_TASKS`` or a scenario file. ``--policy`` takes
``pretrained`` (the shipped SAC policy), ``autopilot`` (the LOS route follower of
:mod:`smasv_mj.evaluation.autopilot_policy`), ``random`` or a policy/checkpoint path or run
folder. Target ships whose scenario says ``behaviour = "policy"`` run the same policy.

Cameras: ``top`` (whole chart), ``chase`` (behind the own ship), ``follow`` (straight down on
the own ship, the radar circle in view), ``both`` (top and chase side by side, so the video is
twice as wide). A frame is written after the reset and after every ``--frame-every`` control
steps (``auto``: about 600 frames for the whole route, a time-lapse for long routes).

The GL backend is chosen before anything imports MuJoCo's rendering (``--gl``: EGL by
default, OSMesa if EGL fails; see :mod:`smasv_mj.viz.gl`). ``--plots`` also writes the track
on the chart, the rudder angle and the distances next to the video (``NAME_track.png`` …).
"""

from __future__ import annotations

import argparse
import math
import sys
import time
from pathlib import Path

from smasv_mj.cli import command_line

CAMERA_CHOICES = ("top", "chase", "follow", "both")


def add_arguments(p: argparse.ArgumentParser) -> None:
    p.add_argument("task", help="task name (smasv_mj.ALL_TASKS) or a scenario .toml file")
    p.add_argument(
        "--policy",
        default="pretrained",
        help="pretrained | autopilot | random | PATH (policy.pt, checkpoint.pt or run folder)",
    )
    p.add_argument("--out", type=Path, help="video path (.mp4 or .gif); default renders/TASK.mp4")
    p.add_argument("--camera", choices=CAMERA_CHOICES, default="top")
    p.add_argument("--width", type=int, default=640)
    p.add_argument("--height", type=int, default=480)
    p.add_argument("--fps", type=int, default=20, help="frames per second of the video")
    p.add_argument("--max-steps", type=int, help="stop the episode after this many control steps")
    p.add_argument(
        "--frame-every",
        default="auto",
        help="control steps per frame, or auto (about 600 frames for the whole route)",
    )
    p.add_argument("--seed", type=int, default=0, help="episode seed (start, unknown obstacles)")
    p.add_argument("--overlay-route", action="store_true", help="planned route, sailed track")
    p.add_argument("--overlay-beams", action="store_true", help="the own ship's 24 lidar beams")
    p.add_argument("--plots", action="store_true", help="also write the track/rudder plots")
    p.add_argument("--snapshot", type=Path, help="also write the last frame as this PNG")
    p.add_argument(
        "--gl", default=None, help="auto | egl | osmesa | glfw (default $SMASV_MJ_GL or auto)"
    )
    p.add_argument("--quiet", action="store_true")


def _frame_every(arg: str, est_steps: int, max_steps: int | None) -> int:
    if arg == "auto":
        n = est_steps if max_steps is None else min(est_steps, max_steps)
        return max(1, math.ceil(n / 600))
    k = int(arg)
    if k < 1:
        raise ValueError(f"--frame-every must be >= 1 or auto, got {arg!r}")
    return k


def render_episode(args) -> dict:
    """Run and record one episode per ``args`` (see :func:`add_arguments`); returns a summary."""
    from smasv_mj.viz.gl import select_backend

    backend = select_backend(args.gl)  # before anything imports dm_control's rendering

    import imageio.v2 as imageio

    import smasv_mj
    from smasv_mj.evaluation import drive_targets_with, estimated_steps, policy_source, run_episode
    from smasv_mj.viz.renderer import EpisodeRenderer, Overlays, side_by_side

    for name, v in (("--width", args.width), ("--height", args.height)):
        if v < 16 or v % 2:
            raise ValueError(f"{name} must be an even number >= 16 (video encoders), got {v}")
    if args.fps < 1:
        raise ValueError(f"--fps must be >= 1, got {args.fps}")
    out = args.out or Path("renders") / f"{Path(args.task).stem}.mp4"
    out.parent.mkdir(parents=True, exist_ok=True)

    source = policy_source(args.policy, seed=args.seed)
    env = smasv_mj.load(args.task, seed=args.seed)
    taken = drive_targets_with(env, source)
    controller = source.make(env, "own")
    if str(args.frame_every) != "auto":
        _frame_every(str(args.frame_every), 1, None)  # fail early on a bad value

    cams = ("top", "chase") if args.camera == "both" else (args.camera,)
    renderers = [EpisodeRenderer(env.physics, c, args.width, args.height) for c in cams]
    track: list[tuple[float, float]] = []
    frames = {"n": 0, "render_s": 0.0, "every": 1}
    ext = out.suffix.lower()
    writer_kw = {"fps": args.fps}
    if ext == ".mp4":
        writer_kw.update(codec="libx264", quality=7, macro_block_size=2, pixelformat="yuv420p")
    writer = imageio.get_writer(str(out), **writer_kw)

    def on_step(k, env_):
        ph = env_.physics
        track.append(ph.position_xy("own"))
        if k == 0:  # after the reset: the episode's route (random on env_train) is known
            frames["every"] = _frame_every(
                str(args.frame_every), estimated_steps(env_), args.max_steps
            )
        if k % frames["every"]:
            return
        ov = Overlays(ships=True)
        if args.overlay_route:
            wps = env_.task.world.own.waypoints
            ov.route, ov.waypoints, ov.track = wps, wps, track
        ov.beams = args.overlay_beams
        t0 = time.perf_counter()
        imgs = [
            r.render(ov if r.camera != "chase" or args.overlay_route or ov.beams else None)
            for r in renderers
        ]
        frames["render_s"] += time.perf_counter() - t0
        frame = imgs[0] if len(imgs) == 1 else side_by_side(imgs)
        writer.append_data(frame)
        frames["n"] += 1
        frames["last"] = frame

    t0 = time.perf_counter()
    try:
        rec = run_episode(
            env,
            controller,
            task=Path(args.task).stem,
            seed=args.seed,
            policy_label=source.label,
            max_steps=args.max_steps,
            on_step=on_step,
        )
    finally:
        writer.close()
        for r in renderers:
            r.close()
    wall = time.perf_counter() - t0
    if args.snapshot is not None and "last" in frames:
        args.snapshot.parent.mkdir(parents=True, exist_ok=True)
        imageio.imwrite(str(args.snapshot), frames["last"])
    summary = rec.summary()
    summary.update(
        video=str(out),
        frames=frames["n"],
        frame_every=frames["every"],
        camera=args.camera,
        gl_backend=backend,
        render_fps=frames["n"] / frames["render_s"] if frames["render_s"] > 0 else None,
        wall_s=wall,
        policy_ships=["own", *taken],
    )
    if args.plots:
        from smasv_mj.viz import plots

        stem = out.with_suffix("")
        summary["plots"] = [
            str(plots.plot_track(rec, f"{stem}_track.png")),
            str(plots.plot_rudder(rec, f"{stem}_rudder.png")),
            str(plots.plot_distances(rec, f"{stem}_distances.png")),
        ]
    return summary


@command_line
def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(
        prog="python -m smasv_mj.render",
        description=__doc__,
        formatter_class=argparse.RawDescriptionHelpFormatter,
    )
    add_arguments(parser)
    args = parser.parse_args(argv)
    from smasv_mj.viz.gl import GLBackendError

    try:
        s = render_episode(args)
    except (GLBackendError, FileNotFoundError, ValueError) as exc:
        print(f"render: {exc}", file=sys.stderr)
        return 2
    if not args.quiet:
        fps = f"{s['render_fps']:.0f}" if s["render_fps"] else "-"
        print(
            f"{s['video']}: {s['frames']} frames ({s['camera']}, every {s['frame_every']} "
            f"step(s), {fps} frames/s rendering, {s['gl_backend']}); {s['task']} with "
            f"{s['policy']}: {s['outcome']} after {s['steps']} steps "
            f"({s['sim_time_s'] / 60:.1f} min), {s['wall_s']:.1f} s wall"
        )
        for p in s.get("plots", []):
            print(p)
        if args.snapshot is not None:
            print(args.snapshot)
    return 0


if __name__ == "__main__":
    sys.exit(main())
