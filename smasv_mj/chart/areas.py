"""Named sea areas: one TOML file each in ``charts/`` at the repository root.

Schema (every key checked; a wrong key, type or value raises :class:`ChartError` naming
the file and the key)::

    title = "Strait of Dover"           # required
    source = "gshhg"                    # gshhg | s57 | image | env_train
    cell_m = 100.0                      # grid cell, metres
    notes = "..."                       # optional free text
    # gshhg and s57:
    bbox = [lon_min, lat_min, lon_max, lat_max]   # degrees (s57: optional)
    resolution = "i"                    # gshhg only: c | l | i | h | f
    path = "enc/US4MD81M/US4MD81M.000"  # s57 / image, relative to the area file's folder
    safety_depth_m = 6.8                # s57 only
    metres_per_pixel = 25.0             # image only
    start_lonlat = [lon, lat]           # default start, georeferenced sources
    goal_lonlat = [lon, lat]
    # env_train:
    width_nm, height_nm, x_min_nm, y_min_nm; start_xy_nm, goal_xy_nm;
    [[obstacle]] name, x_nm, y_nm, radius_nm
    # test points (optional, checked by the tests):
    water_lonlat = [[lon, lat], ...]    # known open water, away from the coast
    land_lonlat = [[lon, lat], ...]     # known land, away from the coast
"""

from __future__ import annotations

import math
from pathlib import Path

from smasv_mj.chart.core import Chart, ChartError, PointHazard
from smasv_mj.inputs import number, read_toml
from smasv_mj.resources import checkout_root, data_dir, resolve_beside
from smasv_mj.units import nm_to_m

REPO_ROOT = checkout_root()
"""The repository root when imported from a checkout (``None`` for an installed wheel)."""
CHARTS_DIR = data_dir("charts")
"""The shipped area files (``charts/`` in the repository, package data when installed)."""

_NUM = (int, float)
_COMMON = {
    "title": str,
    "source": str,
    "cell_m": _NUM,
    "notes": str,
    "water_lonlat": list,
    "land_lonlat": list,
}
_KEYS = {
    "gshhg": {
        **_COMMON,
        "bbox": list,
        "resolution": str,
        "start_lonlat": list,
        "goal_lonlat": list,
    },
    "s57": {
        **_COMMON,
        "bbox": list,
        "path": str,
        "safety_depth_m": _NUM,
        "start_lonlat": list,
        "goal_lonlat": list,
    },
    "image": {
        **_COMMON,
        "path": str,
        "metres_per_pixel": _NUM,
        "land_is_dark": bool,
        "start_xy_m": list,
        "goal_xy_m": list,
    },
    "env_train": {
        **_COMMON,
        "width_nm": _NUM,
        "height_nm": _NUM,
        "x_min_nm": _NUM,
        "y_min_nm": _NUM,
        "start_xy_nm": list,
        "goal_xy_nm": list,
        "obstacle": list,
    },
}
_REQUIRED = {
    "gshhg": ("title", "source", "cell_m", "bbox", "start_lonlat", "goal_lonlat"),
    "s57": ("title", "source", "cell_m", "path", "start_lonlat", "goal_lonlat"),
    "image": ("title", "source", "path", "metres_per_pixel"),
    "env_train": (
        "title",
        "source",
        "cell_m",
        "width_nm",
        "height_nm",
        "x_min_nm",
        "y_min_nm",
        "start_xy_nm",
        "goal_xy_nm",
        "obstacle",
    ),
}
_OBSTACLE_KEYS = {"name": str, "x_nm": _NUM, "y_nm": _NUM, "radius_nm": _NUM}


def list_charts() -> list[str]:
    """The named areas (file stems in ``charts/``), sorted."""
    return sorted(p.stem for p in CHARTS_DIR.glob("*.toml"))


