"""Plots with matplotlib's Agg backend (no display, no GL): the paper's figures for one episode
and for training.

* :func:`plot_track` - the track on the rasterised chart (the paper's Fig. 14): planned A*
  route in red with its waypoints, sailed track in blue, unknown obstacles, charted hazards,
  start and goal; other ships' tracks in their own colours.
* :func:`plot_rudder` - rudder angle (and command) over time (Figs. 15 and 17).
* :func:`plot_distances` - distance to the nearest obstacle (cylinder, land) and ship over
  time, against the episode's safe distance S1 (the paper's 0.5 nm).
* :func:`plot_episode` - the three in one figure (what ``evaluate`` writes per episode).
* :func:`plot_training_curves` - average return (and success rate) over training (Fig. 12),
  from run folders (TensorBoard event files in ``tb/``, else ``episodes.csv``) or the
  ``curves.csv`` that ``python -m smasv_mj.compare`` writes.

Every function writes a PNG of exactly ``size_px`` pixels (``dpi`` 100, no tight bounding box)
and returns its path.
"""

from __future__ import annotations

import csv
import math
from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402
from matplotlib.colors import ListedColormap  # noqa: E402
from matplotlib.patches import Circle  # noqa: E402

from smasv_mj.tasks.reward import RewardWeights  # noqa: E402
from smasv_mj.units import NAUTICAL_MILE_M  # noqa: E402

DPI = 100
CHART_CMAP = ListedColormap([(0.80, 0.89, 0.96), (0.86, 0.80, 0.62)])  # water, land
SHIP_COLOURS = ("tab:blue", "tab:purple", "tab:green", "tab:orange", "tab:brown", "tab:pink")


def _fig(size_px):
    w, h = size_px
    return plt.figure(figsize=(w / DPI, h / DPI), dpi=DPI)


def _save(fig, path) -> Path:
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(path, dpi=DPI)
    plt.close(fig)
    return path


def _view(rec, zoom: str = "route", margin_frac: float = 0.15, min_margin_m: float = 2000.0):
    """(x0, x1, y0, y1) in metres, clipped to the chart, around: ``route`` the own ship's
    route and every sailed track; ``tracks`` the sailed tracks only (encounters)."""
    pts = [rec.xy(n)[rec.sailing_or_last(n)] for n in rec.ships]
    if zoom == "route":
        pts.append(rec.route_xy)
    allp = np.vstack([p for p in pts if len(p)])
    lo, hi = allp.min(axis=0), allp.max(axis=0)
    span = float(max(hi - lo))
    m = max(margin_frac * span, min_margin_m)
    x0, x1, y0, y1 = lo[0] - m, hi[0] + m, lo[1] - m, hi[1] + m
    if rec.chart is not None:
        cx0, cy0, cx1, cy1 = rec.chart.bounds_xy
        x0, x1, y0, y1 = max(x0, cx0), min(x1, cx1), max(y0, cy0), min(y1, cy1)
    return x0, x1, y0, y1


def draw_track(ax, rec, *, zoom: str = "route") -> None:
    """Draw the chart, routes, tracks, obstacles, start and goal of ``rec`` on ``ax`` (km)."""
    km = 1e-3
    chart = rec.chart
    if chart is not None:
        x0, y0, x1, y1 = chart.bounds_xy
        ax.imshow(
            (np.asarray(chart.grid) != 0).astype(np.uint8),
            origin="lower",
            extent=(x0 * km, x1 * km, y0 * km, y1 * km),
            cmap=CHART_CMAP,
            vmin=0,
            vmax=1,
            interpolation="nearest",
        )
    for x, y, r in rec.cylinders:
        unknown = any(np.allclose((x, y, r), u) for u in rec.unknown_obstacles)
        ax.add_patch(
            Circle(
                (x * km, y * km),
                r * km,
                facecolor="tab:orange" if unknown else "0.45",
                edgecolor="k",
                lw=0.6,
                hatch="//" if unknown else None,
                zorder=3,
                label=None,
            )
        )
    if len(rec.unknown_obstacles):
        # A marker too, so an obstacle of 100 m stays visible on a 100 km chart.
        u = rec.unknown_obstacles
        ax.plot(
            u[:, 0] * km,
            u[:, 1] * km,
            "o",
            color="tab:orange",
            mec="k",
            ms=5,
            zorder=3,
            label="unknown obstacle",
        )
    route = rec.route_xy
    ax.plot(
        route[:, 0] * km, route[:, 1] * km, "-", color="red", lw=1.4, label="planned (A*)", zorder=4
    )
    ax.plot(
        route[1:-1, 0] * km,
        route[1:-1, 1] * km,
        "o",
        color="red",
        ms=3.5,
        mfc="white",
        zorder=5,
        label="waypoints",
    )
    for k, name in enumerate(rec.ships):
        xy = rec.xy(name)[rec.sailing_or_last(name)]
        colour = SHIP_COLOURS[k % len(SHIP_COLOURS)]
        label = "sailed (own)" if name == "own" else f"{name}"
        if name != "own":
            r = rec.routes_xy.get(name)
            if r is not None:
                ax.plot(r[:, 0] * km, r[:, 1] * km, ":", color=colour, lw=0.9, zorder=4)
        ax.plot(xy[:, 0] * km, xy[:, 1] * km, "-", color=colour, lw=1.6, label=label, zorder=6)
        ax.plot(xy[-1, 0] * km, xy[-1, 1] * km, "s", color=colour, ms=4, zorder=7)
    ax.plot(
        route[0, 0] * km,
        route[0, 1] * km,
        "^",
        color="tab:green",
        mec="k",
        ms=9,
        label="start",
        zorder=8,
    )
    ax.plot(
        route[-1, 0] * km,
        route[-1, 1] * km,
        "*",
        color="gold",
        mec="k",
        ms=14,
        label="goal",
        zorder=8,
    )
    if zoom in ("route", "tracks"):
        x0, x1, y0, y1 = _view(rec, zoom)
        ax.set_xlim(x0 * km, x1 * km)
        ax.set_ylim(y0 * km, y1 * km)
    ax.set_aspect("equal")
    ax.set_xlabel("east, km")
    ax.set_ylabel("north, km")
    ax.set_title(f"{rec.task}: {rec.policy}, {rec.outcome} ({rec.ended_by})", fontsize=10)
    ax.legend(loc="upper center", bbox_to_anchor=(0.5, -0.1), ncol=4, fontsize=7, framealpha=0.85)


