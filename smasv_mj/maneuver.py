"""Manoeuvring trials of the SMASV in MuJoCo, judged by IMO MSC.137(76).

``python -m smasv_mj.maneuver turning-circle|zigzag|initial-turning [--json]``

Every trial starts on a steady straight course at the service speed (12 kn) with the rudder
amidships, then executes the rudder at t = 0. The figures come from
:mod:`smasv_mj.hydro.imo`; the track plot goes under ``renders/``.
"""

from __future__ import annotations

import argparse
import json
import math
import sys
import textwrap
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from smasv_mj.cli import command_line
from smasv_mj.hydro import HullParameters, imo, paper_hull
from smasv_mj.scene.hull import single_hull_scene_xml
from smasv_mj.units import deg_to_rad, ms_to_kn, rad_to_deg

DEFAULT_DT_S = 0.05
"""Physics step of the trials, s (the convergence test in tests/test_sim_convergence.py)."""
RENDERS_DIR = Path("renders")


@dataclass
class Trial:
    """The outcome of one trial: figures and the full-rate track."""

    kind: str
    params: HullParameters
    figures: dict
    track: np.ndarray
    """Rows ``[t_s, north_m, east_m, psi_rad, delta_rad, u_ms, command_rad]`` at every physics
    step (the command is the one applied during the step that follows the row)."""
    extra_tracks: dict = field(default_factory=dict)


def make_physics(params: HullParameters | None = None, dt_s: float = DEFAULT_DT_S):
    """An open-water ShipPhysics with one hull ``own`` (no lidar: trials don't need it).

    Manoeuvring trials (IMO MSC.137(76)) are run at a fixed engine setting: the speed
    controller is switched off (``speed_gain_per_s = 0``), so the thrust stays at the steady
    thrust of the approach speed and the ship loses speed in the turn as on a real trial.
    """
    from smasv_mj.sim import ShipPhysics

    physics = ShipPhysics.from_xml_string(
        single_hull_scene_xml("own", lidar=False, timestep_s=dt_s)
    )
    physics.set_hull_parameters((params or paper_hull()).replace(speed_gain_per_s=0.0))
    return physics


def simulate(
    physics, policy, duration_s: float, heading_rad: float = 0.0, name: str = "own"
) -> np.ndarray:
    """Run ``policy(t, dpsi, delta) -> command`` from a steady approach; return the track.

    ``dpsi`` is the unwrapped heading change since the execute (rad, + to starboard).
    """
    params = physics.hull_parameters(name)
    with physics.reset_context():
        physics.set_pose(name, 0.0, 0.0, heading_rad, params.service_speed_ms)
    dt = physics.model.opt.timestep
    n = int(round(duration_s / dt))
    track = np.empty((n + 1, 7))
    psi_prev = heading_rad
    dpsi = 0.0
    for k in range(n + 1):
        t = k * dt
        north, east, psi = physics.eta(name)
        dpsi += (psi - psi_prev + math.pi) % (2.0 * math.pi) - math.pi
        psi_prev = psi
        delta = physics.rudder_angle(name)
        command = policy(t, dpsi, delta) if k < n else float("nan")
        track[k] = (t, north, east, heading_rad + dpsi, delta, physics.nu(name)[0], command)
        if k == n:
            break
        physics.set_rudder_command(name, command)
        physics.step()
    return track


def _constant_rudder_trial(
    params, rudder_deg, dt_s, duration_s, heading_rad, physics
) -> tuple[HullParameters, np.ndarray]:
    """(hull parameters, track) of a trial that holds ``rudder_deg`` from the execute on."""
    physics = physics or make_physics(params, dt_s)
    cmd = deg_to_rad(rudder_deg)
    track = simulate(physics, lambda t, dpsi, delta: cmd, duration_s, heading_rad)
    return physics.hull_parameters("own"), track


def turning_circle(
    params: HullParameters | None = None,
    rudder_deg: float = 35.0,
    *,
    dt_s: float = DEFAULT_DT_S,
    duration_s: float = 900.0,
    heading_rad: float = 0.0,
    physics=None,
) -> Trial:
    """Turning circle with ``rudder_deg`` (+ starboard, - port)."""
    p, tr = _constant_rudder_trial(params, rudder_deg, dt_s, duration_s, heading_rad, physics)
    figs = imo.turning_figures(tr[:, :5], p.length_m)
    figs["steady_speed_kn"] = ms_to_kn(float(np.mean(tr[-200:, 5])))
    figs["speed_loss_pct"] = 100.0 * (1.0 - float(np.mean(tr[-200:, 5])) / p.service_speed_ms)
    return Trial("turning-circle", p, figs, tr)


