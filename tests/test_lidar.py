"""The 24-beam lidar in compiled scenes: cylinders, beam numbering, hulls, islands, bays."""

from __future__ import annotations

import math

import numpy as np
import pytest

pytest.importorskip("mujoco")
shapely = pytest.importorskip("shapely")

from shapely.geometry import LineString, Point, Polygon, box  # noqa: E402

from smasv_mj.chart import Chart, load  # noqa: E402
from smasv_mj.scene.compile import Cylinder, ShipSpec, compile_scene  # noqa: E402
from smasv_mj.sim import ShipPhysics  # noqa: E402
from smasv_mj.units import deg_to_rad, nm_to_m  # noqa: E402

CUTOFF = nm_to_m(3.5)


def _chart(land=None, half=20_000.0, cell=200.0):
    land = Polygon() if land is None else land
    return Chart.from_geometry(
        "test_sea", bounds_xy=(-half, -half, half, half), cell_m=cell, land=land, forbidden=land
    )


def _physics(chart, ships, obstacles=()):
    xml, assets = compile_scene(chart, ships, obstacles)
    ph = ShipPhysics.from_xml_string(xml, assets)
    ph.forward()
    return ph


def _beam_dir(heading: float, k: int) -> tuple[float, float]:
    """World (x east, y north) unit vector of beam k: 15 k deg clockwise from the bow."""
    b = heading + deg_to_rad(15.0 * k)
    return math.sin(b), math.cos(b)


@pytest.mark.parametrize("heading_deg", [0.0, 200.0])
def test_cylinder_of_radius_r_at_distance_d_reads_d_minus_r_on_its_beam_only(heading_deg):
    psi = deg_to_rad(heading_deg)
    d, r = 2500.0, 150.0
    for k in (0, 5, 12, 19):
        dx, dy = _beam_dir(psi, k)
        ph = _physics(
            _chart(),
            [ShipSpec("own", 300.0, -400.0, psi)],
            [Cylinder("ob01", 300.0 + d * dx, -400.0 + d * dy, r)],
        )
        ranges = ph.lidar_ranges("own")
        assert ranges[k] == pytest.approx(d - r, abs=0.05)
        assert np.all(np.delete(ranges, k) == CUTOFF)  # no hit reads the range limit


def test_beams_are_numbered_clockwise_from_the_bow():
    """Beam 6 is to starboard, 18 to port, 12 astern (for a ship heading east)."""
    psi = deg_to_rad(90.0)
    obstacles = [
        Cylinder("ahead", 1000.0, 0.0, 50.0),  # east
        Cylinder("stbd", 0.0, -1500.0, 50.0),  # south = starboard of an east-bound ship
        Cylinder("port", 0.0, 2000.0, 50.0),
        Cylinder("astern", -2500.0, 0.0, 50.0),
    ]
    ranges = _physics(_chart(), [ShipSpec("own", 0.0, 0.0, psi)], obstacles).lidar_ranges("own")
    assert ranges[[0, 6, 18, 12]] == pytest.approx([950.0, 1450.0, 1950.0, 2450.0], abs=0.05)


def test_own_hull_is_never_seen_other_hulls_are():
    ships = [
        ShipSpec("own", 0.0, 0.0, 0.0),
        ShipSpec("ts01", 0.0, 1500.0, 0.0),  # 1.5 km ahead, same heading
        ShipSpec("ts02", 9000.0, 0.0, 0.0),  # beyond the range limit
    ]
    ph = _physics(_chart(), ships)
    own, ts01, ts02 = (ph.lidar_ranges(n) for n in ("own", "ts01", "ts02"))
    assert 1400.0 < own[0] < 1500.0  # ts01's stern
    assert np.all(np.delete(own, 0) == CUTOFF)
    assert 1400.0 < ts01[12] < 1500.0  # own ship's bow, astern of ts01
    assert np.all(np.delete(ts01, 12) == CUTOFF)
    assert np.all(ts02 == CUTOFF)  # alone within its range: sees nothing, not itself


def _true_range(land, x, y, dx, dy, cutoff=CUTOFF):
    """Distance along a ray to the land geometry (exact, from the chart's polygons)."""
    ray = LineString([(x, y), (x + cutoff * dx, y + cutoff * dy)])
    hit = ray.intersection(land.boundary)
    if hit.is_empty:
        return cutoff
    return min(cutoff, Point(x, y).distance(hit))


def test_lidar_sees_into_a_concave_bay():
    """MuJoCo collides meshes by their convex hull, but rays see the true shape."""
    island = box(2000.0, -3000.0, 8000.0, 3000.0).difference(box(2000.0, -1000.0, 6000.0, 1000.0))
    chart = _chart(island)
    psi = deg_to_rad(90.0)  # heading east, into the bay's mouth at x = 2000
    ranges = _physics(chart, [ShipSpec("own", 0.0, 0.0, psi)]).lidar_ranges("own")
    assert ranges[0] == pytest.approx(6000.0, abs=1.0)  # the bay's back wall, not its mouth
    assert np.all(ranges[[0, 1, 23]] > 2500.0)


