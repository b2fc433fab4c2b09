"""Chart images (an ECDIS screenshot or a scanned paper chart), as in the paper's Fig. 2:
grayscale -> threshold (Otsu by default) -> morphological clean-up -> 0/1 grid.

The user gives metres per pixel; the image's bottom row becomes the grid's row 0 (south).
An optional georeference maps the image's (x, y) metres to lon/lat.
"""

from __future__ import annotations

from pathlib import Path

import cv2
import numpy as np
import shapely
from shapely.geometry import Polygon

from smasv_mj.chart.core import MAX_GRID_CELLS, Chart, ChartError
from smasv_mj.inputs import check_regular_file, read_bytes

MAX_IMAGE_BYTES = 512 * 1024 * 1024
"""Largest chart image file read, bytes."""


def image_size(head: bytes) -> tuple[str, int, int] | None:
    """(format, width, height) from the first bytes of a PNG, JPEG, BMP or TIFF file, read
    without decoding it; None for any other format. Raises ValueError on a damaged header."""
    if head[:8] == b"\x89PNG\r\n\x1a\n":
        if len(head) < 24 or head[12:16] != b"IHDR":
            raise ValueError("PNG without an IHDR header")
        return "PNG", int.from_bytes(head[16:20], "big"), int.from_bytes(head[20:24], "big")
    if head[:2] == b"BM":
        if len(head) < 26:
            raise ValueError("BMP header truncated")
        w = int.from_bytes(head[18:22], "little", signed=True)
        h = int.from_bytes(head[22:26], "little", signed=True)
        return "BMP", abs(w), abs(h)
    if head[:2] == b"\xff\xd8":
        i = 2
        while i + 9 <= len(head):
            if head[i] != 0xFF:
                raise ValueError(f"JPEG marker expected at byte {i}")
            marker = head[i + 1]
            if marker == 0xFF:  # fill byte
                i += 1
                continue
            if marker in (0xD8, 0x01) or 0xD0 <= marker <= 0xD7:
                i += 2
                continue
            seg = int.from_bytes(head[i + 2 : i + 4], "big")
            if 0xC0 <= marker <= 0xCF and marker not in (0xC4, 0xC8, 0xCC):
                h = int.from_bytes(head[i + 5 : i + 7], "big")
                w = int.from_bytes(head[i + 7 : i + 9], "big")
                return "JPEG", w, h
            if seg < 2:
                raise ValueError(f"JPEG segment of length {seg} at byte {i}")
            i += 2 + seg
        raise ValueError("JPEG without a frame header in its first bytes")
    if head[:4] in (b"II*\x00", b"MM\x00*"):
        order = "little" if head[:2] == b"II" else "big"

        def u(off, n):
            if off + n > len(head):
                raise ValueError("TIFF header truncated")
            return int.from_bytes(head[off : off + n], order)

        ifd = u(4, 4)
        dims = {}
        for k in range(u(ifd, 2)):
            e = ifd + 2 + 12 * k
            tag, typ = u(e, 2), u(e + 2, 2)
            if tag in (256, 257):
                dims[tag] = u(e + 8, 2) if typ == 3 else u(e + 8, 4)
        if 256 not in dims or 257 not in dims:
            raise ValueError("TIFF without ImageWidth/ImageLength")
        return "TIFF", dims[256], dims[257]
    return None


def _read_gray(path: Path) -> np.ndarray:
    size = check_regular_file(path, "chart image", ChartError, max_bytes=MAX_IMAGE_BYTES)
    if size == 0:
        raise ChartError(f"chart image {path} is empty (0 bytes)")
    try:
        with open(path, "rb") as fh:
            head = fh.read(1 << 20)  # the header only: sizes are checked before decoding
    except OSError as exc:
        raise ChartError(f"{path}: cannot read the chart image: {exc.strerror or exc}") from None
    try:
        info = image_size(head)
    except ValueError as exc:
        raise ChartError(f"{path} is not an image OpenCV can decode: {exc}") from None
    if info is None:
        raise ChartError(
            f"{path} is not an image OpenCV can decode here: PNG, JPEG, BMP or TIFF expected"
        )
    fmt, w, h = info
    if w < 1 or h < 1 or w * h > MAX_GRID_CELLS:
        raise ChartError(
            f"{path}: a {w} x {h} px {fmt} gives {w * h:,} cells; allowed 1 to "
            f"{MAX_GRID_CELLS:,} (one cell a pixel)"
        )
    data = read_bytes(path, "chart image", ChartError, max_bytes=MAX_IMAGE_BYTES)
    img = cv2.imdecode(np.frombuffer(data, np.uint8), cv2.IMREAD_GRAYSCALE)
    if img is None or img.size == 0:
        raise ChartError(f"{path} is not an image OpenCV can decode (PNG, JPEG, ...)")
    if img.shape != (h, w):
        raise ChartError(
            f"{path}: decoded as {img.shape[1]} x {img.shape[0]} px, its header says {w} x {h}"
        )
    return img


