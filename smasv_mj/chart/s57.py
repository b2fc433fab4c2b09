"""S-57 ENC cells read through GDAL's S57 driver (via ``pyogrio.raw.read``).

The cell's update files (``.001``, ``.002`` ...) beside the base ``.000`` are applied by
the driver's open option ``UPDATES=APPLY`` (GDAL S57 driver documentation; it is the
default, passed explicitly so a changed default cannot drop them silently).

What becomes what:

* navigable water = depth areas (DEPARE) and dredged areas (DRGARE) whose shallowest
  depth DRVAL1 is at least the safety depth, minus area obstructions (OBSTRN, WRECKS,
  UWTROC areas) that are not known to be deeper than it;
* ``forbidden`` = the chart frame minus navigable water: land (LNDARE), shallows, and any
  place the cell has no depth data;
* ``land`` = LNDARE polygons (the island meshes);
* point hazards: OBSTRN / WRECKS / UWTROC points in navigable water whose sounding VALSOU
  is unknown or shallower than the safety depth, radius = the chart's plotting accuracy;
  buoys and beacons in navigable water, radius of a typical lateral buoy.

Safety depth (default 6.8 m) = draft 5.4 m + under-keel clearance 1.4 m, which is the
squat of the paper's hull at its 12 kn service speed by Barrass' open-water formula
``S = Cb V^2 / 100`` (Cb 0.6, V in knots: 0.86 m) plus 10 % of the draft (0.54 m) for the
uncertainty of the sounding and the tide below chart datum. Depths are metres below chart
datum (MLLW for NOAA cells).
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
import shapely
from shapely.geometry import Point, box

from smasv_mj.chart.core import Chart, ChartError, PointHazard
from smasv_mj.chart.georef import TransverseMercator
from smasv_mj.inputs import check_regular_file

DRAFT_M = 5.4
"""The paper's hull draft, m."""
SQUAT_M = 0.6 * 12.0**2 / 100.0
"""Barrass open-water squat at 12 kn, block coefficient 0.6, m."""
SOUNDING_ALLOWANCE_M = 0.1 * DRAFT_M
"""Allowance for sounding and tide uncertainty: 10 % of the draft, m."""
DEFAULT_SAFETY_DEPTH_M = round(DRAFT_M + SQUAT_M + SOUNDING_ALLOWANCE_M, 2)
"""Safety depth, m below chart datum (6.8 m)."""
BUOY_RADIUS_M = 1.5
"""Half the 3 m body diameter of a large steel lateral buoy, m."""
BEACON_RADIUS_M = 1.0
"""Radius of a pile beacon with its dayboard structure, m."""
PLOTTING_ACCURACY_MM = 0.5
"""Chart plotting accuracy on paper (0.5 mm at compilation scale); sets point-hazard radii."""

POINT_HAZARD_LAYERS = {"OBSTRN": "obstruction", "WRECKS": "wreck", "UWTROC": "rock"}
AID_LAYERS = {
    "BOYLAT": "buoy",
    "BOYSPP": "buoy",
    "BOYCAR": "buoy",
    "BOYISD": "buoy",
    "BOYSAW": "buoy",
    "BCNLAT": "beacon",
    "BCNSPP": "beacon",
    "BCNCAR": "beacon",
    "BCNISD": "beacon",
}


def _check_file(path: Path) -> None:
    if not path.exists():
        raise ChartError(f"S-57 file not found: {path}")
    if path.is_dir():
        cells = sorted(path.glob("*.000"))
        if not cells:
            raise ChartError(f"no S-57 base cell (*.000) in {path}")
        return
    size = check_regular_file(path, "S-57 cell", ChartError, max_bytes=1 << 30)
    if size < 24:
        raise ChartError(
            f"{path} is not an S-57 cell: {size} bytes, too short for an ISO 8211 leader"
        )
    with open(path, "rb") as fh:
        head = fh.read(24)
    try:
        rec_len = int(head[:5])
    except ValueError:
        raise ChartError(f"{path} is not an S-57 cell: no ISO 8211 record leader") from None
    if head[5:6] not in (b"L", b"3") or rec_len < 24:
        raise ChartError(f"{path} is not an S-57 cell: bad ISO 8211 leader {head[:12]!r}")