def test_island_ranges_match_the_chart_geometry_on_a_coastline():
    """Strait of Dover: every beam agrees with the exact ray/coastline distance to within the
    scene's coastline simplification (half a 100 m cell, at least 50 m)."""
    chart = load("dover")
    tol = max(0.5 * chart.cell_m, 50.0)
    land = chart.land
    # Deterministic water points 1-3 km off the coast near the default start.
    rng = np.random.default_rng(3)
    x0, y0 = chart.default_start
    points = []
    while len(points) < 3:
        x, y = x0 + rng.uniform(-25_000, 25_000), y0 + rng.uniform(-25_000, 25_000)
        if chart.navigable_xy(x, y) and 1000.0 < land.distance(Point(x, y)) < 3000.0:
            points.append((x, y))
    ships = [ShipSpec(f"ts{i:02d}", x, y, deg_to_rad(37.0 * i)) for i, (x, y) in enumerate(points)]
    ships[0] = ShipSpec("own", *points[0], 0.0)
    ph = _physics(chart, ships)
    hits = 0
    for s in ships:
        ranges = ph.lidar_ranges(s.name)
        for k in range(24):
            dx, dy = _beam_dir(s.heading_rad, k)
            want = _true_range(land, s.x_m, s.y_m, dx, dy)
            ray = LineString([(s.x_m, s.y_m), (s.x_m + CUTOFF * dx, s.y_m + CUTOFF * dy)])
            if any(ray.distance(Point(o.x_m, o.y_m)) < 150.0 for o in ships if o is not s):
                continue  # this beam may see another hull; hulls are tested above
            if want < CUTOFF - 2 * tol:
                hits += 1
                assert ranges[k] == pytest.approx(want, abs=tol + 5.0), (s.name, k)
            elif want == CUTOFF:
                # No land on the exact ray: a hit is allowed only within the simplification.
                assert ranges[k] == CUTOFF or _grazes(land, s, dx, dy, ranges[k], tol)
    assert hits >= 10  # the test looks at real coastline, not open water


def _grazes(land, s, dx, dy, r, tol):
    return land.distance(Point(s.x_m + r * dx, s.y_m + r * dy)) <= tol + 5.0


def test_bench_lidar_runs_small(capsys):
    from smasv_mj.bench import lidar as bench

    out = bench.measure(scenes=("env_train",), control_steps=5, repeats=1)
    row = out["scenes"]["env_train"]
    assert row["substeps_per_control_step"] == round(bench.CONTROL_DT_S / bench.PHYSICS_DT_S)
    assert row["once_per_control_step_us"] > 0.0
    assert row["every_substep_us_per_control_step"] >= 0.0  # a difference: noisy on 5 steps
    assert row["step_us_lidar_every_substep"] > 0.0 and row["geoms"] > 0


def test_one_sensor_pass_per_control_step_reads_what_mj_forward_reads():
    """The bench's 'once per control step' recipe: sensors off in the substeps, then
    mj_kinematics + mj_sensorPos gives the readings a full mj_forward would."""
    import mujoco

    psi = deg_to_rad(30.0)
    obstacles = [
        Cylinder(f"ob{k}", 3000.0 * math.sin(0.4 * k), 3000.0 * math.cos(0.4 * k), 80.0)
        for k in range(12)
    ]
    ph = _physics(_chart(), [ShipSpec("own", 0.0, 0.0, psi)], obstacles)
    ph.set_pose("own", 0.0, 0.0, psi, 6.17)
    m, d = ph.model.ptr, ph.data.ptr
    m.opt.disableflags |= int(mujoco.mjtDisableBit.mjDSBL_SENSOR)
    ph.step(400)  # 20 s with the hull's forces: 123 m on
    stale = ph.lidar_ranges("own").copy()
    m.opt.disableflags &= ~int(mujoco.mjtDisableBit.mjDSBL_SENSOR)
    mujoco.mj_kinematics(m, d)
    mujoco.mj_sensorPos(m, d)
    once = ph.lidar_ranges("own").copy()
    mujoco.mj_forward(m, d)
    full = ph.lidar_ranges("own")
    assert np.array_equal(once, full)
    assert np.sum(full < CUTOFF) >= 2  # grazing hits that depend on the new position
    assert not np.array_equal(stale, full)  # without the pass the readings are old


@pytest.mark.parametrize("k", [0, 3, 6, 10, 12, 17])
def test_beam_hull_extent_is_where_a_cylinder_on_that_beam_touches_the_hull(k):
    """Range minus ``beam_hull_extent_m`` is the hull's gap along the beam: a thin post
    (0.2 m radius, so its nearest point to the hull is on the beam) is clear of the collision
    box 1 m beyond it and in contact 1 m inside it."""
    from smasv_mj.scene.hull import beam_hull_extent_m

    extent = beam_hull_extent_m()
    assert extent[0] == pytest.approx(58.0) and extent[6] == pytest.approx(9.0)
    psi, r = deg_to_rad(30.0), 0.2
    for margin, touching in ((1.0, False), (-1.0, True)):
        d = r + extent[k] + margin
        dx, dy = _beam_dir(psi, k)
        obstacle = Cylinder("ob01", d * dx, d * dy, r)
        ph = _physics(_chart(), [ShipSpec("own", 0.0, 0.0, psi)], [obstacle])
        assert ph.lidar_ranges("own")[k] - extent[k] == pytest.approx(margin, abs=0.05)
        assert (ph.data.ncon > 0) == touching, (k, margin)
