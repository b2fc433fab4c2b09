"""The one ``Chart`` type every chart source produces, and its rasteriser.

Frames (see :mod:`smasv_mj.units`): local metres, ``x`` east, ``y`` north. The grid is
``grid[row, col]`` with row 0 the southern edge; cell ``[r, c]`` covers
``[x0 + c * cell, x0 + (c + 1) * cell) x [y0 + r * cell, y0 + (r + 1) * cell)`` where
``(x0, y0) = origin_xy_m``.

Two geometries are kept apart on purpose:

* ``land`` is dry land (what a lidar sees above the water): it becomes the scene's island
  meshes.
* ``forbidden`` is everything the hull must not enter: land, water shallower than the
  safety depth, area obstructions, and for S-57 cells everywhere the cell has no depth
  data. Grounding is ``land_mask_xy`` on it (exact, vectorised), and the planning grid is
  its rasterisation plus the point hazards.

Point hazards (buoys, wrecks, rocks, Env-Train's cylinders) are kept as
:class:`PointHazard` and become colliding cylinders in the scene.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import cv2
import numpy as np
import shapely
from shapely.geometry import MultiPolygon, Polygon, box

from smasv_mj.inputs import InputError

MAX_GRID_CELLS = 64_000_000
"""Memory guard: the largest grid a chart may have (64 M cells: 64 MB as uint8, and the
planner's float32 distance transform and A* arrays take about 16 bytes a cell more)."""

MIN_GRID_SIDE = 4
"""Degeneracy guard: a grid needs at least this many cells along each side (a 1 x 1 grid
puts start and goal in one cell and plans a 0 m route)."""

MAX_EXTENT_M = 2.0e7
"""Largest chart side and largest |coordinate|, metres (half the Earth's circumference):
beyond it a number is a typo or an overflow, not a sea area."""


class ChartError(InputError):
    """A chart could not be built or read; the message says which input and why."""


@dataclass(frozen=True)
class PointHazard:
    """A charted point hazard, in local metres.

    Attributes:
        x_m, y_m: position, metres east / north of the chart origin.
        radius_m: radius of the cylinder that stands for it, metres.
        kind: ``buoy``, ``beacon``, ``wreck``, ``obstruction``, ``rock`` or ``obstacle``.
        name: the chart's own name for it where it has one, else empty.
    """

    x_m: float
    y_m: float
    radius_m: float
    kind: str
    name: str = ""


def _polygons(geom) -> list[Polygon]:
    """Flatten any shapely geometry into its polygons (points and lines dropped)."""
    if geom is None or geom.is_empty:
        return []
    if isinstance(geom, Polygon):
        return [geom]
    if isinstance(geom, MultiPolygon):
        return list(geom.geoms)
    if hasattr(geom, "geoms"):
        out: list[Polygon] = []
        for g in geom.geoms:
            out.extend(_polygons(g))
        return out
    return []


def check_grid_size(width_m: float, height_m: float, cell_m: float) -> tuple[int, int]:
    """Shape (ny, nx) of a grid over a width x height box, or ChartError if absurd."""
    if not np.isfinite(cell_m) or cell_m <= 0:
        raise ChartError(f"cell size must be a positive number of metres, got {cell_m!r}")
    if not (0 < width_m <= MAX_EXTENT_M and 0 < height_m <= MAX_EXTENT_M):
        raise ChartError(
            f"chart extent must be positive and at most {MAX_EXTENT_M:g} m a side, got "
            f"{width_m} m x {height_m} m"
        )
    fx, fy = width_m / cell_m, height_m / cell_m
    if fx * fy > MAX_GRID_CELLS:
        nx = ny = None
    else:
        nx = int(np.ceil(fx - 1e-9))
        ny = int(np.ceil(fy - 1e-9))
    if nx is not None and min(nx, ny) < MIN_GRID_SIDE:
        raise ChartError(
            f"a {cell_m:g} m cell over {width_m:.0f} m x {height_m:.0f} m gives a {ny} x {nx} "
            f"grid; each side needs at least {MIN_GRID_SIDE} cells, so the cell must be at most "
            f"{min(width_m, height_m) / MIN_GRID_SIDE:.4g} m"
        )
    if nx is None or nx * ny > MAX_GRID_CELLS:
        suggestion = np.sqrt(width_m * height_m / MAX_GRID_CELLS)
        raise ChartError(
            f"a {cell_m:g} m cell over {width_m / 1000:.1f} km x {height_m / 1000:.1f} km "
            f"gives {fy:.3g} x {fx:.3g} = {fx * fy:.3g} cells, above the limit of "
            f"{MAX_GRID_CELLS:,}; use a cell of at least {suggestion:.0f} m"
        )
    return ny, nx


def _to_pixels(coords: np.ndarray, origin, cell_m: float, shift: int) -> np.ndarray:
    # OpenCV puts pixel centres on integer coordinates; cell [r, c] has its centre at
    # origin + (c + 0.5, r + 0.5) * cell.
    px = (coords - np.asarray(origin)) / cell_m - 0.5
    return np.round(px * (1 << shift)).astype(np.int32).reshape(-1, 1, 2)


def rasterise(geom, origin_xy_m, cell_m: float, shape) -> tuple[np.ndarray, np.ndarray]:
    """Rasterise polygons onto a grid.

    Returns ``(filled, edge)``: ``filled`` is 1 where the cell centre lies inside the
    geometry; ``edge`` is 1 on every cell a polygon boundary passes through (8-connected
    line drawing, then dilated by one cell so it surely covers every cell the boundary
    touches). Outside ``edge`` a cell is wholly inside or wholly outside, so ``filled``
    answers exactly for any point in it.
    """
    shift = 8
    filled = np.zeros(shape, np.uint8)
    edge = np.zeros(shape, np.uint8)
    # Largest first: an island in a hole of a bigger polygon is drawn after the hole.
    polys = sorted(_polygons(geom), key=lambda p: -p.area)
    for p in polys:
        ext = _to_pixels(np.asarray(p.exterior.coords), origin_xy_m, cell_m, shift)
        cv2.fillPoly(filled, [ext], 1, lineType=cv2.LINE_8, shift=shift)
        holes = [_to_pixels(np.asarray(r.coords), origin_xy_m, cell_m, shift) for r in p.interiors]
        if holes:
            cv2.fillPoly(filled, holes, 0, lineType=cv2.LINE_8, shift=shift)
        cv2.polylines(edge, [ext, *holes], True, 1, lineType=cv2.LINE_8, shift=shift)
    edge = cv2.dilate(edge, np.ones((3, 3), np.uint8))
    return filled, edge


@dataclass
class Chart:
    """A navigability grid in local metres with the geometry it came from.

    Attributes:
        name: the chart's name (a named area's key, or a file stem).
        grid: uint8 (ny, nx), 1 = land/forbidden, row 0 = southern edge; includes point
            hazards (each stamped with its radius).
        origin_xy_m: (x, y) of the SW corner of cell [0, 0], metres.
        cell_m: cell size, metres.
        land: dry land (shapely, local metres) - the scene's island meshes.
        forbidden: everything the hull must not enter (land, shallows, no data).
        hazards: point hazards (cylinders).
        georef: ``None`` or an object with ``to_xy(lon, lat)`` / ``to_lonlat(x, y)``.
        provenance: where the data came from, projection and its error, licence notes.
        default_start / default_goal: (x_m, y_m) on water for named areas, else None.
        title: a human title ("Strait of Dover").
        walled: True where the chart's edge is a physical wall (Env-Train's frame).
    """

    name: str
    grid: np.ndarray
    origin_xy_m: tuple[float, float]
    cell_m: float
    land: object
    forbidden: object
    hazards: list[PointHazard]
    georef: object | None
    provenance: dict
    default_start: tuple[float, float] | None = None
    default_goal: tuple[float, float] | None = None
    title: str = ""
    walled: bool = False
    _filled: np.ndarray | None = field(default=None, repr=False)
    _edge: np.ndarray | None = field(default=None, repr=False)
    _clearance: np.ndarray | None = field(default=None, repr=False)

    @classmethod
    def from_geometry(
        cls,
        name: str,
        *,
        bounds_xy: tuple[float, float, float, float],
        cell_m: float,
        land,
        forbidden,
        hazards=(),
        georef=None,
        provenance=None,
        **kwargs,
    ) -> Chart:
        """Rasterise ``forbidden`` (and stamp the hazards) over ``bounds_xy``."""
        xmin, ymin, xmax, ymax = (float(v) for v in bounds_xy)
        if not all(abs(v) <= MAX_EXTENT_M for v in (xmin, ymin, xmax, ymax)):
            raise ChartError(
                f"chart {name!r}: bounds {bounds_xy} must be finite and within +-{MAX_EXTENT_M:g} m"
            )
        ny, nx = check_grid_size(xmax - xmin, ymax - ymin, cell_m)
        frame = box(xmin, ymin, xmin + nx * cell_m, ymin + ny * cell_m)
        forbidden = shapely.make_valid(forbidden).intersection(frame)
        land = shapely.make_valid(land).intersection(frame)
        filled, edge = rasterise(forbidden, (xmin, ymin), cell_m, (ny, nx))
        grid = filled | edge & _touches(forbidden, (xmin, ymin), cell_m, edge)
        hazards = list(hazards)
        for h in hazards:
            if not (
                0 < h.radius_m <= MAX_EXTENT_M
                and abs(h.x_m) <= MAX_EXTENT_M
                and abs(h.y_m) <= MAX_EXTENT_M
            ):
                raise ChartError(
                    f"chart {name!r}: hazard {h.name or h.kind!r} at ({h.x_m}, {h.y_m}) m, "
                    f"radius {h.radius_m} m: needs finite coordinates within +-{MAX_EXTENT_M:g} m "
                    "and a radius in (0, that]"
                )
            c = (h.x_m - xmin) / cell_m - 0.5
            r = (h.y_m - ymin) / cell_m - 0.5
            rad = max(h.radius_m / cell_m, 0.5)
            if c + rad < -1 or r + rad < -1 or c - rad > nx + 1 or r - rad > ny + 1:
                continue  # wholly off the grid: nothing to stamp
            if rad > 4.0 * (nx + ny) or max(abs(c), abs(r)) > 4.0 * (nx + ny):
                # OpenCV takes int32 pixel coordinates (<< 8 for the sub-pixel shift): a disc
                # far bigger than the grid is stamped by distance instead.
                rows, cols = np.ogrid[:ny, :nx]
                grid[(cols - c) ** 2 + (rows - r) ** 2 <= rad**2] = 1
                continue
            cv2.circle(
                grid,
                (int(round(c * 256)), int(round(r * 256))),
                int(round(rad * 256)),
                1,
                thickness=-1,
                lineType=cv2.LINE_8,
                shift=8,
            )
        prov = dict(provenance or {})
        prov.setdefault("grid", f"{ny} x {nx} cells of {cell_m:g} m")
        return cls(
            name=name,
            grid=grid.astype(np.uint8),
            origin_xy_m=(xmin, ymin),
            cell_m=float(cell_m),
            land=land,
            forbidden=forbidden,
            hazards=hazards,
            georef=georef,
            provenance=prov,
            _filled=filled,
            _edge=edge,
            **kwargs,
        )

    # -- geometry queries ---------------------------------------------------------------
    @property
    def shape(self) -> tuple[int, int]:
        return self.grid.shape

    @property
    def bounds_xy(self) -> tuple[float, float, float, float]:
        """(xmin, ymin, xmax, ymax) of the grid, metres."""
        ny, nx = self.grid.shape
        x0, y0 = self.origin_xy_m
        return (x0, y0, x0 + nx * self.cell_m, y0 + ny * self.cell_m)

    def cell_of(self, x_m, y_m):
        """(row, col) of the cell holding (x, y); arrays in, int arrays out (unclipped)."""
        x0, y0 = self.origin_xy_m
        col = np.floor((np.asarray(x_m, float) - x0) / self.cell_m).astype(np.int64)
        row = np.floor((np.asarray(y_m, float) - y0) / self.cell_m).astype(np.int64)
        return row, col

    def cell_centre(self, row, col):
        """(x, y) metres of a cell centre."""
        x0, y0 = self.origin_xy_m
        return (
            x0 + (np.asarray(col, float) + 0.5) * self.cell_m,
            y0 + (np.asarray(row, float) + 0.5) * self.cell_m,
        )

    def land_clearance_m(self, x_m: float, y_m: float) -> float:
        """A lower bound of the distance from (x, y) to anything :meth:`land_mask_xy` calls
        land (land, forbidden water, the chart's edge), metres; 0 on or next to it.

        From an exact Euclidean distance transform of the cells that hold land or a boundary,
        computed once per chart, less the cell-centre slack on both ends (one cell diagonal),
        so ``land_clearance_m(x, y) > r`` guarantees no land within ``r`` of (x, y)."""
        if self._clearance is None:
            blocked = self._filled.astype(bool) | self._edge.astype(bool)
            free = np.pad(~blocked, 1, constant_values=False).astype(np.uint8)  # edge = land
            dist = cv2.distanceTransform(free, cv2.DIST_L2, cv2.DIST_MASK_PRECISE)
            self._clearance = dist[1:-1, 1:-1] * self.cell_m
        x0, y0 = self.origin_xy_m
        col = math.floor((x_m - x0) / self.cell_m)
        row = math.floor((y_m - y0) / self.cell_m)
        ny, nx = self._clearance.shape
        if not (0 <= row < ny and 0 <= col < nx):
            return 0.0
        return max(0.0, float(self._clearance[row, col]) - math.sqrt(2.0) * self.cell_m)

    def land_mask_xy(self, xs, ys) -> np.ndarray:
        """True where (x, y) lies in forbidden water or on land (true geometry, not
        inflated, point hazards excluded) or off the chart. Vectorised and exact: cells
        away from a boundary answer from the raster, boundary cells from the geometry."""
        if isinstance(xs, (int, float)) and isinstance(ys, (int, float)):
            return np.bool_(self._land_at(float(xs), float(ys)))
        xs = np.asarray(xs, dtype=float)
        ys = np.asarray(ys, dtype=float)
        xs_f, ys_f = np.broadcast_arrays(xs, ys)
        xs_f = xs_f.ravel()
        ys_f = ys_f.ravel()
        row, col = self.cell_of(xs_f, ys_f)
        ny, nx = self.grid.shape
        inside = (row >= 0) & (row < ny) & (col >= 0) & (col < nx)
        out = np.ones(xs_f.shape, bool)
        r = row[inside]
        c = col[inside]
        res = self._filled[r, c].astype(bool)
        near = self._edge[r, c].astype(bool)
        if near.any():
            ii = np.flatnonzero(inside)[near]
            res[near] = shapely.contains_xy(self._prepared(), xs_f[ii], ys_f[ii])
        out[inside] = res
        return out.reshape(np.broadcast(xs, ys).shape)

    def __post_init__(self):
        if self._filled is None or self._edge is None:  # built directly, not via from_geometry
            self._filled, self._edge = rasterise(
                self.forbidden, self.origin_xy_m, self.cell_m, self.grid.shape
            )

    def _land_at(self, x: float, y: float) -> bool:
        # One point, once per control step in the simulator: plain floats, no arrays.
        col = math.floor((x - self.origin_xy_m[0]) / self.cell_m)
        row = math.floor((y - self.origin_xy_m[1]) / self.cell_m)
        ny, nx = self.grid.shape
        if not (0 <= row < ny and 0 <= col < nx):
            return True
        if not self._edge[row, col]:
            return bool(self._filled[row, col])
        return bool(shapely.contains_xy(self._prepared(), x, y))

    def _prepared(self):
        if not shapely.is_prepared(self.forbidden):
            shapely.prepare(self.forbidden)
        return self.forbidden

    def navigable_xy(self, x_m: float, y_m: float) -> bool:
        """True where a hull may be: on the chart, not forbidden, not in a point hazard."""
        if bool(self.land_mask_xy(x_m, y_m)):
            return False
        return not any(np.hypot(h.x_m - x_m, h.y_m - y_m) <= h.radius_m for h in self.hazards)

    def navigable_at(self, lon: float, lat: float) -> bool:
        """:meth:`navigable_xy` at a lon/lat (georeferenced charts only)."""
        if self.georef is None:
            raise ChartError(f"chart {self.name!r} has no georeference; use navigable_xy")
        x, y = self.georef.to_xy(lon, lat)
        return self.navigable_xy(x, y)

    def summary(self) -> str:
        ny, nx = self.grid.shape
        frac = float(self.grid.mean())
        return (
            f"{self.name}: {self.title or self.name}; {ny} x {nx} cells of {self.cell_m:g} m "
            f"({nx * self.cell_m / 1000:.1f} km x {ny * self.cell_m / 1000:.1f} km), "
            f"{100 * frac:.1f} % forbidden, {len(self.hazards)} point hazards"
        )


def _touches(geom, origin, cell_m, edge) -> np.ndarray:
    """For cells on the dilated edge band: 1 where the cell square meets ``geom``.

    Keeps the grid conservative (a coastline clipping a cell corner marks the cell)
    without marking the whole dilated band.
    """
    out = np.zeros_like(edge)
    rr, cc = np.nonzero(edge)
    if rr.size == 0 or geom.is_empty:
        return out
    x0, y0 = origin
    cells = shapely.box(
        x0 + cc * cell_m, y0 + rr * cell_m, x0 + (cc + 1) * cell_m, y0 + (rr + 1) * cell_m
    )
    tree = shapely.STRtree(cells)
    hit = tree.query(geom, predicate="intersects")
    if hit.ndim == 2:
        hit = hit[1]
    out[rr[hit], cc[hit]] = 1
    return out
