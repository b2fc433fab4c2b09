"""The chart's land clearance is a true lower bound: no land inside it (the grounding check
skips the hull outline there)."""

from __future__ import annotations

import math

import numpy as np
import pytest

from smasv_mj import chart


@pytest.mark.parametrize("area", ["dover", "djibouti"])
def test_no_land_within_the_clearance(area):
    c = chart.load(area)
    xmin, ymin, xmax, ymax = c.bounds_xy
    rng = np.random.default_rng(3)
    ang = np.linspace(0.0, 2.0 * math.pi, 72, endpoint=False)
    checked = near = 0
    for _ in range(400):
        x, y = rng.uniform(xmin, xmax), rng.uniform(ymin, ymax)
        r = c.land_clearance_m(x, y)
        if r <= 0.0:
            assert c.land_mask_xy(np.array([x]), np.array([y])).shape == (1,)
            continue
        checked += 1
        near += r < 5 * c.cell_m
        # rings at 0.25, 0.5, 0.75 and 0.999 of the clearance: all water, all on the chart
        for f in (0.25, 0.5, 0.75, 0.999):
            xs, ys = x + f * r * np.sin(ang), y + f * r * np.cos(ang)
            assert not np.any(c.land_mask_xy(xs, ys)), (area, x, y, r, f)
    assert checked > 50 and near > 5  # both open water and the coast were probed


def test_clearance_is_zero_on_land_and_off_the_chart():
    c = chart.load("dover")
    xmin, ymin, xmax, ymax = c.bounds_xy
    assert c.land_clearance_m(xmax + 10.0, ymin) == 0.0
    rows, cols = np.nonzero(c.grid)
    xs, ys = c.cell_centre(rows[:200], cols[:200])
    assert all(c.land_clearance_m(float(x), float(y)) == 0.0 for x, y in zip(xs, ys, strict=True))
