"""``python -m smasv_mj.chart list | show AREA | route AREA [--json]``.

* ``list``: the named areas with their source, grid size (rows x cols) and cell.
* ``show AREA [--out FILE.png]``: a PNG (default ``renders/AREA.png``) of the raster
  (black = forbidden), the safe-distance zone (grey), the A* route (red) and its waypoints
  (blue), start and goal (the look of the paper's Figs. 13-14).
* ``route AREA [--json]``: the planned waypoints (metres, and lon/lat where the chart has
  a georeference).

AREA is a named area, an area file (``*.toml``) or an S-57 cell (``*.000``).
Charts here are for simulation only: NOT FOR NAVIGATION.
"""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path

import numpy as np

from smasv_mj.cli import command_line
from smasv_mj.units import m_to_nm


def _plan(args):
    from smasv_mj.chart import load
    from smasv_mj.planning import inflate, plan_route
    from smasv_mj.units import nm_to_m

    chart = load(args.area, cell_m=args.cell_m)
    safe = nm_to_m(args.safe_nm)
    inflated = inflate(chart, safe)
    route = plan_route(chart, safe_distance_m=safe, inflated=inflated)
    return chart, inflated, route


def cmd_list(_args) -> int:
    from smasv_mj.chart import ChartError, list_charts, load, read_area
    from smasv_mj.chart.areas import CHARTS_DIR

    failed = 0
    print(f"{'area':12s} {'source':9s} {'grid (rows x cols)':>18s} {'cell':>7s}  title")
    for name in list_charts():
        try:
            cfg = read_area(CHARTS_DIR / f"{name}.toml")
            c = load(name)
        except ChartError as exc:
            print(f"error: {exc}", file=sys.stderr)
            failed += 1
            continue
        ny, nx = c.grid.shape
        grid = f"{ny} x {nx}"
        print(f"{name:12s} {cfg['source']:9s} {grid:>18s} {c.cell_m:5.0f} m  {cfg['title']}")
    return 2 if failed else 0


def cmd_show(args) -> int:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    chart, inflated, route = _plan(args)
    img = np.ones(chart.grid.shape + (3,))
    img[inflated.astype(bool)] = (0.75, 0.75, 0.75)
    img[chart.grid.astype(bool)] = (0.0, 0.0, 0.0)
    x0, y0, x1, y1 = (v / 1000.0 for v in chart.bounds_xy)
    fig, ax = plt.subplots(figsize=(8, 8 * (y1 - y0) / (x1 - x0) + 0.6))
    ax.imshow(img, origin="lower", extent=(x0, x1, y0, y1), interpolation="nearest")
    w = route.waypoints / 1000.0
    ax.plot(w[:, 0], w[:, 1], "-", color="red", lw=1.5, label="A* route (pruned)")
    ax.plot(w[1:-1, 0], w[1:-1, 1], "o", color="blue", ms=4, label="waypoints")
    ax.plot(*w[0], "s", color="green", ms=7, label="start")
    ax.plot(*w[-1], "*", color="green", ms=12, label="goal")
    ax.set_xlabel("x east [km]")
    ax.set_ylabel("y north [km]")
    ax.set_title(
        f"{chart.title or chart.name}: {m_to_nm(route.length_m):.1f} nm, "
        f"{len(route.waypoints)} waypoints (not for navigation)",
        fontsize=9,
    )
    ax.legend(loc="best", fontsize=7)
    out = Path(args.output) if args.output else Path("renders") / f"{chart.name}.png"
    out.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(out, dpi=args.dpi, bbox_inches="tight")
    plt.close(fig)
    print(f"wrote {out}: {chart.summary()}")
    return 0


def cmd_route(args) -> int:
    chart, _inflated, route = _plan(args)
    if args.json:
        doc = {
            "chart": chart.name,
            "safe_distance_m": route.safe_distance_m,
            "length_m": route.length_m,
            "grid_cost_m": route.grid_cost_m,
            "waypoints_xy_m": np.round(route.waypoints, 2).tolist(),
            "waypoints_lonlat": None
            if route.lonlat is None
            else np.round(route.lonlat, 7).tolist(),
            "note": "simulation only; not for navigation",
        }
        print(json.dumps(doc, indent=2))
    else:
        print(f"{chart.name}: {m_to_nm(route.length_m):.2f} nm, {len(route.waypoints)} waypoints")
        for k, (x, y) in enumerate(route.waypoints):
            ll = (
                ""
                if route.lonlat is None
                else f"  lon {route.lonlat[k, 0]:.5f} lat {route.lonlat[k, 1]:.5f}"
            )
            print(f"  {k:3d}  x {x:12.1f} m  y {y:12.1f} m{ll}")
    return 0


@command_line
def main(argv: list[str] | None = None) -> int:
    from smasv_mj.chart import ChartError
    from smasv_mj.planning import PlanningError

    parser = argparse.ArgumentParser(
        prog="python -m smasv_mj.chart",
        description=__doc__,
        formatter_class=argparse.RawDescriptionHelpFormatter,
    )
    sub = parser.add_subparsers(dest="cmd", required=True)
    sub.add_parser("list", help="named sea areas")
    for name in ("show", "route"):
        p = sub.add_parser(name, help="PNG of raster + route" if name == "show" else "waypoints")
        p.add_argument("area")
        p.add_argument("--cell-m", type=float, default=None, help="override the grid cell (m)")
        p.add_argument("--safe-nm", type=float, default=0.5, help="safe distance (nm)")
        if name == "show":
            p.add_argument(
                "-o",
                "--out",
                "--output",
                dest="output",
                default=None,
                help="PNG path (default renders/AREA.png)",
            )
            p.add_argument("--dpi", type=int, default=120)
        else:
            p.add_argument("--json", action="store_true", help="print JSON")
    args = parser.parse_args(argv)
    try:
        return {"list": cmd_list, "show": cmd_show, "route": cmd_route}[args.cmd](args)
    except (ChartError, PlanningError) as exc:
        print(f"error: {exc}", file=sys.stderr)
        return 2


if __name__ == "__main__":
    sys.exit(main())