def _read_layer(path: Path, layer: str):
    import pyogrio

    try:
        meta, _fids, geoms, fields = pyogrio.raw.read(str(path), layer=layer, UPDATES="APPLY")
    except Exception as exc:  # pyogrio raises DataLayerError / DataSourceError
        msg = str(exc)
        if "could not be opened" in msg or "not found" in msg.lower():
            return None
        raise ChartError(f"S-57 cell {path.name}: layer {layer}: {msg}") from exc
    g = shapely.from_wkb(geoms)
    return g, dict(zip(meta["fields"], fields, strict=True))


def _layers(path: Path) -> list[str]:
    import pyogrio

    try:
        return [str(n) for n, _ in pyogrio.list_layers(str(path))]
    except Exception as exc:
        raise ChartError(f"GDAL cannot read {path} as S-57 (truncated or corrupt?): {exc}") from exc


def from_s57(
    name: str,
    path,
    *,
    cell_m: float,
    safety_depth_m: float = DEFAULT_SAFETY_DEPTH_M,
    bbox_lonlat=None,
    **kwargs,
) -> Chart:
    """A Chart from an S-57 base cell (``.000``) with its updates applied.

    Args:
        name: chart name.
        path: the ``.000`` file (or a folder holding one).
        cell_m: grid cell size, metres.
        safety_depth_m: shallowest depth the hull may enter, metres below chart datum.
        bbox_lonlat: optional (lon_min, lat_min, lon_max, lat_max); default the cell's
            data coverage (M_COVR).
    """
    path = Path(path)
    _check_file(path)
    if path.is_dir():
        path = sorted(path.glob("*.000"))[0]
    if not np.isfinite(safety_depth_m) or safety_depth_m < 0:
        raise ChartError(
            f"safety depth must be a non-negative number of metres, got {safety_depth_m!r}"
        )
    layers = _layers(path)
    if "DEPARE" not in layers:
        raise ChartError(
            f"S-57 cell {path.name} has no depth areas (DEPARE): cannot tell water depth"
        )
    # Updates must sit beside the base cell; say which were found.
    updates = sorted(
        p.name for p in path.parent.glob(path.stem + ".[0-9][0-9][0-9]") if p.suffix != ".000"
    )

    scale = None
    dsid = _read_layer(path, "DSID")
    if dsid is not None and "DSPM_CSCL" in dsid[1]:
        scale = float(dsid[1]["DSPM_CSCL"][0])
    hazard_radius_m = (scale or 80_000) * PLOTTING_ACCURACY_MM / 1000.0

    if bbox_lonlat is None:
        cov = _read_layer(path, "M_COVR")
        if cov is None or len(cov[0]) == 0:
            raise ChartError(f"S-57 cell {path.name} has no coverage (M_COVR); pass bbox_lonlat")
        g, f = cov
        sel = [gg for gg, cat in zip(g, f["CATCOV"], strict=True) if int(cat) == 1] or list(g)
        bbox_lonlat = shapely.union_all(sel).bounds
    lon_min, lat_min, lon_max, lat_max = (float(v) for v in bbox_lonlat)
    from smasv_mj.chart.gshhg import check_lonlat_box

    check_lonlat_box(lon_min, lat_min, lon_max, lat_max)
    tm = TransverseMercator((lon_min + lon_max) / 2, (lat_min + lat_max) / 2)

    def proj(geom):
        return shapely.transform(geom, lambda c: np.column_stack(tm.to_xy(c[:, 0], c[:, 1])))

    def polygons_of(layer, keep=None):
        rd = _read_layer(path, layer)
        if rd is None:
            return [], {}
        g, f = rd
        types = shapely.get_type_id(g)
        mask = np.isin(types, (3, 6))
        if keep is not None:
            mask &= keep(f)
        return list(g[mask]), {k: np.asarray(v)[mask] for k, v in f.items()}

    deep, _ = polygons_of(
        "DEPARE", lambda f: np.nan_to_num(f["DRVAL1"].astype(float), nan=-1) >= safety_depth_m
    )
    dredged, _ = polygons_of(
        "DRGARE", lambda f: np.nan_to_num(f["DRVAL1"].astype(float), nan=-1) >= safety_depth_m
    )
    water = (
        shapely.union_all([shapely.make_valid(p) for p in deep + dredged])
        if deep or dredged
        else shapely.Polygon()
    )
    blockers = []
    for layer in POINT_HAZARD_LAYERS:
        polys, f = polygons_of(layer)
        if polys:
            valsou = f.get("VALSOU", np.full(len(polys), np.nan)).astype(float)
            blockers += [p for p, v in zip(polys, valsou, strict=True) if not v >= safety_depth_m]
    if blockers:
        water = water.difference(shapely.union_all(blockers))
    land_polys, _ = polygons_of("LNDARE")
    land = (
        shapely.union_all([shapely.make_valid(p) for p in land_polys])
        if land_polys
        else shapely.Polygon()
    )

    water_xy = proj(water)
    land_xy = proj(land)
    lons = np.array([lon_min, lon_max, lon_max, lon_min])
    lats = np.array([lat_min, lat_min, lat_max, lat_max])
    bx, by = tm.to_xy(lons, lats)
    frame = box(float(bx.min()), float(by.min()), float(bx.max()), float(by.max()))
    forbidden = frame.difference(water_xy)
    shapely.prepare(water_xy)

    hazards: list[PointHazard] = []
    for layer, kind in {**POINT_HAZARD_LAYERS, **AID_LAYERS}.items():
        rd = _read_layer(path, layer) if layer in layers else None
        if rd is None:
            continue
        g, f = rd
        n = len(g)
        valsou = (
            f.get("VALSOU", np.full(n, np.nan)).astype(float)
            if layer in POINT_HAZARD_LAYERS
            else np.full(n, np.nan)
        )
        names = f.get("OBJNAM", np.full(n, None))
        for gg, v, nm in zip(g, valsou, names, strict=True):
            if gg is None or shapely.get_type_id(gg) != 0:
                continue
            if layer in POINT_HAZARD_LAYERS and v >= safety_depth_m:
                continue  # known to be deeper than the ship needs
            x, y = tm.to_xy(gg.x, gg.y)
            if not water_xy.contains(Point(x, y)):
                continue  # already inside forbidden water: the grid blocks it
            r = (
                hazard_radius_m
                if layer in POINT_HAZARD_LAYERS
                else (BUOY_RADIUS_M if kind == "buoy" else BEACON_RADIUS_M)
            )
            hazards.append(PointHazard(float(x), float(y), float(r), kind, str(nm) if nm else ""))

    err = tm.max_scale_error(lon_min, lat_min, lon_max, lat_max)
    provenance = {
        "source": f"S-57 ENC cell {path.name}"
        + (f" with updates {', '.join(updates)}" if updates else ""),
        "origin": "NOAA Office of Coast Survey ENC (public domain); NOT FOR NAVIGATION",
        "compilation_scale": f"1:{scale:,.0f}" if scale else "unknown",
        "safety_depth_m": safety_depth_m,
        "bbox_lonlat": [lon_min, lat_min, lon_max, lat_max],
        "projection": tm.describe(),
        "max_scale_error": f"{100 * err:.4f} % over the box",
    }
    return Chart.from_geometry(
        name,
        bounds_xy=frame.bounds,
        cell_m=cell_m,
        land=land_xy,
        forbidden=forbidden,
        hazards=hazards,
        georef=tm,
        provenance=provenance,
        **kwargs,
    )
