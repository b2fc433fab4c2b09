"""Planning: A* optimality, pruning safety, and clear errors."""

from __future__ import annotations

import numpy as np
import pytest
import scipy.sparse as sp
from scipy.sparse import csgraph
from shapely.geometry import Point, box

from smasv_mj import chart, planning
from smasv_mj.chart import Chart
from smasv_mj.chart.areas import CHARTS_DIR
from smasv_mj.planning import PlanningError, astar, inflate, line_of_sight, path_cost, plan_route
from smasv_mj.planning.astar import SQRT2

ENC = CHARTS_DIR / "enc" / "US4MD81M" / "US4MD81M.000"


def dijkstra_cost(blocked, start, goal, diag, corner_cutting):
    """Brute force: scipy Dijkstra over the full 8-connected grid graph."""
    ny, nx = blocked.shape
    free = ~blocked.astype(bool)
    idx = np.arange(ny * nx).reshape(ny, nx)
    rows, cols, data = [], [], []
    for dr, dc in ((0, 1), (1, 0), (1, 1), (1, -1)):
        r0, r1 = slice(0, ny - dr), slice(dr, ny)
        c0, c1 = slice(max(0, -dc), nx - max(0, dc)), slice(max(0, dc), nx - max(0, -dc))
        m = free[r0, c0] & free[r1, c1]
        cost = 1.0
        if dr and dc:
            cost = diag
            if not corner_cutting:
                m &= free[r0, c1] & free[r1, c0]
        rows.append(idx[r0, c0][m])
        cols.append(idx[r1, c1][m])
        data.append(np.full(int(m.sum()), cost))
    g = sp.csr_matrix(
        (np.concatenate(data), (np.concatenate(rows), np.concatenate(cols))), shape=(ny * nx,) * 2
    )
    return float(csgraph.dijkstra(g, directed=False, indices=idx[start])[idx[goal]])


@pytest.mark.parametrize("pure", [False, True])
@pytest.mark.parametrize("corner_cutting", [False, True])
@pytest.mark.parametrize("diag", [SQRT2, 1.0])
def test_astar_cost_equals_brute_force_dijkstra_on_random_grids(pure, corner_cutting, diag):
    rng = np.random.default_rng(7)
    for _ in range(12):
        ny, nx = rng.integers(5, 40, size=2)
        blocked = (rng.random((ny, nx)) < rng.uniform(0.1, 0.45)).astype(np.uint8)
        free = np.argwhere(blocked == 0)
        if len(free) < 2:
            continue
        s, g = (tuple(free[i]) for i in rng.choice(len(free), 2, replace=False))
        ref = dijkstra_cost(blocked, s, g, diag, corner_cutting)
        res = astar(blocked, s, g, diag_cost=diag, corner_cutting=corner_cutting, pure=pure)
        if not np.isfinite(ref):
            assert res is None
            continue
        assert res.cost == pytest.approx(ref, abs=1e-9)
        assert path_cost(res.cells, diag) == pytest.approx(ref, abs=1e-9)
        assert tuple(res.cells[0]) == s and tuple(res.cells[-1]) == g
        assert not blocked[res.cells[:, 0], res.cells[:, 1]].any()


def test_astar_never_cuts_a_blocked_corner_by_default():
    blocked = np.array([[0, 1], [1, 0]], np.uint8)
    assert astar(blocked, (0, 0), (1, 1)) is None
    assert astar(blocked, (0, 0), (1, 1), corner_cutting=True).cost == pytest.approx(SQRT2)


@pytest.fixture(scope="module")
def routes():
    names = [n for n in chart.list_charts() if n != "chesapeake" or ENC.exists()]
    out = {}
    for n in names:
        c = chart.load(n)
        out[n] = (c, plan_route(c))
    return out


