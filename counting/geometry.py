"""Plane geometry of crater marking: a circle from three rim points, or from centre and rim.

Owns the two gestures a counter uses to outline a crater. It owns no display code and
no file formats. Coordinates are physical positions in metres, given as ``(y_m, x_m)``
pairs: the same ``(row, col)`` order as napari's world coordinates when the image layer
has ``scale=(pixel_size_m, pixel_size_m)``. The result is a centre and a rim-to-rim
diameter, in metres; wrapping the centre onto the periodic grid is the session's job.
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
        Points on the rim, each ``(y_m, x_m)`` [m].

    Returns
    -------
    centre_y_m, centre_x_m, diameter_m : float
        Circle centre [m] and diameter ``2 R`` [m].

    Raises
    ------
    CollinearPointsError
        If the points are collinear or two of them coincide (within
        :data:`COLLINEAR_TOLERANCE`), so that no unique circle exists.

    Examples
    --------
    >>> circle_through_three_points((0.0, 10.0), (10.0, 0.0), (0.0, -10.0))
    (0.0, 0.0, 20.0)
    """
    ay, ax = float(p1[0]), float(p1[1])
    by, bx = float(p2[0]) - ay, float(p2[1]) - ax
    cy, cx = float(p3[0]) - ay, float(p3[1]) - ax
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
    return uy + ay, ux + ax, 2.0 * math.hypot(ux, uy)


def circle_from_centre_and_rim(centre, rim):
    """Centre and diameter of the circle centred on `centre` that passes through `rim`.

    The drag gesture: press on the crater centre, release on the rim; ``D = 2 |rim - centre|``.

    Parameters
    ----------
    centre, rim : sequence of 2 floats
        ``(y_m, x_m)`` of the centre and of a rim point [m].

    Returns
    -------
    centre_y_m, centre_x_m, diameter_m : float
        Circle centre [m] and diameter [m]; the diameter is 0 when the two points
        coincide (the session refuses such a mark).

    Examples
    --------
    >>> circle_from_centre_and_rim((5.0, 5.0), (8.0, 9.0))
    (5.0, 5.0, 10.0)
    """
    cy, cx = float(centre[0]), float(centre[1])
    return cy, cx, 2.0 * math.hypot(float(rim[0]) - cy, float(rim[1]) - cx)


__all__ = [
    "COLLINEAR_TOLERANCE", "CollinearPointsError", "circle_through_three_points",
    "circle_from_centre_and_rim",
]