def zigzag(
    params: HullParameters | None = None,
    angle_deg: float = 10.0,
    *,
    rudder_deg: float | None = None,
    dt_s: float = DEFAULT_DT_S,
    duration_s: float = 600.0,
    heading_rad: float = 0.0,
    physics=None,
) -> Trial:
    """Zig-zag ``rudder_deg``/``angle_deg`` (IMO 10/10 or 20/20), starting to starboard."""
    physics = physics or make_physics(params, dt_s)
    p = physics.hull_parameters("own")
    switch = deg_to_rad(angle_deg)
    rudder = deg_to_rad(angle_deg if rudder_deg is None else rudder_deg)
    state = {"sign": 1.0}

    def policy(t, dpsi, delta):
        if state["sign"] > 0 and dpsi >= switch:
            state["sign"] = -1.0
        elif state["sign"] < 0 and dpsi <= -switch:
            state["sign"] = 1.0
        return state["sign"] * rudder

    tr = simulate(physics, policy, duration_s, heading_rad)
    figs = imo.zigzag_figures(tr[:, :5], switch)
    lim1, lim2 = imo.overshoot_limits_deg(angle_deg, p.length_m, p.service_speed_ms)
    figs["first_overshoot_limit_deg"] = lim1
    figs["second_overshoot_limit_deg"] = lim2
    ok = figs["first_overshoot_deg"] < lim1
    if lim2 is not None:
        ok = ok and figs["second_overshoot_deg"] < lim2
    figs["imo_pass"] = bool(ok)
    figs["length_over_speed_s"] = p.length_m / p.service_speed_ms
    return Trial("zigzag", p, figs, tr)


def initial_turning(
    params: HullParameters | None = None,
    rudder_deg: float = 10.0,
    *,
    dt_s: float = DEFAULT_DT_S,
    duration_s: float = 200.0,
    heading_rad: float = 0.0,
    physics=None,
) -> Trial:
    """Initial turning: 10 deg rudder, distance run until the heading changed 10 deg."""
    p, tr = _constant_rudder_trial(params, rudder_deg, dt_s, duration_s, heading_rad, physics)
    return Trial("initial-turning", p, imo.initial_turning_figures(tr[:, :5], p.length_m), tr)


def track_samples(track: np.ndarray, every_s: float = 1.0) -> list[list[float]]:
    """``[t_s, north_m, east_m, heading_deg]`` rows every ``every_s`` s, heading in [0, 360)."""
    dt = float(track[1, 0] - track[0, 0])
    step = max(1, int(round(every_s / dt)))
    rows = track[::step]
    if rows[-1, 0] != track[-1, 0]:
        rows = np.vstack([rows, track[-1]])
    return [
        [
            round(float(r[0]), 3),
            round(float(r[1]), 3),
            round(float(r[2]), 3),
            round(float(rad_to_deg(r[3]) % 360.0), 3),
        ]
        for r in rows
    ]


def _pyplot():
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    return plt


def _save(fig, path: Path) -> Path:
    path.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(path)
    _pyplot().close(fig)
    return path


def plot_track(trials: list[Trial], path: Path, title: str) -> Path:
    """Write a track plot (east right, north up, equal axes) to ``path``."""
    plt = _pyplot()
    fig, ax = plt.subplots(figsize=(6.4, 6.4), dpi=100)
    for tr in trials:
        t = tr.track
        ax.plot(t[:, 2], t[:, 1], lw=1.5, label=tr.figures.get("side", tr.kind))
        ax.plot(t[0, 2], t[0, 1], "ko", ms=3)
    ax.set_aspect("equal", adjustable="datalim")
    ax.set_xlabel("east (m)")
    ax.set_ylabel("north (m)")
    ax.set_title(title, fontsize=9)
    ax.grid(True, alpha=0.3)
    ax.legend(fontsize=8)
    return _save(fig, path)


def _heading_plot(trial: Trial, path: Path, title: str) -> Path:
    plt = _pyplot()
    t = trial.track
    fig, (ax0, ax1) = plt.subplots(
        1, 2, figsize=(10.0, 5.0), dpi=100, gridspec_kw={"width_ratios": [1, 2]}
    )
    ax0.plot(t[:, 2], t[:, 1])
    ax0.plot(t[0, 2], t[0, 1], "ko", ms=3)
    ax0.set_xlabel("east (m)")
    ax0.set_ylabel("north (m)")
    ax0.set_aspect("equal", adjustable="datalim")
    ax0.grid(True, alpha=0.3)
    ax1.plot(t[:, 0], np.degrees(t[:, 3] - t[0, 3]), label="heading change (deg)")
    ax1.plot(t[:, 0], np.degrees(t[:, 4]), label="rudder (deg)")
    ax1.set_xlabel("t (s)")
    ax1.legend(fontsize=8)
    ax1.grid(True, alpha=0.3)
    fig.suptitle(title, fontsize=9)
    fig.tight_layout()
    return _save(fig, path)