_LIMIT_NM = 10_000.0
# Allowed ranges of the numeric keys: (lo, hi, unit, lo excluded).
_RANGES = {
    "cell_m": (0.0, 100_000.0, "m", True),
    "metres_per_pixel": (0.0, 100_000.0, "m", True),
    "safety_depth_m": (0.0, 11_000.0, "m", False),
    "width_nm": (0.0, _LIMIT_NM, "nm", True),
    "height_nm": (0.0, _LIMIT_NM, "nm", True),
    "x_min_nm": (-_LIMIT_NM, _LIMIT_NM, "nm", False),
    "y_min_nm": (-_LIMIT_NM, _LIMIT_NM, "nm", False),
}
_PAIR_RANGES = {
    "lonlat": ((-180.0, 180.0, "deg lon"), (-90.0, 90.0, "deg lat")),
    "xy_nm": ((-_LIMIT_NM, _LIMIT_NM, "nm"), (-_LIMIT_NM, _LIMIT_NM, "nm")),
    "xy_m": ((-2.0e7, 2.0e7, "m"), (-2.0e7, 2.0e7, "m")),
}
_OBSTACLE_RANGES = {
    "x_nm": (-_LIMIT_NM, _LIMIT_NM, "nm", False),
    "y_nm": (-_LIMIT_NM, _LIMIT_NM, "nm", False),
    "radius_nm": (0.0, 1_000.0, "nm", True),
}
MIN_START_GOAL_M = nm_to_m(0.1)
"""Closest a default start may be to its goal: the tasks' goal radius (0.1 nm), inside which
the goal counts as reached at the start."""


def _pair(where: str, key: str, v, kind: str = "lonlat") -> tuple[float, float]:
    (lo0, hi0, u0), (lo1, hi1, u1) = _PAIR_RANGES[kind]
    if not (isinstance(v, list) and len(v) == 2):
        raise ChartError(
            f"{where}: {key} must be a pair of numbers [{lo0:g}..{hi0:g} {u0}, "
            f"{lo1:g}..{hi1:g} {u1}], got {v!r}"
        )
    return (
        number(where, f"{key}[0]", v[0], lo0, hi0, ChartError, unit=u0),
        number(where, f"{key}[1]", v[1], lo1, hi1, ChartError, unit=u1),
    )


def _pair_kind(key: str) -> str:
    return "lonlat" if key.endswith("lonlat") else ("xy_nm" if key.endswith("_nm") else "xy_m")


def read_area(path) -> dict:
    """Read and validate one area file; returns the dict with numbers as floats."""
    path = Path(path)
    where = str(path)
    cfg = read_toml(path, "area file", ChartError)
    source = cfg.get("source")
    if source not in _KEYS:
        raise ChartError(f"{where}: source must be one of {sorted(_KEYS)}, got {source!r}")
    allowed = _KEYS[source]
    for key, value in cfg.items():
        if key not in allowed:
            raise ChartError(
                f"{where}: unknown key {key!r} for source {source!r}; allowed: {sorted(allowed)}"
            )
        typ = allowed[key]
        if not isinstance(value, typ) or (typ is _NUM and isinstance(value, bool)):
            raise ChartError(
                f"{where}: {key} has the wrong type ({type(value).__name__}): {value!r}"
            )
    missing = [k for k in _REQUIRED[source] if k not in cfg]
    if missing:
        raise ChartError(f"{where}: missing required key(s) {missing}")
    for key, (lo, hi, unit, lo_open) in _RANGES.items():
        if key in cfg:
            cfg[key] = number(where, key, cfg[key], lo, hi, ChartError, unit=unit, lo_open=lo_open)
    if not cfg["title"].strip():
        raise ChartError(f"{where}: title must not be empty")
    if "bbox" in cfg:
        b = cfg["bbox"]
        if not (len(b) == 4 and all(isinstance(v, _NUM) and not isinstance(v, bool) for v in b)):
            raise ChartError(
                f"{where}: bbox must be [lon_min, lat_min, lon_max, lat_max], got {b!r}"
            )
        from smasv_mj.chart.gshhg import check_lonlat_box

        try:
            check_lonlat_box(*(float(v) for v in b))
        except (ChartError, OverflowError) as exc:
            raise ChartError(f"{where}: bbox: {exc}") from None
        cfg["bbox"] = [float(v) for v in b]
    for key in (
        "start_lonlat",
        "goal_lonlat",
        "start_xy_nm",
        "goal_xy_nm",
        "start_xy_m",
        "goal_xy_m",
    ):
        if key in cfg:
            cfg[key] = _pair(where, key, cfg[key], _pair_kind(key))
    if "bbox" in cfg:
        lon0, lat0, lon1, lat1 = cfg["bbox"]
        for key in ("start_lonlat", "goal_lonlat"):
            if key in cfg and not (lon0 <= cfg[key][0] <= lon1 and lat0 <= cfg[key][1] <= lat1):
                raise ChartError(
                    f"{where}: {key} = {list(cfg[key])} is off the chart: allowed inside bbox "
                    f"lon {lon0:g}..{lon1:g}, lat {lat0:g}..{lat1:g}"
                )
    for key in ("water_lonlat", "land_lonlat"):
        if key in cfg:
            cfg[key] = [_pair(where, f"{key}[{i}]", v) for i, v in enumerate(cfg[key])]
    if "resolution" in cfg and cfg["resolution"] not in ("c", "l", "i", "h", "f"):
        raise ChartError(
            f"{where}: resolution must be one of c, l, i, h, f; got {cfg['resolution']!r}"
        )
    if "path" in cfg and not cfg["path"].strip():
        raise ChartError(f"{where}: path must not be empty")
    if ("start_xy_m" in cfg) != ("goal_xy_m" in cfg):
        raise ChartError(f"{where}: give both start_xy_m and goal_xy_m, or neither")
    for i, ob in enumerate(cfg.get("obstacle", [])):
        if not isinstance(ob, dict):
            raise ChartError(f"{where}: obstacle {i} must be a table")
        for k, v in ob.items():
            if k not in _OBSTACLE_KEYS:
                raise ChartError(
                    f"{where}: obstacle {i}: unknown key {k!r}; allowed: {sorted(_OBSTACLE_KEYS)}"
                )
            if not isinstance(v, _OBSTACLE_KEYS[k]) or isinstance(v, bool):
                raise ChartError(f"{where}: obstacle {i}: {k} has the wrong type: {v!r}")
        if set(ob) != set(_OBSTACLE_KEYS):
            raise ChartError(f"{where}: obstacle {i} needs exactly {sorted(_OBSTACLE_KEYS)}")
        for k, (lo, hi, unit, lo_open) in _OBSTACLE_RANGES.items():
            ob[k] = number(
                where, f"obstacle {i}: {k}", ob[k], lo, hi, ChartError, unit=unit, lo_open=lo_open
            )
    return cfg


