"""Circle from three rim clicks and from a centre-to-rim drag (counting.geometry)."""

import math

import numpy as np
import pytest

from counting.geometry import (
    CollinearPointsError,
    circle_from_centre_and_rim,
    circle_through_three_points,
    points_in_polygon,
    polygon_area_m2,
)
from ctem.errors import UserError


def test_unit_circle_points():
    cx, cy, d = circle_through_three_points((1.0, 0.0), (0.0, 1.0), (-1.0, 0.0))
    assert (cx, cy, d) == pytest.approx((0.0, 0.0, 2.0), abs=1e-15)


def test_points_are_x_first():
    """(x, y) order: a circle centred at x = 10, y = -3 is reported as (10, -3)."""
    pts = [(10.0 + 2.0, -3.0), (10.0, -3.0 + 2.0), (10.0 - 2.0, -3.0)]
    assert circle_through_three_points(*pts) == pytest.approx((10.0, -3.0, 4.0), abs=1e-12)
    assert circle_from_centre_and_rim((10.0, -3.0), (10.0, 0.0)) == (10.0, -3.0, 6.0)


@pytest.mark.parametrize("offset_m", [0.0, 1.0e3, 1.0e6])
def test_recovers_random_circles(offset_m):
    """Three points drawn on a known circle give back its centre and diameter."""
    rng = np.random.default_rng(71)
    for _ in range(200):
        cy, cx = rng.uniform(-500, 500, size=2) + offset_m
        radius_m = rng.uniform(1.0, 300.0)
        # Angles at least 0.3 rad apart so the triangle is well conditioned.
        angles = np.sort(rng.uniform(0, 2 * np.pi, size=3))
        if np.min(np.diff(np.r_[angles, angles[0] + 2 * np.pi])) < 0.3:
            continue
        pts = [(cx + radius_m * np.cos(a), cy + radius_m * np.sin(a)) for a in angles]
        gx, gy, gd = circle_through_three_points(*pts)
        # Rounding: relative error ~ 1e-16 * offset / radius, amplified by the conditioning.
        tol_m = 1e-9 * max(radius_m, 1.0) + 1e-11 * offset_m
        assert gy == pytest.approx(cy, abs=tol_m)
        assert gx == pytest.approx(cx, abs=tol_m)
        assert gd == pytest.approx(2 * radius_m, abs=2 * tol_m)


def test_order_of_clicks_does_not_matter():
    pts = [(3.0, 7.0), (-2.0, 5.5), (4.0, -1.0)]
    ref = circle_through_three_points(*pts)
    for perm in ([1, 0, 2], [2, 1, 0], [1, 2, 0]):
        assert circle_through_three_points(*[pts[i] for i in perm]) == pytest.approx(ref, rel=1e-12)


def test_every_point_is_on_the_circle():
    pts = [(12.0, 3.0), (1.0, 9.0), (-4.0, -6.0)]
    cx, cy, d = circle_through_three_points(*pts)
    for x, y in pts:
        assert math.hypot(x - cx, y - cy) == pytest.approx(d / 2, rel=1e-12)


@pytest.mark.parametrize("pts", [
    [(0.0, 0.0), (1.0, 1.0), (2.0, 2.0)],          # on a line
    [(5.0, 5.0), (5.0, 5.0), (9.0, 1.0)],          # two coincide
    [(2.0, 2.0), (2.0, 2.0), (2.0, 2.0)],          # all coincide
    [(0.0, 0.0), (1e-9, 1.0), (0.0, 2.0)],         # nearly collinear, below the tolerance
])
def test_collinear_points_raise_a_clear_user_error(pts):
    with pytest.raises(CollinearPointsError, match="lie on one line or coincide"):
        circle_through_three_points(*pts)
    assert issubclass(CollinearPointsError, UserError)


def test_drag_from_centre_to_rim():
    assert circle_from_centre_and_rim((20.0, 10.0), (24.0, 13.0)) == (20.0, 10.0, 10.0)
    assert circle_from_centre_and_rim((1.0, 1.0), (1.0, 1.0))[2] == 0.0


def test_polygon_area_and_inside_against_a_known_shape():
    """An L-shape of 3 unit squares: area 3 m^2 in either vertex order, far from the origin."""
    ell = [(0.0, 0.0), (2.0, 0.0), (2.0, 1.0), (1.0, 1.0), (1.0, 2.0), (0.0, 2.0)]
    assert polygon_area_m2(ell) == pytest.approx(3.0, rel=1e-15)
    assert polygon_area_m2(ell[::-1]) == pytest.approx(3.0, rel=1e-15)
    far = [(x + 1e6, y + 1e6) for x, y in ell]
    assert polygon_area_m2(far) == pytest.approx(3.0, rel=1e-12)
    assert polygon_area_m2(ell[:2]) == 0.0
    inside = points_in_polygon([0.5, 1.5, 1.5, 0.5, -0.1], [0.5, 0.5, 1.5, 1.5, 0.5], ell)
    assert inside.tolist() == [True, True, False, True, False]
    # Monte Carlo check of the area with the inside test (seeded): 3/4 of the 2 x 2 box.
    rng = np.random.default_rng(5)
    x, y = rng.uniform(0, 2, size=(2, 20000))
    assert points_in_polygon(x, y, ell).mean() == pytest.approx(0.75, abs=0.015)