def draw_rudder(ax, rec) -> None:
    t_min = rec.t_s / 60.0
    ax.plot(t_min, np.degrees(rec.rudder_rad), color="tab:blue", lw=1.2, label="rudder angle")
    ax.plot(
        t_min,
        np.degrees(rec.rudder_command_rad),
        color="tab:red",
        lw=0.8,
        alpha=0.7,
        label="command",
    )
    ax.axhline(0.0, color="k", lw=0.5)
    ax.set_ylim(-22, 22)
    ax.set_xlabel("time, min")
    ax.set_ylabel("rudder, deg (+ starboard)")
    ax.grid(alpha=0.3)
    ax.legend(loc="upper right", fontsize=7)


def draw_distances(ax, rec) -> None:
    t_min = rec.t_s / 60.0
    nm = 1.0 / NAUTICAL_MILE_M
    for d, label, colour in (
        (rec.d_cylinder_m, "nearest obstacle (edge)", "tab:orange"),
        (rec.d_land_m, "nearest land / charted (raster)", "tab:brown"),
        (rec.d_ship_m, "nearest ship", "tab:purple"),
    ):
        if np.any(np.isfinite(d)):
            ax.plot(
                t_min, np.where(np.isfinite(d), d * nm, np.nan), lw=1.2, color=colour, label=label
            )
    # The episode's own S1 where the record has it, else the paper's; the radar radius the
    # paper's (the reward's defaults, Table 3).
    paper = RewardWeights()
    s1 = getattr(rec, "safe_distance_m", math.nan)
    s1_nm = (s1 if math.isfinite(s1) else paper.safe_distance_m) * nm
    ax.axhline(s1_nm, color="red", ls="--", lw=0.9, label=f"safe distance {s1_nm:g} nm")
    ax.set_ylim(0.0, 2.0 * paper.radar_radius_m * nm)
    ax.set_xlabel("time, min")
    ax.set_ylabel("distance, nm")
    ax.grid(alpha=0.3)
    ax.legend(loc="upper right", fontsize=7)


def plot_track(rec, path, *, size_px=(800, 700), zoom: str = "route") -> Path:
    """The track on the rasterised chart (Fig. 14). ``zoom``: ``route`` (the own ship's
    route and the tracks), ``tracks`` (the sailed tracks: encounters) or ``chart``."""
    fig = _fig(size_px)
    ax = fig.add_axes((0.1, 0.17, 0.86, 0.77))
    draw_track(ax, rec, zoom=zoom)
    return _save(fig, path)


def _time_series(draw, what: str, rec, path, size_px) -> Path:
    fig = _fig(size_px)
    ax = fig.add_axes((0.1, 0.17, 0.86, 0.75))
    draw(ax, rec)
    ax.set_title(f"{rec.task}: {what}", fontsize=10)
    return _save(fig, path)


def plot_rudder(rec, path, *, size_px=(800, 300)) -> Path:
    """Rudder angle and command over time (Figs. 15/17)."""
    return _time_series(draw_rudder, "rudder", rec, path, size_px)


def plot_distances(rec, path, *, size_px=(800, 300)) -> Path:
    """Distance to the nearest obstacle, land and ship over time."""
    return _time_series(draw_distances, "clearance", rec, path, size_px)


