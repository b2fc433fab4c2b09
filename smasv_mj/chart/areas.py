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

import sys
from pathlib import Path

from smasv_mj.chart.core import Chart, ChartError, PointHazard
from smasv_mj.resources import checkout_root, data_dir, resolve_beside
from smasv_mj.units import nm_to_m

if sys.version_info >= (3, 11):
    import tomllib
else:  # pragma: no cover - Python 3.10
    import tomli as tomllib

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


def _pair(where: str, key: str, v) -> tuple[float, float]:
    if not (
        isinstance(v, list)
        and len(v) == 2
        and all(isinstance(a, _NUM) and not isinstance(a, bool) for a in v)
    ):
        raise ChartError(f"{where}: {key} must be a pair of numbers, got {v!r}")
    return float(v[0]), float(v[1])


def read_area(path) -> dict:
    """Read and validate one area file; returns the dict with numbers as floats."""
    path = Path(path)
    where = str(path)
    try:
        cfg = tomllib.loads(path.read_text())
    except FileNotFoundError:
        raise ChartError(f"area file not found: {path}") from None
    except tomllib.TOMLDecodeError as exc:
        raise ChartError(f"{where}: not valid TOML: {exc}") from exc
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
    if "cell_m" in cfg and not cfg["cell_m"] > 0:
        raise ChartError(f"{where}: cell_m must be positive, got {cfg['cell_m']!r}")
    if "bbox" in cfg:
        b = cfg["bbox"]
        if not (len(b) == 4 and all(isinstance(v, _NUM) and not isinstance(v, bool) for v in b)):
            raise ChartError(
                f"{where}: bbox must be [lon_min, lat_min, lon_max, lat_max], got {b!r}"
            )
        from smasv_mj.chart.gshhg import check_lonlat_box

        try:
            check_lonlat_box(*(float(v) for v in b))
        except ChartError as exc:
            raise ChartError(f"{where}: {exc}") from None
    for key in (
        "start_lonlat",
        "goal_lonlat",
        "start_xy_nm",
        "goal_xy_nm",
        "start_xy_m",
        "goal_xy_m",
    ):
        if key in cfg:
            cfg[key] = _pair(where, key, cfg[key])
    for key in ("water_lonlat", "land_lonlat"):
        if key in cfg:
            cfg[key] = [_pair(where, key, v) for v in cfg[key]]
    if "resolution" in cfg and cfg["resolution"] not in ("c", "l", "i", "h", "f"):
        raise ChartError(
            f"{where}: resolution must be one of c, l, i, h, f; got {cfg['resolution']!r}"
        )
    for i, ob in enumerate(cfg.get("obstacle", [])):
        if not isinstance(ob, dict):
            raise ChartError(f"{where}: obstacle {i} must be a table")
        for k, v in ob.items():
            if k not in _OBSTACLE_KEYS:
                raise ChartError(
                    f"{where}: obstacle {i}: unknown key {k!r}; allowed: {sorted(_OBSTACLE_KEYS)}"
                )
            if not isinstance(v, _OBSTACLE_KEYS[k]):
                raise ChartError(f"{where}: obstacle {i}: {k} has the wrong type: {v!r}")
        if set(ob) != set(_OBSTACLE_KEYS):
            raise ChartError(f"{where}: obstacle {i} needs exactly {sorted(_OBSTACLE_KEYS)}")
        if not ob["radius_nm"] > 0:
            raise ChartError(f"{where}: obstacle {i}: radius_nm must be positive")
    return cfg


def chart_from_config(
    name: str, cfg: dict, *, cell_m: float | None = None, base_dir: Path | None = None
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
    for label, pt in (("start", chart.default_start), ("goal", chart.default_goal)):
        if pt is not None and not chart.navigable_xy(*pt):
            raise ChartError(f"area {name!r}: default {label} {pt} is not on navigable water")
    chart.provenance["area_file"] = f"charts/{name}.toml"
    return chart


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
    chart.default_start = (nm_to_m(cfg["start_xy_nm"][0]), nm_to_m(cfg["start_xy_nm"][1]))
    chart.default_goal = (nm_to_m(cfg["goal_xy_nm"][0]), nm_to_m(cfg["goal_xy_nm"][1]))
    return chart


_CACHE: dict[tuple, Chart] = {}


def load(name_or_path, *, cell_m: float | None = None, cache: bool = True) -> Chart:
    """A named area (``"dover"``), an area file (``*.toml``), an S-57 cell (``*.000``) or a
    chart image (``*.png``/``*.jpg``; needs ``cell_m`` as metres per pixel)."""
    key = (str(name_or_path), cell_m)
    if cache and key in _CACHE:
        return _CACHE[key]
    s = str(name_or_path)
    p = Path(s)
    if p.suffix == ".toml":
        chart = chart_from_config(p.stem, read_area(p), cell_m=cell_m, base_dir=p.parent)
    elif p.suffix == ".000" or (p.is_dir() and any(p.glob("*.000"))):
        from smasv_mj.chart.s57 import from_s57

        chart = from_s57(p.stem, p, cell_m=cell_m or 50.0)
    elif p.suffix.lower() in (".png", ".jpg", ".jpeg", ".bmp", ".tif", ".tiff"):
        if cell_m is None:
            raise ChartError(f"loading the image {p} needs cell_m (metres per pixel)")
        from smasv_mj.chart.image import from_image

        chart = from_image(p.stem, p, metres_per_pixel=cell_m)
    else:
        f = CHARTS_DIR / f"{s}.toml"
        if not f.exists():
            raise ChartError(
                f"unknown chart {s!r}: not a named area ({', '.join(list_charts())}) nor a file"
            )
        chart = chart_from_config(s, read_area(f), cell_m=cell_m)
    if cache:
        _CACHE[key] = chart
    return chart