def _report(kind: str, trials: list[Trial], figures: dict, args) -> int:
    p = trials[0].params
    out = {
        "trial": kind,
        "ship_length_m": p.length_m,
        "service_speed_kn": ms_to_kn(p.service_speed_ms),
    }
    out.update(figures)
    out["track"] = track_samples(trials[0].track, args.sample_s)
    if len(trials) > 1:
        out["tracks"] = {
            tr.figures.get("side", str(i)): track_samples(tr.track, args.sample_s)
            for i, tr in enumerate(trials)
        }
    plot = None
    if not args.no_plot:
        path = Path(args.plot) if args.plot else RENDERS_DIR / f"maneuver_{kind}.png"
        shown = [
            f"{k.replace('_', ' ')} {v:.1f}"
            for k, v in figures.items()
            if isinstance(v, float) and k.endswith(("_m", "_deg")) and "limit" not in k
        ]
        verdict = "IMO pass" if figures["imo_pass"] else "IMO FAIL"
        title = textwrap.fill(f"{kind} ({verdict}): " + ", ".join(shown), 80)
        plot = str(
            plot_track(trials, path, title)
            if kind == "turning-circle"
            else _heading_plot(trials[0], path, title)
        )
    out["plot"] = plot
    if args.json:
        print(json.dumps(out))
    else:
        L = p.length_m
        print(
            f"{kind}  (L = {L:.0f} m, V = {ms_to_kn(p.service_speed_ms):.1f} kn, "
            f"dt = {args.dt:g} s)"
        )
        for k, v in figures.items():
            if isinstance(v, float):
                extra = f"  ({v / L:.2f} L)" if k.endswith("_m") else ""
                print(f"  {k:32s} {v:10.2f}{extra}")
            elif isinstance(v, (bool, str)):
                print(f"  {k:32s} {v}")
        print(f"  IMO MSC.137(76): {'PASS' if figures['imo_pass'] else 'FAIL'}")
        if plot:
            print(f"  track plot: {plot}")
    return 0


@command_line
def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(
        prog="python -m smasv_mj.maneuver", description=__doc__.splitlines()[0]
    )
    sub = parser.add_subparsers(dest="trial", required=True)
    common = argparse.ArgumentParser(add_help=False)
    common.add_argument("--json", action="store_true", help="print one JSON object")
    common.add_argument("--dt", type=float, default=DEFAULT_DT_S, help="physics step, s")
    common.add_argument("--duration-s", type=float, default=None, help="trial length, s")
    common.add_argument("--heading-deg", type=float, default=0.0, help="initial heading, deg")
    common.add_argument(
        "--plot", default=None, help="track PNG path (default renders/maneuver_<trial>.png)"
    )
    common.add_argument("--no-plot", action="store_true", help="do not write the PNG")
    common.add_argument(
        "--sample-s", type=float, default=1.0, help="track sample interval in the JSON, s"
    )
    tc = sub.add_parser(
        "turning-circle", parents=[common], help="35 deg turning circles to both sides"
    )
    tc.add_argument("--rudder-deg", type=float, default=35.0, help="rudder magnitude, deg")
    tc.add_argument("--side", choices=("both", "starboard", "port"), default="both")
    zz = sub.add_parser("zigzag", parents=[common], help="zig-zag test (10/10, 20/20)")
    zz.add_argument(
        "--angle-deg", type=float, default=10.0, help="rudder and heading-switch angle, deg"
    )
    it = sub.add_parser("initial-turning", parents=[common], help="10 deg rudder initial turning")
    it.add_argument("--rudder-deg", type=float, default=10.0)
    args = parser.parse_args(argv)
    if not (args.dt > 0 and math.isfinite(args.dt)):
        parser.error("--dt must be positive")
    params = paper_hull()
    kw = {"dt_s": args.dt, "heading_rad": deg_to_rad(args.heading_deg)}
    if args.duration_s is not None:
        kw["duration_s"] = args.duration_s
    if args.trial == "turning-circle":
        sides = {"both": (1.0, -1.0), "starboard": (1.0,), "port": (-1.0,)}[args.side]
        trials = [turning_circle(params, s * abs(args.rudder_deg), **kw) for s in sides]
        worst = {
            "advance_m": max(t.figures["advance_m"] for t in trials),
            "transfer_m": max(t.figures["transfer_m"] for t in trials),
            "tactical_diameter_m": max(t.figures["tactical_diameter_m"] for t in trials),
            "advance_limit_m": trials[0].figures["advance_limit_m"],
            "tactical_diameter_limit_m": trials[0].figures["tactical_diameter_limit_m"],
            "steady_speed_kn": min(t.figures["steady_speed_kn"] for t in trials),
            "speed_loss_pct": max(t.figures["speed_loss_pct"] for t in trials),
            "rudder_deg": abs(args.rudder_deg),
            "imo_pass": all(t.figures["imo_pass"] for t in trials),
        }
        worst["sides"] = {t.figures["side"]: t.figures for t in trials}
        return _report("turning-circle", trials, worst, args)
    if args.trial == "zigzag":
        trial = zigzag(params, args.angle_deg, **kw)
        return _report(
            f"zigzag-{args.angle_deg:g}",
            [trial],
            dict(trial.figures, angle_deg=args.angle_deg),
            args,
        )
    trial = initial_turning(params, args.rudder_deg, **kw)
    return _report(
        "initial-turning", [trial], dict(trial.figures, rudder_deg=args.rudder_deg), args
    )


if __name__ == "__main__":
    sys.exit(main())