def chart_from_config(
    name: str,
    cfg: dict,
    *,
    cell_m: float | None = None,
    base_dir: Path | None = None,
    where: str | None = None,
) -> Chart:
    """Build the Chart an area file describes (``cell_m`` overrides the file's); a relative
    ``path`` is read from ``base_dir``, the area file's folder (default: ``charts/``)."""
    base = CHARTS_DIR if base_dir is None else Path(base_dir)
    source = cfg["source"]
    cell = float(
        cell_m if cell_m is not None else cfg.get("cell_m", 0) or cfg.get("metres_per_pixel")
    )
    common = {"title": cfg["title"]}
    if source == "gshhg":
        from smasv_mj.chart.gshhg import from_gshhg

        chart = from_gshhg(
            name, *cfg["bbox"], cell_m=cell, resolution=cfg.get("resolution", "i"), **common
        )
    elif source == "s57":
        from smasv_mj.chart.s57 import DEFAULT_SAFETY_DEPTH_M, from_s57

        chart = from_s57(
            name,
            resolve_beside(cfg["path"], base),
            cell_m=cell,
            safety_depth_m=float(cfg.get("safety_depth_m", DEFAULT_SAFETY_DEPTH_M)),
            bbox_lonlat=cfg.get("bbox"),
            **common,
        )
    elif source == "image":
        from smasv_mj.chart.image import from_image

        chart = from_image(
            name,
            resolve_beside(cfg["path"], base),
            metres_per_pixel=float(cfg["metres_per_pixel"]),
            land_is_dark=cfg.get("land_is_dark", True),
            **common,
        )
    else:
        chart = env_train_chart(name, cfg, cell_m=cell)
    if "start_lonlat" in cfg:
        chart.default_start = chart.georef.to_xy(*cfg["start_lonlat"])
        chart.default_goal = chart.georef.to_xy(*cfg["goal_lonlat"])
    elif "start_xy_m" in cfg:
        chart.default_start = cfg["start_xy_m"]
        chart.default_goal = cfg.get("goal_xy_m")
    check_defaults(chart, where or f"area {name!r}")
    chart.provenance["area_file"] = f"charts/{name}.toml"
    return chart


def check_defaults(chart: Chart, where: str) -> None:
    """ChartError naming ``where`` unless the default start and goal are on the chart, on
    navigable water (not on land, not on or inside a point hazard) and at least the goal
    radius apart."""
    x0, y0, x1, y1 = chart.bounds_xy
    for label, pt in (("start", chart.default_start), ("goal", chart.default_goal)):
        if pt is None:
            continue
        x, y = (float(v) for v in pt)
        if not (math.isfinite(x) and math.isfinite(y) and x0 <= x <= x1 and y0 <= y <= y1):
            raise ChartError(
                f"{where}: default {label} ({x:.0f}, {y:.0f}) m is off the chart: allowed "
                f"x {x0:.0f}..{x1:.0f} m, y {y0:.0f}..{y1:.0f} m"
            )
        if not chart.navigable_xy(x, y):
            raise ChartError(
                f"{where}: default {label} ({x:.0f}, {y:.0f}) m is not on navigable water "
                "(on land, in shallows or on a charted obstacle)"
            )
    if chart.default_start is not None and chart.default_goal is not None:
        d = math.dist(chart.default_start, chart.default_goal)
        if d < MIN_START_GOAL_M:
            raise ChartError(
                f"{where}: default start and goal are {d:.0f} m apart; allowed at least "
                f"{MIN_START_GOAL_M:.0f} m (the goal radius, 0.1 nm)"
            )