def threshold(
    gray: np.ndarray, *, level: int | None = None, land_is_dark: bool = True, clean_px: int = 1
) -> np.ndarray:
    """Binary land mask (1 = land) of a grayscale image, top row first."""
    if level is None:
        _, binary = cv2.threshold(gray, 0, 1, cv2.THRESH_BINARY + cv2.THRESH_OTSU)
    else:
        _, binary = cv2.threshold(gray, int(level), 1, cv2.THRESH_BINARY)
    land = (binary == 0) if land_is_dark else (binary == 1)
    land = land.astype(np.uint8)
    if clean_px > 0:
        k = cv2.getStructuringElement(cv2.MORPH_ELLIPSE, (2 * clean_px + 1, 2 * clean_px + 1))
        # Opening drops speckle (labels, soundings); closing fills pinholes in land.
        land = cv2.morphologyEx(cv2.morphologyEx(land, cv2.MORPH_OPEN, k), cv2.MORPH_CLOSE, k)
    return land


def mask_to_polygons(mask_south_up: np.ndarray, cell_m: float, origin=(0.0, 0.0)):
    """Polygons (local metres) of a 0/1 mask whose row 0 is the south edge."""
    contours, hierarchy = cv2.findContours(
        mask_south_up.astype(np.uint8), cv2.RETR_CCOMP, cv2.CHAIN_APPROX_SIMPLE
    )
    if not contours:
        return Polygon()
    hierarchy = hierarchy[0]
    polys = []

    def to_xy(cnt):
        p = cnt.reshape(-1, 2).astype(float)
        return np.column_stack(
            [origin[0] + (p[:, 0] + 0.5) * cell_m, origin[1] + (p[:, 1] + 0.5) * cell_m]
        )

    for i, cnt in enumerate(contours):
        if hierarchy[i][3] != -1 or len(cnt) < 3:
            continue
        holes = []
        j = hierarchy[i][2]
        while j != -1:
            if len(contours[j]) >= 3:
                holes.append(to_xy(contours[j]))
            j = hierarchy[j][0]
        polys.append(shapely.make_valid(Polygon(to_xy(cnt), holes)))
    return shapely.union_all(polys) if polys else Polygon()


def from_image(
    name: str,
    path,
    *,
    metres_per_pixel: float,
    threshold_level: int | None = None,
    land_is_dark: bool = True,
    clean_px: int = 1,
    georef=None,
    **kwargs,
) -> Chart:
    """A Chart from a chart image: one grid cell per pixel, ``metres_per_pixel`` wide."""
    path = Path(path)
    if not (np.isfinite(metres_per_pixel) and 0 < metres_per_pixel <= 1.0e5):
        raise ChartError(
            f"{path}: metres_per_pixel must be in (0, 1e5] m, got {metres_per_pixel!r}"
        )
    gray = _read_gray(path)
    land_top_down = threshold(
        gray, level=threshold_level, land_is_dark=land_is_dark, clean_px=clean_px
    )
    land_mask = np.ascontiguousarray(land_top_down[::-1])
    ny, nx = land_mask.shape
    # Polygons follow the pixel outlines closely enough for meshes; the grid itself is the
    # thresholded image, exactly as the paper does.
    land = mask_to_polygons(land_mask, metres_per_pixel)
    chart = Chart.from_geometry(
        name,
        bounds_xy=(0.0, 0.0, nx * metres_per_pixel, ny * metres_per_pixel),
        cell_m=metres_per_pixel,
        land=land,
        forbidden=land,
        georef=georef,
        provenance={
            "source": f"chart image {path.name} ({nx} x {ny} px, {metres_per_pixel:g} m/px)",
            "threshold": "Otsu" if threshold_level is None else f"fixed {threshold_level}",
            "note": "not for navigation",
        },
        **kwargs,
    )
    # The grid is the image itself (row 0 = bottom row), not the re-rasterised outline.
    chart.grid = land_mask | chart.grid
    chart._filled = land_mask | chart._filled
    return chart
