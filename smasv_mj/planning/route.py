"""Route planning on a Chart: inflate by the safe distance -> A* -> line-of-sight pruning."""

from __future__ import annotations

from dataclasses import dataclass

import cv2
import numpy as np

from smasv_mj.planning.astar import SQRT2, astar
from smasv_mj.units import nm_to_m

DEFAULT_SAFE_DISTANCE_M = nm_to_m(0.5)
"""The paper's safe distance S1 = 0.5 nm (Table 3)."""


class PlanningError(ValueError):
    """No route: the message says whether the start, the goal, or connectivity failed."""


@dataclass
class Route:
    """A planned route.

    Attributes:
        waypoints: (n, 2) metres, world frame (x east, y north), start first, goal last.
        lonlat: (n, 2) (lon, lat) degrees where the chart is georeferenced, else None.
        length_m: length of the pruned polyline, metres.
        grid_cost_m: optimal 8-connected (octile) grid path cost, metres.
        cells: the A* cell path, (k, 2) (row, col).
        safe_distance_m: the inflation used.
        blocked: the grid the search ran on (inflated, with the inflation lifted around
            the start and the goal), uint8, 1 = blocked.
    """

    waypoints: np.ndarray
    lonlat: np.ndarray | None
    length_m: float
    grid_cost_m: float
    cells: np.ndarray
    safe_distance_m: float
    blocked: np.ndarray | None = None


def inflate(chart, safe_distance_m: float = DEFAULT_SAFE_DISTANCE_M) -> np.ndarray:
    """The planning grid: forbidden cells grown by the safe distance (uint8, 1 = blocked).

    A cell is blocked when its centre lies within ``safe_distance_m`` of a forbidden cell
    (distance transform to the nearest forbidden cell centre, minus half a cell to reach
    that cell's edge). A walled chart's edge counts as forbidden.
    """
    if not (np.isfinite(safe_distance_m) and safe_distance_m >= 0):
        raise PlanningError(f"safe distance must be >= 0 m, got {safe_distance_m!r}")
    grid = chart.grid
    if safe_distance_m == 0:
        return grid.copy()
    pad = 1 if chart.walled else 0
    free = np.pad(grid == 0, pad, constant_values=False).astype(np.uint8)
    if free.all():
        return grid.copy()
    dist = cv2.distanceTransform(free, cv2.DIST_L2, cv2.DIST_MASK_PRECISE)
    if pad:
        dist = dist[1:-1, 1:-1]
    blocked = (dist * chart.cell_m - 0.5 * chart.cell_m) < safe_distance_m
    return (blocked | (grid != 0)).astype(np.uint8)


def _segment_cells(p0, p1, origin, cell_m):
    """Every cell the segment p0-p1 passes through (exact grid traversal, vectorised)."""
    a = (np.asarray(p0, float) - origin) / cell_m
    b = (np.asarray(p1, float) - origin) / cell_m
    d = b - a
    ts = [np.array([0.0, 1.0])]
    for k in range(2):
        if abs(d[k]) > 1e-12:
            lo, hi = sorted((a[k], b[k]))
            lines = np.arange(np.floor(lo) + 1, np.ceil(hi))
            ts.append((lines - a[k]) / d[k])
    t = np.unique(np.clip(np.concatenate(ts), 0, 1))
    mid = (t[:-1] + t[1:]) / 2 if t.size > 1 else np.array([0.0])
    pts = a + mid[:, None] * d
    cells = np.floor(pts).astype(np.int64)
    ends = np.floor(np.vstack([a, b])).astype(np.int64)
    return np.vstack([cells, ends])[:, ::-1]  # (row, col)


def line_of_sight(blocked: np.ndarray, p0, p1, origin, cell_m) -> bool:
    """True when the segment p0-p1 (metres) touches no blocked cell and stays on the grid."""
    rc = _segment_cells(p0, p1, np.asarray(origin, float), cell_m)
    ny, nx = blocked.shape
    if (rc < 0).any() or (rc[:, 0] >= ny).any() or (rc[:, 1] >= nx).any():
        return False
    return not blocked[rc[:, 0], rc[:, 1]].any()


def prune(points: np.ndarray, blocked, origin, cell_m) -> np.ndarray:
    """Drop waypoints while every kept segment keeps line of sight; none left redundant."""
    pts = [np.asarray(p, float) for p in points]
    if len(pts) <= 2:
        return np.asarray(pts)
    keep = [0]
    i = 0
    while i < len(pts) - 1:
        j = i + 1
        while j + 1 < len(pts) and line_of_sight(blocked, pts[i], pts[j + 1], origin, cell_m):
            j += 1
        keep.append(j)
        i = j
    out = [pts[k] for k in keep]
    changed = True
    while changed and len(out) > 2:  # remove any waypoint whose neighbours see each other
        changed = False
        k = 1
        while k < len(out) - 1:
            if line_of_sight(blocked, out[k - 1], out[k + 1], origin, cell_m):
                del out[k]
                changed = True
            else:
                k += 1
    return np.asarray(out)


