"""Scene compiler: every area compiles; names, cameras, determinism; rays see the true coast
(into a bay); hazards collide with hulls, islands do not."""

from __future__ import annotations

import math

import numpy as np
import pytest
from shapely.geometry import box

mujoco = pytest.importorskip("mujoco")

from smasv_mj import chart, planning  # noqa: E402
from smasv_mj.chart import Chart  # noqa: E402
from smasv_mj.chart.areas import CHARTS_DIR  # noqa: E402
from smasv_mj.scene import Cylinder, ShipSpec, compile_scene, route_start  # noqa: E402

ENC = CHARTS_DIR / "enc" / "US4MD81M" / "US4MD81M.000"
AREAS = [n for n in chart.list_charts() if n != "chesapeake" or ENC.exists()]
MAX_FACES = 30_000
"""Ceiling on island triangles per scene: past it the 24 beams cost more than ~60 us."""


def _model(xml_assets):
    xml, assets = xml_assets
    return mujoco.MjModel.from_xml_string(xml, assets)


def _ranges(m, d, ship="own"):
    adr = m.sensor(f"{ship}/rf_00").adr[0]
    return d.sensordata[adr : adr + 24].copy()


@pytest.fixture(scope="module")
def scenes():
    out = {}
    for n in AREAS:
        c = chart.load(n)
        r = planning.plan_route(c)
        ships = [route_start(c, r), ShipSpec("ts01", *r.waypoints[-1], math.pi)]
        out[n] = (
            c,
            compile_scene(c, ships, [Cylinder("unknown_1", *np.mean(r.waypoints[:2], 0), 30.0)]),
        )
    return out


@pytest.mark.parametrize("name", AREAS)
def test_every_named_area_compiles_steps_and_names_everything(scenes, name):
    c, xa = scenes[name]
    m = _model(xa)
    d = mujoco.MjData(m)
    for _ in range(5):
        mujoco.mj_step(m, d)
    assert all(w.number == 0 for w in d.warning), name
    for kind, count in (("geom", m.ngeom), ("body", m.nbody - 1), ("sensor", m.nsensor)):
        names = [getattr(m, kind)(i + (kind == "body")).name for i in range(count)]
        assert all(names) and len(set(names)) == len(names), (name, kind)
    assert {m.camera(i).name for i in range(m.ncam)} >= {"top", "chase"}
    assert m.nsensor == 48  # 24 beams on each of the two hulls
    assert int(m.mesh_facenum.sum()) <= MAX_FACES, name
    assert m.vis.map.znear * m.stat.extent < 5.0  # the near plane stays within 5 m


def test_compile_is_deterministic():
    c = chart.load("dover")
    ships = [ShipSpec("own", *c.default_start, 0.3)]
    assert compile_scene(c, ships) == compile_scene(c, ships)


def _bay_chart() -> Chart:
    # A U-shaped island open to the south: outer 2 km x 2 km, bay 800 m wide, 1.5 km deep.
    outer = box(-1000, 1000, 1000, 3000)
    bay = box(-400, 900, 400, 2500)
    land = outer.difference(bay)
    return Chart.from_geometry(
        "bay", bounds_xy=(-5000, -5000, 5000, 5000), cell_m=20.0, land=land, forbidden=land
    )


def test_rangefinder_sees_into_a_concave_bay_not_its_convex_hull():
    c = _bay_chart()
    outside = ShipSpec("own", 0.0, 0.0, 0.0)  # heading north, looking into the bay mouth
    m = _model(compile_scene(c, [outside], tolerance_m=1.0))
    d = mujoco.MjData(m)
    mujoco.mj_forward(m, d)
    rng = _ranges(m, d)
    assert rng[0] == pytest.approx(2500.0, abs=0.5)  # the bay's back wall, not y = 1000
    # 15 deg to starboard the beam meets the bay's east side wall at x = 400.
    assert rng[1] == pytest.approx(400.0 / math.sin(math.radians(15)), rel=1e-3)
    inside = ShipSpec("own", 0.0, 2000.0, math.pi / 2)  # in the bay, heading east
    m = _model(compile_scene(c, [inside], tolerance_m=1.0))
    d = mujoco.MjData(m)
    mujoco.mj_forward(m, d)
    rng = _ranges(m, d)
    assert rng[0] == pytest.approx(400.0, abs=0.5)  # east side wall
    assert rng[12] == pytest.approx(400.0, abs=0.5)  # west side wall (astern)
    assert rng[18] == pytest.approx(500.0, abs=0.5)  # port = north: the back wall
    assert not c.land_mask_xy(0.0, 2000.0)  # and the bay is water for grounding


def test_rangefinder_hits_a_chart_island_at_the_distance_the_geometry_gives():
    c = chart.load("dover")
    x, y = c.georef.to_xy(1.3, 51.0)  # mid-strait
    m = _model(compile_scene(c, [ShipSpec("own", x, y, math.radians(300.0))], lidar_range_m=1e6))
    d = mujoco.MjData(m)
    mujoco.mj_forward(m, d)
    rng = _ranges(m, d)
    # Beam 0 heads 300 deg (towards Dungeness): march along it on the simplified land.
    from shapely.geometry import LineString

    from smasv_mj.scene.islands import land_pieces

    pieces = [p for tile in land_pieces(c.land, tolerance_m=50.0, tile_m=4000.0) for p in tile]
    psi = math.radians(300.0)
    ray = LineString([(x, y), (x + 1e5 * math.sin(psi), y + 1e5 * math.cos(psi))])
    hits = [ray.intersection(p.exterior) for p in pieces if ray.intersects(p)]
    pts = [pt for h in hits for pt in getattr(h, "geoms", [h])]
    expected = min(math.hypot(pt.x - x, pt.y - y) for pt in pts)
    assert rng[0] == pytest.approx(expected, abs=1.0)


def test_hazard_cylinders_collide_with_hulls_and_islands_do_not():
    c = chart.load("env_train")
    h = c.hazards[0]
    m = _model(compile_scene(c, [ShipSpec("own", h.x_m, h.y_m - h.radius_m - 5.0, 0.0)]))
    d = mujoco.MjData(m)
    mujoco.mj_forward(m, d)
    pairs = {
        frozenset((m.geom(con.geom1).name, m.geom(con.geom2).name)) for con in d.contact[: d.ncon]
    }
    assert frozenset(("own/hull", "hazard_000")) in pairs
    bay = _bay_chart()
    m = _model(compile_scene(bay, [ShipSpec("own", 700.0, 1000.0, 0.0)]))  # bow on land
    d = mujoco.MjData(m)
    mujoco.mj_forward(m, d)
    assert bay.land_mask_xy(700.0, 1040.0)
    assert d.ncon == 0  # grounding is the chart's job (land_mask_xy), not a contact
    assert all(
        m.geom(i).contype == 0 for i in range(m.ngeom) if m.geom(i).name.startswith("island")
    )


def test_walled_training_sea_has_colliding_walls_and_nine_cylinders():
    c = chart.load("env_train")
    m = _model(compile_scene(c, [ShipSpec("own", 0.0, 0.0, math.pi / 2)]))
    names = [m.geom(i).name for i in range(m.ngeom)]
    assert sum(n.startswith("hazard_") for n in names) == 9
    assert {"wall_n", "wall_s", "wall_e", "wall_w"} <= set(names)
    assert m.geom("wall_e").contype == 1