def plot_episode(rec, path, *, size_px=(1200, 600), zoom: str = "route") -> Path:
    """Track (left), rudder and distances (right) of one episode in one figure."""
    fig = _fig(size_px)
    ax_t = fig.add_axes((0.06, 0.17, 0.44, 0.76))
    ax_r = fig.add_axes((0.57, 0.57, 0.41, 0.36))
    ax_d = fig.add_axes((0.57, 0.08, 0.41, 0.36))
    draw_track(ax_t, rec, zoom=zoom)
    draw_rudder(ax_r, rec)
    draw_distances(ax_d, rec)
    return _save(fig, path)


# --------------------------------------------------------------------------- training curves
def read_run_curves(run_dir) -> dict[str, tuple[np.ndarray, np.ndarray]]:
    """``{tag: (steps, values)}`` of a training run: TensorBoard scalars ``charts/…`` and
    ``eval/…`` from ``run_dir/tb``, or, without event files, ``episodes.csv``."""
    run_dir = Path(run_dir)
    tb = run_dir / "tb"
    out: dict[str, tuple[np.ndarray, np.ndarray]] = {}
    if tb.is_dir() and any(tb.glob("events.out.tfevents.*")):
        from tensorboard.backend.event_processing.event_accumulator import EventAccumulator

        acc = EventAccumulator(str(tb), size_guidance={"scalars": 0})
        acc.Reload()
        for tag in acc.Tags().get("scalars", []):
            ev = acc.Scalars(tag)
            out[tag] = (np.array([e.step for e in ev], float), np.array([e.value for e in ev]))
    if "charts/episodic_return" not in out and (run_dir / "episodes.csv").exists():
        with open(run_dir / "episodes.csv", newline="") as fh:
            rows = list(csv.DictReader(fh))
        if rows:
            steps = np.array([float(r["global_step"]) for r in rows])
            out["charts/episodic_return"] = (steps, np.array([float(r["return"]) for r in rows]))
            if "success" in rows[0]:
                out["charts/success"] = (steps, np.array([float(r["success"]) for r in rows]))
    if not out:
        raise FileNotFoundError(f"{run_dir}: no TensorBoard events in tb/ and no episodes.csv")
    return out


def read_compare_csv(path) -> dict[str, tuple[np.ndarray, np.ndarray, np.ndarray]]:
    """``{algo: (episode, mean, std)}`` from ``python -m smasv_mj.compare``'s curves.csv."""
    with open(path, newline="") as fh:
        rows = list(csv.DictReader(fh))
    if not rows:
        raise ValueError(f"{path}: empty curves file")
    algos = [c[: -len("_mean")] for c in rows[0] if c.endswith("_mean")]
    out = {}
    for a in algos:
        ep, m, s = [], [], []
        for r in rows:
            if r[f"{a}_mean"] != "":
                ep.append(float(r["episode"]))
                m.append(float(r[f"{a}_mean"]))
                s.append(float(r[f"{a}_std"]))
        out[a] = (np.array(ep), np.array(m), np.array(s))
    return out


def _moving(x, w):
    if w <= 1 or len(x) < 2:
        return np.asarray(x, float)
    c = np.cumsum(np.insert(np.asarray(x, float), 0, 0.0))
    n = np.arange(1, len(x) + 1)
    lo = np.maximum(n - w, 0)
    return (c[n] - c[lo]) / (n - lo)


def plot_training_curves(sources, path, *, window: int = 20, size_px=(900, 500)) -> Path:
    """Average return over training (Fig. 12) from run folders or a compare ``curves.csv``.

    Args:
        sources: one path or a list: run folders (labelled by folder name) and/or
            ``curves.csv`` files (one line per algorithm, mean ± std over seeds).
        window: trailing moving-average window for run folders, episodes.
    """
    if isinstance(sources, (str, Path)):
        sources = [sources]
    fig = _fig(size_px)
    ax = fig.add_axes((0.12, 0.12, 0.85, 0.8))
    xlabel = "environment step"
    for src in map(Path, sources):
        if src.is_file() and src.suffix == ".csv":
            for algo, (ep, m, s) in read_compare_csv(src).items():
                ax.plot(ep, m, lw=1.5, label=algo)
                ax.fill_between(ep, m - s, m + s, alpha=0.2)
            xlabel = "episode"
        else:
            curves = read_run_curves(src)
            steps, ret = curves["charts/episodic_return"]
            ax.plot(steps, _moving(ret, window), lw=1.5, label=f"{src.name}")
    ax.set_xlabel(xlabel)
    ax.set_ylabel(f"average return ({window}-episode moving mean)")
    ax.set_title("training curves", fontsize=10)
    ax.grid(alpha=0.3)
    ax.legend(fontsize=8)
    return _save(fig, path)