def _corners(cells: np.ndarray) -> np.ndarray:
    """Indices of the cell path where its direction changes (plus both ends)."""
    if len(cells) <= 2:
        return np.arange(len(cells))
    d = np.diff(cells, axis=0)
    turn = np.any(d[1:] != d[:-1], axis=1)
    return np.concatenate([[0], np.flatnonzero(turn) + 1, [len(cells) - 1]])


def plan_route(
    chart,
    start_xy=None,
    goal_xy=None,
    *,
    safe_distance_m: float = DEFAULT_SAFE_DISTANCE_M,
    inflated=None,
) -> Route:
    """Plan a route on a chart: safe-distance inflation, optimal A*, then pruning.

    Args:
        chart: a :class:`smasv_mj.chart.Chart`.
        start_xy, goal_xy: (x, y) metres; default the chart's ``default_start`` / ``_goal``.
        safe_distance_m: clearance from forbidden water and land (default 0.5 nm).
        inflated: a precomputed :func:`inflate` grid for this chart and distance.

    The start and goal must be on navigable water. A harbour berth is often nearer the
    coast than the safe distance, so the inflation is lifted within the safe distance of
    the start and the goal (never over forbidden cells): the route may leave and reach
    them, and keeps the full clearance everywhere else.

    Raises:
        PlanningError: start or goal off the chart, on land / forbidden water, or no route.
    """
    start_xy = chart.default_start if start_xy is None else start_xy
    goal_xy = chart.default_goal if goal_xy is None else goal_xy
    if start_xy is None or goal_xy is None:
        raise PlanningError(
            f"chart {chart.name!r} has no default start/goal: pass start_xy and goal_xy"
        )
    blocked = inflate(chart, safe_distance_m) if inflated is None else inflated.copy()
    ny, nx = chart.grid.shape
    ends = {}
    for label, p in (("start", start_xy), ("goal", goal_xy)):
        x, y = float(p[0]), float(p[1])
        r, c = (int(v) for v in chart.cell_of(x, y))
        if not (0 <= r < ny and 0 <= c < nx):
            raise PlanningError(
                f"{label} ({x:.0f}, {y:.0f}) m lies off the chart {chart.bounds_xy}"
            )
        if not chart.navigable_xy(x, y) or chart.grid[r, c]:
            raise PlanningError(f"{label} ({x:.0f}, {y:.0f}) m is on land or in forbidden water")
        ends[label] = (r, c)
        rad = int(np.ceil(safe_distance_m / chart.cell_m)) + 1
        r0, r1, c0, c1 = (
            max(r - rad, 0),
            min(r + rad + 1, ny),
            max(c - rad, 0),
            min(c + rad + 1, nx),
        )
        rr, cc = np.mgrid[r0:r1, c0:c1]
        near = np.hypot(rr - r, cc - c) * chart.cell_m <= safe_distance_m + chart.cell_m
        sub = blocked[r0:r1, c0:c1]
        sub[near] = chart.grid[r0:r1, c0:c1][near]
    res = astar(blocked, ends["start"], ends["goal"])
    if res is None:
        raise PlanningError(
            f"no route from start ({start_xy[0]:.0f}, {start_xy[1]:.0f}) to goal "
            f"({goal_xy[0]:.0f}, {goal_xy[1]:.0f}) m "
            f"keeping {safe_distance_m:.0f} m from land and forbidden water on {chart.name!r}"
        )
    cells = res.cells
    xs, ys = chart.cell_centre(cells[:, 0], cells[:, 1])
    pts = np.column_stack([xs, ys])
    corner_idx = _corners(cells)
    candidates = pts[corner_idx].copy()
    if len(candidates) == 1:  # start and goal share a cell: the route is the straight leg
        candidates = np.vstack([candidates, candidates])
    candidates[0] = start_xy
    candidates[-1] = goal_xy
    wps = prune(candidates, blocked, chart.origin_xy_m, chart.cell_m)
    length = float(np.sum(np.hypot(*np.diff(wps, axis=0).T))) if len(wps) > 1 else 0.0
    lonlat = None
    if chart.georef is not None:
        lon, lat = chart.georef.to_lonlat(wps[:, 0], wps[:, 1])
        lonlat = np.column_stack([lon, lat])
    return Route(
        waypoints=wps,
        lonlat=lonlat,
        length_m=length,
        grid_cost_m=res.cost * chart.cell_m,
        cells=cells,
        safe_distance_m=float(safe_distance_m),
        blocked=blocked,
    )


__all__ = ["Route", "PlanningError", "plan_route", "inflate", "prune", "line_of_sight", "SQRT2"]