def test_pruned_routes_never_enter_inflated_land_and_keep_no_redundant_waypoint(routes):
    for name, (c, r) in routes.items():
        w = r.waypoints
        assert np.allclose(w[0], c.default_start) and np.allclose(w[-1], c.default_goal), name
        full = inflate(c, r.safe_distance_m)
        lifted = c.cell_m + r.safe_distance_m  # the planner lifts inflation this near the ends
        for a, b in zip(w[:-1], w[1:], strict=True):
            t = np.linspace(0, 1, max(2, int(np.hypot(*(b - a)) / (c.cell_m / 8))))
            pts = a + t[:, None] * (b - a)
            near_end = (np.hypot(*(pts - w[0]).T) <= lifted) | (
                np.hypot(*(pts - w[-1]).T) <= lifted
            )
            rr, cc = c.cell_of(pts[:, 0], pts[:, 1])
            assert not full[rr[~near_end], cc[~near_end]].any(), name
            assert not c.land_mask_xy(pts[:, 0], pts[:, 1]).any(), name
        for k in range(1, len(w) - 1):  # dropping any waypoint would cross blocked cells
            assert not line_of_sight(r.blocked, w[k - 1], w[k + 1], c.origin_xy_m, c.cell_m), name
        assert r.length_m <= r.grid_cost_m + 1e-6, name  # pruning only shortens


def test_env_train_route_keeps_the_safe_distance_from_every_cylinder(routes):
    c, r = routes["env_train"]
    w = r.waypoints
    for h in c.hazards:
        for a, b in zip(w[:-1], w[1:], strict=True):
            t = np.linspace(0, 1, 400)
            pts = a + t[:, None] * (b - a)
            clearance = np.hypot(pts[:, 0] - h.x_m, pts[:, 1] - h.y_m).min() - h.radius_m
            assert clearance >= r.safe_distance_m - c.cell_m, (h.name, clearance)


def test_georeferenced_routes_have_lonlat_waypoints(routes):
    c, r = routes["dover"]
    assert r.lonlat is not None and r.lonlat.shape == r.waypoints.shape
    assert r.lonlat[0] == pytest.approx((1.0, 50.75), abs=1e-6)
    assert routes["env_train"][1].lonlat is None


def _island_chart(lake: bool = False) -> Chart:
    land = box(4000, 4000, 6000, 6000)
    if lake:  # a ring of land enclosing water at (5000, 5000)
        land = land.buffer(1500).difference(Point(5000, 5000).buffer(1200))
    return Chart.from_geometry(
        "toy", bounds_xy=(0, 0, 10000, 10000), cell_m=50.0, land=land, forbidden=land
    )


def test_start_or_goal_on_land_or_off_chart_says_which():
    c = _island_chart()
    with pytest.raises(PlanningError, match="start .* on land"):
        plan_route(c, (5000, 5000), (500, 500))
    with pytest.raises(PlanningError, match="goal .* on land"):
        plan_route(c, (500, 500), (5000, 5000))
    with pytest.raises(PlanningError, match="goal .* off the chart"):
        plan_route(c, (500, 500), (20000, 500))


def test_unreachable_goal_says_no_route():
    c = _island_chart(lake=True)
    assert c.navigable_xy(5000, 5000)  # water inside the ring
    with pytest.raises(PlanningError, match="no route"):
        plan_route(c, (500, 500), (5000, 5000))


def test_route_around_an_island_is_near_the_true_shortest_path():
    c = _island_chart()
    r = plan_route(c, (1000, 5000), (9000, 5000), safe_distance_m=500.0)
    # Around a 2 km square grown by 500 m: the taut string is at least 8 km + detour.
    straight = 8000.0
    assert r.length_m > straight
    assert r.length_m < 1.05 * (2 * np.hypot(3000, 1500 + 50) + 2000)
    assert 3 <= len(r.waypoints) <= 5


def test_planning_module_imports_no_mujoco():
    import subprocess
    import sys

    code = "import sys, smasv_mj.planning, smasv_mj.chart; print('mujoco' in sys.modules)"
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True)
    assert out.stdout.strip() == "False"


def test_kernel_is_available_on_this_machine():
    assert planning.engine() == "C kernel"


def test_start_and_goal_in_one_cell_give_the_straight_leg():
    c = _island_chart()
    r = plan_route(c, (510.0, 510.0), (530.0, 520.0))  # both in the 50 m cell at (500, 500)
    assert len(r.waypoints) == 2
    np.testing.assert_allclose(r.waypoints, [(510.0, 510.0), (530.0, 520.0)])
    assert r.length_m == pytest.approx(np.hypot(20.0, 10.0))
