"""Charts: named areas, GSHHG, the NOAA ENC, images, projection, and bad input."""

from __future__ import annotations

from pathlib import Path

import cv2
import numpy as np
import pytest
import shapely

from smasv_mj import chart
from smasv_mj.chart import ChartError
from smasv_mj.chart.areas import CHARTS_DIR, read_area

ENC = CHARTS_DIR / "enc" / "US4MD81M" / "US4MD81M.000"
needs_enc = pytest.mark.skipif(not ENC.exists(), reason=f"NOAA ENC not found at {ENC}")
GSHHG_AREAS = [
    n for n in chart.list_charts() if read_area(CHARTS_DIR / f"{n}.toml")["source"] == "gshhg"
]


@pytest.fixture(scope="module")
def charts():
    names = [n for n in chart.list_charts() if n != "chesapeake" or ENC.exists()]
    return {n: chart.load(n) for n in names}


def test_the_ten_named_areas_exist():
    assert set(chart.list_charts()) == {
        "malacca",
        "bismarck",
        "balearic",
        "tyrrhenian",
        "tartary",
        "djibouti",
        "dover",
        "mozambique",
        "env_train",
        "chesapeake",
    }


def test_every_area_has_its_default_start_and_goal_on_navigable_water(charts):
    for name, c in charts.items():
        assert c.default_start is not None and c.default_goal is not None, name
        assert c.navigable_xy(*c.default_start), name
        assert c.navigable_xy(*c.default_goal), name
        assert c.grid.dtype == np.uint8 and set(np.unique(c.grid)) <= {0, 1}, name


@pytest.mark.parametrize("name", GSHHG_AREAS)
def test_known_points_are_water_or_land_and_global_land_mask_agrees(charts, name):
    globe = pytest.importorskip("global_land_mask.globe")
    cfg = read_area(CHARTS_DIR / f"{name}.toml")
    c = charts[name]
    assert len(cfg["water_lonlat"]) >= 3 and len(cfg["land_lonlat"]) >= 3
    for lon, lat in cfg["water_lonlat"]:
        assert c.navigable_at(lon, lat), (name, lon, lat)
        assert not globe.is_land(lat, lon), (name, lon, lat, "global-land-mask says land")
    for lon, lat in cfg["land_lonlat"]:
        assert not c.navigable_at(lon, lat), (name, lon, lat)
        assert globe.is_land(lat, lon), (name, lon, lat, "global-land-mask says water")


def test_grid_rows_run_south_to_north(charts):
    c = charts["dover"]
    # England (north-west of the box) is land in the top-left, France at the bottom right.
    x, y = c.georef.to_xy(0.9, 51.3)
    r, col = c.cell_of(x, y)
    assert r > c.grid.shape[0] // 2 and c.grid[r, col] == 1
    x, y = c.georef.to_xy(2.2, 50.65)
    r, col = c.cell_of(x, y)
    assert r < c.grid.shape[0] // 2 and c.grid[r, col] == 1


def test_land_mask_xy_is_exact_against_the_geometry(charts):
    c = charts["dover"]
    rng = np.random.default_rng(0)
    x0, y0, x1, y1 = c.bounds_xy
    xs = rng.uniform(x0, x1, 20000)
    ys = rng.uniform(y0, y1, 20000)
    np.testing.assert_array_equal(c.land_mask_xy(xs, ys), shapely.contains_xy(c.forbidden, xs, ys))
    scalar = [
        bool(c.land_mask_xy(float(x), float(y))) for x, y in zip(xs[:500], ys[:500], strict=True)
    ]
    np.testing.assert_array_equal(scalar, shapely.contains_xy(c.forbidden, xs[:500], ys[:500]))
    assert c.land_mask_xy(x1 + 10.0, y0 + 10.0)  # off the chart counts as forbidden