def env_train_chart(name: str, cfg: dict, *, cell_m: float) -> Chart:
    """Env-Train: an open rectangular sea with cylinder obstacles, walled at its edge."""
    from shapely.geometry import Polygon

    x0 = nm_to_m(cfg["x_min_nm"])
    y0 = nm_to_m(cfg["y_min_nm"])
    w = nm_to_m(cfg["width_nm"])
    h = nm_to_m(cfg["height_nm"])
    hazards = [
        PointHazard(
            nm_to_m(o["x_nm"]), nm_to_m(o["y_nm"]), nm_to_m(o["radius_nm"]), "obstacle", o["name"]
        )
        for o in cfg["obstacle"]
    ]
    chart = Chart.from_geometry(
        name,
        bounds_xy=(x0, y0, x0 + w, y0 + h),
        cell_m=cell_m,
        land=Polygon(),
        forbidden=Polygon(),
        hazards=hazards,
        georef=None,
        walled=True,
        title=cfg["title"],
        provenance={"source": "Env-Train data file (after Cui et al. 2023, Sec. 4.1, Fig. 8)"},
    )
    for i, hz in enumerate(hazards):
        if not (x0 <= hz.x_m <= x0 + w and y0 <= hz.y_m <= y0 + h):
            raise ChartError(
                f"obstacle {i} ({hz.name}) at ({hz.x_m:.0f}, {hz.y_m:.0f}) m is off the chart: "
                f"allowed x {x0:.0f}..{x0 + w:.0f} m, y {y0:.0f}..{y0 + h:.0f} m"
            )
    chart.default_start = (nm_to_m(cfg["start_xy_nm"][0]), nm_to_m(cfg["start_xy_nm"][1]))
    chart.default_goal = (nm_to_m(cfg["goal_xy_nm"][0]), nm_to_m(cfg["goal_xy_nm"][1]))
    return chart


_CACHE: dict[tuple, Chart] = {}


def _named(path: Path, build):
    """``build()``, with a ChartError that does not name ``path`` prefixed by it."""
    try:
        return build()
    except ChartError as exc:
        if str(path) in str(exc):
            raise
        raise ChartError(f"{path}: {exc}") from None


def load(name_or_path, *, cell_m: float | None = None, cache: bool = True) -> Chart:
    """A named area (``"dover"``), an area file (``*.toml``), an S-57 cell (``*.000``) or a
    chart image (``*.png``/``*.jpg``; needs ``cell_m`` as metres per pixel)."""
    key = (str(name_or_path), cell_m)
    if cell_m is not None:
        cell_m = number(
            str(name_or_path), "cell_m", cell_m, 0.0, 1.0e5, ChartError, unit="m", lo_open=True
        )
    if cache and key in _CACHE:
        return _CACHE[key]
    s = str(name_or_path)
    p = Path(s)
    if p.suffix == ".toml":
        chart = _named(
            p,
            lambda: chart_from_config(
                p.stem, read_area(p), cell_m=cell_m, base_dir=p.parent, where=str(p)
            ),
        )
    elif p.suffix == ".000" or (p.is_dir() and any(p.glob("*.000"))):
        from smasv_mj.chart.s57 import from_s57

        chart = _named(p, lambda: from_s57(p.stem, p, cell_m=cell_m or 50.0))
    elif p.suffix.lower() in (".png", ".jpg", ".jpeg", ".bmp", ".tif", ".tiff"):
        if cell_m is None:
            raise ChartError(f"loading the image {p} needs cell_m (metres per pixel)")
        from smasv_mj.chart.image import from_image

        chart = _named(p, lambda: from_image(p.stem, p, metres_per_pixel=cell_m))
    else:
        f = CHARTS_DIR / f"{s}.toml"
        if not f.exists():
            raise ChartError(
                f"unknown chart {s!r}: not a named area ({', '.join(list_charts())}) nor a file"
            )
        chart = _named(f, lambda: chart_from_config(s, read_area(f), cell_m=cell_m, where=str(f)))
    if cache:
        _CACHE[key] = chart
    return chart
