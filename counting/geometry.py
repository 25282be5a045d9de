"""Plane geometry of crater marking: a circle from three rim points, or from centre and rim.

Owns the two gestures a counter uses to outline a crater, and the plane geometry of the
counting area (a polygon's area, whether a point lies inside it). It owns no display code
and no file formats. Coordinates are physical positions in metres, always given as
``(x_m, y_m)`` pairs, x first, as everywhere in ``counting/`` (napari's world
coordinates are ``(y, x)``; the widget swaps them at the boundary). The result of a
gesture is a centre and a rim-to-rim diameter, in metres; wrapping the centre onto the
periodic grid is the session's job.
"""

from __future__ import annotations

import math

from ctem.errors import UserError

#: Three points whose triangle has an area below this fraction of the square of its
#: longest side are treated as collinear [dimensionless]. 1e-6 corresponds to a rim
#: point lying about a millionth of the chord off the straight line, far below any
#: human click precision, so only truly degenerate clicks are refused.
COLLINEAR_TOLERANCE = 1e-6


class CollinearPointsError(UserError):
    """The three rim points lie on one line (or two coincide): no circle passes through them."""


def circle_through_three_points(p1, p2, p3):
    """Centre and diameter of the circle through three rim points.

    The circumcentre of the triangle ``p1 p2 p3`` (the intersection of the perpendicular
    bisectors of its sides), from the closed-form solution of the two linear bisector
    equations (e.g. Weisstein, "Circumcircle", MathWorld):

    ``d = 2 (ax (by - cy) + bx (cy - ay) + cx (ay - by))``,
    ``ux = (|a|^2 (by - cy) + |b|^2 (cy - ay) + |c|^2 (ay - by)) / d``,
    ``uy = (|a|^2 (cx - bx) + |b|^2 (ax - cx) + |c|^2 (bx - ax)) / d``,

    computed relative to ``p1`` so that large absolute coordinates lose no precision.

    Parameters
    ----------
    p1, p2, p3 : sequence of 2 floats
        Points on the rim, each ``(x_m, y_m)`` [m].

    Returns
    -------
    centre_x_m, centre_y_m, diameter_m : float
        Circle centre [m] and diameter ``2 R`` [m].

    Raises
    ------
    CollinearPointsError
        If the points are collinear or two of them coincide (within
        :data:`COLLINEAR_TOLERANCE`), so that no unique circle exists.

    Examples
    --------
    >>> circle_through_three_points((10.0, 0.0), (0.0, 10.0), (-10.0, 0.0))
    (0.0, 0.0, 20.0)
    """
    ax, ay = float(p1[0]), float(p1[1])
    bx, by = float(p2[0]) - ax, float(p2[1]) - ay
    cx, cy = float(p3[0]) - ax, float(p3[1]) - ay
    # With a at the origin the general formula reduces to these terms.
    d = 2.0 * (bx * cy - by * cx)
    longest_sq = max(bx * bx + by * by, cx * cx + cy * cy, (bx - cx) ** 2 + (by - cy) ** 2)
    if longest_sq == 0.0 or abs(d) / 2.0 <= COLLINEAR_TOLERANCE * longest_sq:
        raise CollinearPointsError(
            "rim points: the three clicks lie on one line or coincide; click three "
            "points spread around the rim"
        )
    b2 = bx * bx + by * by
    c2 = cx * cx + cy * cy
    ux = (cy * b2 - by * c2) / d
    uy = (bx * c2 - cx * b2) / d
    return ux + ax, uy + ay, 2.0 * math.hypot(ux, uy)


def circle_from_centre_and_rim(centre, rim):
    """Centre and diameter of the circle centred on `centre` that passes through `rim`.

    The drag gesture: press on the crater centre, release on the rim; ``D = 2 |rim - centre|``.

    Parameters
    ----------
    centre, rim : sequence of 2 floats
        ``(x_m, y_m)`` of the centre and of a rim point [m].

    Returns
    -------
    centre_x_m, centre_y_m, diameter_m : float
        Circle centre [m] and diameter [m]; the diameter is 0 when the two points
        coincide (the session refuses such a mark).

    Examples
    --------
    >>> circle_from_centre_and_rim((5.0, 5.0), (9.0, 8.0))
    (5.0, 5.0, 10.0)
    """
    cx, cy = float(centre[0]), float(centre[1])
    return cx, cy, 2.0 * math.hypot(float(rim[0]) - cx, float(rim[1]) - cy)


def polygon_area_m2(vertices_m) -> float:
    """Area [m^2] of a simple polygon, by the shoelace formula (Gauss's area formula):
    ``A = |sum_i (x_i y_{i+1} - x_{i+1} y_i)| / 2``, vertices in either order, the ring
    closed implicitly (e.g. Weisstein, "Polygon Area", MathWorld).

    Parameters
    ----------
    vertices_m : sequence of (x_m, y_m)
        The polygon's vertices [m], 3 or more, not repeating the first at the end.

    Examples
    --------
    >>> polygon_area_m2([(0.0, 0.0), (4.0, 0.0), (4.0, 3.0)])
    6.0
    """
    pts = [(float(x), float(y)) for x, y in vertices_m]
    if len(pts) < 3:
        return 0.0
    x0, y0 = pts[0]           # relative to a vertex: no loss of precision far from 0
    twice = 0.0
    for (xa, ya), (xb, yb) in zip(pts, pts[1:] + pts[:1]):
        twice += (xa - x0) * (yb - y0) - (xb - x0) * (ya - y0)
    return abs(twice) / 2.0


def points_in_polygon(x_m, y_m, vertices_m):
    """Whether each point ``(x_m[i], y_m[i])`` lies inside the polygon (even-odd rule).

    The crossing-number test (Shimrat 1962, Algorithm 112, Comm. ACM 5, 434): a point is
    inside when a ray from it towards +x crosses the polygon's edges an odd number of
    times. Points exactly on an edge may fall either way.

    Examples
    --------
    >>> points_in_polygon([1.0, 5.0], [1.0, 1.0], [(0, 0), (4, 0), (4, 4), (0, 4)]).tolist()
    [True, False]
    """
    import numpy as np

    x = np.asarray(x_m, dtype=float)
    y = np.asarray(y_m, dtype=float)
    inside = np.zeros(np.broadcast(x, y).shape, dtype=bool)
    pts = [(float(a), float(b)) for a, b in vertices_m]
    for (xa, ya), (xb, yb) in zip(pts, pts[1:] + pts[:1]):
        crosses = (ya > y) != (yb > y)
        with np.errstate(divide="ignore", invalid="ignore"):
            x_cross = xa + (y - ya) * (xb - xa) / (yb - ya)
        inside ^= crosses & (x < x_cross)
    return inside


__all__ = [
    "COLLINEAR_TOLERANCE", "CollinearPointsError", "circle_through_three_points",
    "circle_from_centre_and_rim", "polygon_area_m2", "points_in_polygon",
]