def test_transverse_mercator_matches_geoconvert_utm_reference():
    # GeographicLib's GeoConvert example: 33.3 N 44.4 E -> UTM 38N 444140.54 3684706.36.
    from smasv_mj.chart.georef import _tm_forward

    e, n = _tm_forward(44.4, 33.3, 45.0, 0.9996)
    assert abs(e + 500000.0 - 444140.54) < 0.01 and abs(n - 3684706.36) < 0.01


def test_projection_round_trips_and_reports_its_scale_error(charts):
    c = charts["tartary"]
    lon, lat = np.array([139.0, 141.2, 142.9]), np.array([45.6, 48.0, 50.9])
    x, y = c.georef.to_xy(lon, lat)
    lon2, lat2 = c.georef.to_lonlat(x, y)
    np.testing.assert_allclose(lon2, lon, atol=1e-7)
    np.testing.assert_allclose(lat2, lat, atol=1e-7)
    assert "%" in c.provenance["max_scale_error"]
    assert "transverse Mercator" in c.provenance["projection"]


@needs_enc
def test_enc_update_files_are_applied():
    import pyogrio

    counts = {
        u: len(pyogrio.raw.read(str(ENC), layer="WRECKS", UPDATES=u)[2])
        for u in ("APPLY", "IGNORE")
    }
    assert counts["APPLY"] != counts["IGNORE"]  # update .001-.003 adds a wreck
    c = chart.load("chesapeake")
    assert "US4MD81M.003" in c.provenance["source"]
    assert "NOT FOR NAVIGATION" in c.provenance["origin"]


@needs_enc
def test_enc_deep_channel_is_navigable_and_shoals_and_land_are_not(charts):
    c = charts["chesapeake"]
    assert c.provenance["safety_depth_m"] == pytest.approx(6.8)
    for lon, lat in [(-76.45, 38.6), (-76.44, 38.7), (-76.42, 38.9)]:  # the bay's deep channel
        assert c.navigable_at(lon, lat)
    # Tilghman Island Harbor Channel: a charted dredged channel of 1.2 m - too shallow here.
    assert not c.navigable_at(*_dredged_point("Tilghman Island Harbor Channel"))
    # Land (LNDARE) is in both the land and the forbidden geometry.
    for lon, lat in [(-76.55, 38.55), (-76.15, 38.8), (-76.55, 38.9)]:
        x, y = c.georef.to_xy(lon, lat)
        assert c.land.contains(shapely.Point(x, y)) and not c.navigable_xy(x, y)


def _dredged_point(name: str) -> tuple[float, float]:
    """A point inside the named dredged area (DRGARE) of the ENC, lon/lat."""
    import pyogrio

    meta, _, geoms, fields = pyogrio.raw.read(str(ENC), layer="DRGARE", UPDATES="APPLY")
    names = dict(zip(meta["fields"], fields, strict=True))["OBJNAM"]
    (k,) = [i for i, n in enumerate(names) if n == name]
    p = shapely.from_wkb(geoms[k]).representative_point()
    return p.x, p.y


@needs_enc
def test_enc_dredged_channel_opens_for_a_shallow_draft():
    c = chart.from_s57("small_craft", ENC, cell_m=100.0, safety_depth_m=1.0)
    assert c.navigable_at(*_dredged_point("Tilghman Island Harbor Channel"))  # dredged 1.2 m
    assert not c.navigable_at(*_dredged_point("Parker Creek Channel"))  # dredged 0.9 m


def test_truncated_or_foreign_s57_files_give_clear_errors(tmp_path):
    if ENC.exists():
        cut = tmp_path / "CUT.000"
        cut.write_bytes(ENC.read_bytes()[: ENC.stat().st_size // 2])
        with pytest.raises(ChartError, match="truncated or corrupt"):
            chart.from_s57("cut", cut, cell_m=100.0)
    junk = tmp_path / "JUNK.000"
    junk.write_bytes(b"this is not an ISO 8211 file" * 4)
    with pytest.raises(ChartError, match="not an S-57 cell"):
        chart.from_s57("junk", junk, cell_m=100.0)
    empty = tmp_path / "EMPTY.000"
    empty.write_bytes(b"")
    with pytest.raises(ChartError, match="too short"):
        chart.from_s57("empty", empty, cell_m=100.0)


def _island_png(path: Path) -> None:
    img = np.full((200, 300), 235, np.uint8)  # light water
    cv2.rectangle(img, (200, 20), (260, 80), 30, -1)  # dark land, top right of the picture
    cv2.putText(img, "12", (40, 150), cv2.FONT_HERSHEY_PLAIN, 0.6, 120, 1)  # a sounding
    cv2.imwrite(str(path), img)


def test_chart_image_thresholds_land_and_puts_the_bottom_row_south(tmp_path):
    p = tmp_path / "chart.png"
    _island_png(p)
    c = chart.from_image("img", p, metres_per_pixel=10.0)
    assert c.grid.shape == (200, 300)
    # The square spans picture rows 20-80 from the top = grid rows 119-179 from the south.
    assert c.grid[150, 230] == 1 and c.grid[50, 230] == 0
    assert c.grid[200 - 150, 45] == 0  # the small sounding label was cleaned away
    assert not c.navigable_xy(2305.0, 1505.0) and c.navigable_xy(500.0, 500.0)


def test_empty_or_non_image_files_give_clear_errors(tmp_path):
    empty = tmp_path / "empty.png"
    empty.write_bytes(b"")
    with pytest.raises(ChartError, match="empty"):
        chart.from_image("e", empty, metres_per_pixel=10.0)
    text = tmp_path / "notes.png"
    text.write_text("not a picture")
    with pytest.raises(ChartError, match="not an image"):
        chart.from_image("t", text, metres_per_pixel=10.0)


@pytest.mark.parametrize(
    "box, match",
    [
        ((0.0, 95.0, 1.0, 96.0), "latitudes"),
        ((179.0, 10.0, 181.0, 11.0), "longitudes"),
        ((1.0, 50.0, 1.0, 51.0), "zero or negative size"),
        ((2.0, 51.0, 1.0, 50.0), "zero or negative size"),
    ],
)
def test_bad_bounding_boxes_are_refused(box, match):
    with pytest.raises(ChartError, match=match):
        chart.from_gshhg("bad", *box, cell_m=500.0)


def test_absurd_resolution_is_refused_by_the_memory_guard():
    with pytest.raises(ChartError, match="above the limit"):
        chart.from_gshhg("dover_1m", 0.8, 50.6, 2.3, 51.4, cell_m=1.0)


@pytest.mark.parametrize(
    "text, match",
    [
        ('title = "x"\nsource = "gshhg"\ncellsize = 100\n', "unknown key 'cellsize'"),
        ('title = "x"\nsource = "gshhx"\n', "source must be one of"),
        ('title = "x"\nsource = "gshhg"\ncell_m = "big"\n', "wrong type"),
        ('title = "x"\nsource = "gshhg"\ncell_m = 100.0\n', "missing required"),
        (
            'title = "x"\nsource = "gshhg"\ncell_m = 100.0\nbbox = [0, 50, 0, 51]\n'
            "start_lonlat = [0, 50]\ngoal_lonlat = [0, 50]\n",
            "zero or negative size",
        ),
        ("title = = 1\n", "not valid TOML"),
    ],
)
def test_area_files_with_wrong_keys_or_values_give_clear_errors(tmp_path, text, match):
    p = tmp_path / "area.toml"
    p.write_text(text)
    with pytest.raises(ChartError, match=match):
        chart.load(p, cache=False)


def test_area_default_on_land_is_refused(tmp_path):
    p = tmp_path / "landed.toml"
    p.write_text(
        'title = "x"\nsource = "gshhg"\ncell_m = 500.0\nbbox = [0.8, 50.6, 2.3, 51.4]\n'
        "start_lonlat = [0.9, 51.2]\ngoal_lonlat = [2.0, 51.25]\n"
    )
    with pytest.raises(ChartError, match="default start"):
        chart.load(p, cache=False)


def test_unknown_chart_name_lists_the_named_areas():
    with pytest.raises(ChartError, match="dover"):
        chart.load("atlantis")
