"""The periodic elevation grid and its geometry (no physics).

A surface is a square periodic grid of ``n x n`` pixels of side ``pixel_size_m``
(``../shared/interfaces.md``, "Units and frames"). Pixel ``(row, col)`` has its centre at
``x_m = col * pixel_size_m`` and ``y_m = row * pixel_size_m``; row 0 is the first row of
the stored array. Distances between positions are minimum-image (periodic) distances.

Layers (all ``float64``, shape ``(n, n)``, indexed ``[row, col]``):

``elevation_m``
    Elevation above the datum [m].
``ejecta_thickness_m``
    Cumulative ejecta / regolith cover thickness [m] (the v1.1 ``ejcov``,
    ctem-as-coded 1.4): ejecta adds to it; crater interiors change it by the same
    amount as the elevation, floored at 0.
"""

from dataclasses import dataclass, field

import numpy as np

from ctem.errors import UserError


def _float_or_array(value):
    """``float(value)`` for a scalar, a float ndarray otherwise."""
    return np.asarray(value, dtype=float) if np.ndim(value) else float(value)


@dataclass(eq=False)
class Surface:
    """State of one periodic terrain: elevation and ejecta-cover layers.

    Parameters
    ----------
    elevation_m : ndarray, shape (n, n)
        Elevation [m]; converted to a C-contiguous ``float64`` array.
    pixel_size_m : float
        Side of one pixel [m], > 0.
    ejecta_thickness_m : ndarray, shape (n, n), optional
        Ejecta cover thickness [m]; zeros when not given.

    Examples
    --------
    >>> s = Surface.flat(4, 10.0)
    >>> s.side_m, s.shape
    (40.0, (4, 4))
    >>> s.xy_to_rowcol(15.0, 35.0)
    (np.float64(3.5), np.float64(1.5))
    """

    elevation_m: np.ndarray
    pixel_size_m: float
    ejecta_thickness_m: np.ndarray = field(default=None)

    def __post_init__(self):
        elevation_m = np.ascontiguousarray(self.elevation_m, dtype=np.float64)
        if elevation_m.ndim != 2 or elevation_m.shape[0] != elevation_m.shape[1]:
            raise UserError(f"elevation_m: must be a square 2-D grid (got shape {elevation_m.shape})")
        if elevation_m.shape[0] < 4:
            raise UserError(f"surface.grid_size: must be >= 4 (got {elevation_m.shape[0]})")
        if not np.all(np.isfinite(elevation_m)):
            raise UserError("elevation_m: must be finite everywhere")
        if not (np.isfinite(self.pixel_size_m) and self.pixel_size_m > 0):
            raise UserError(f"surface.pixel_size_m: must be > 0 (got {self.pixel_size_m!r})")
        self.elevation_m = elevation_m
        self.pixel_size_m = float(self.pixel_size_m)
        if self.ejecta_thickness_m is None:
            self.ejecta_thickness_m = np.zeros_like(elevation_m)
        else:
            ej = np.ascontiguousarray(self.ejecta_thickness_m, dtype=np.float64)
            if ej.shape != elevation_m.shape:
                raise UserError(
                    f"ejecta_thickness_m: shape must equal elevation_m's {elevation_m.shape} (got {ej.shape})"
                )
            self.ejecta_thickness_m = ej

    @classmethod
    def flat(cls, grid_size: int, pixel_size_m: float, elevation_m: float = 0.0) -> "Surface":
        """A level surface of ``grid_size x grid_size`` pixels at ``elevation_m``."""
        if int(grid_size) != grid_size or grid_size < 4:
            raise UserError(f"surface.grid_size: must be an integer >= 4 (got {grid_size!r})")
        return cls(np.full((int(grid_size), int(grid_size)), float(elevation_m)), pixel_size_m)

    # ---- sizes -------------------------------------------------------------------------
    @property
    def grid_size(self) -> int:
        """Pixels per side ``n``."""
        return self.elevation_m.shape[0]

    @property
    def shape(self) -> tuple[int, int]:
        """``(n, n)``."""
        return self.elevation_m.shape

    @property
    def side_m(self) -> float:
        """Side of the periodic domain ``n * pixel_size_m`` [m]."""
        return self.grid_size * self.pixel_size_m

    @property
    def area_m2(self) -> float:
        """Area of the domain [m^2]."""
        return self.side_m**2

    def volume_m3(self) -> float:
        """Volume above the datum, ``sum(elevation_m) * pixel_size_m^2`` [m^3]."""
        return float(np.sum(self.elevation_m)) * self.pixel_size_m**2

    def copy(self) -> "Surface":
        """An independent copy of all layers."""
        return Surface(self.elevation_m.copy(), self.pixel_size_m, self.ejecta_thickness_m.copy())

    # ---- pixel <-> metre -----------------------------------------------------------------
    def m_to_px(self, length_m):
        """Convert a length [m] to pixels [px]."""
        return _float_or_array(length_m) / self.pixel_size_m

    def px_to_m(self, length_px):
        """Convert a length [px] to metres [m]."""
        return _float_or_array(length_px) * self.pixel_size_m

    def xy_to_rowcol(self, x_m, y_m):
        """Fractional ``(row, col)`` of the position ``(x_m, y_m)``, wrapped into ``[0, n)``."""
        n = self.grid_size
        return (np.mod(self.m_to_px(y_m), n), np.mod(self.m_to_px(x_m), n))

    def rowcol_to_xy(self, row, col):
        """Position ``(x_m, y_m)`` of the (possibly fractional) pixel ``(row, col)``."""
        return (self.px_to_m(col), self.px_to_m(row))

    # ---- periodic geometry ------------------------------------------------------------
    def wrap_m(self, x_m):
        """Wrap a coordinate [m] into ``[0, side_m)``."""
        return np.mod(x_m, self.side_m)

    def minimum_image_m(self, dx_m):
        """Minimum-image (periodic) offset [m]: the representative of ``dx_m`` in ``[-S/2, S/2)``."""
        return minimum_image_m(dx_m, self.side_m)

    def distance_m(self, x1_m, y1_m, x2_m, y2_m):
        """Minimum-image distance between two positions [m]."""
        return np.hypot(self.minimum_image_m(np.subtract(x2_m, x1_m)), self.minimum_image_m(np.subtract(y2_m, y1_m)))

    def distance_grid_m(self, x_m, y_m):
        """Minimum-image distance of every pixel centre from ``(x_m, y_m)``, shape ``(n, n)`` [m]."""
        coords_m = np.arange(self.grid_size) * self.pixel_size_m
        dx_m = self.minimum_image_m(coords_m - x_m)
        dy_m = self.minimum_image_m(coords_m - y_m)
        return np.hypot(dx_m[None, :], dy_m[:, None])


def minimum_image_m(offset_m, side_m):
    """Minimum-image offset on a periodic axis of length `side_m` [m]: the representative
    of `offset_m` in ``[-side_m/2, side_m/2)``.

    Examples
    --------
    >>> float(minimum_image_m(99.0, 100.0)), float(minimum_image_m(-50.0, 100.0))
    (-1.0, -50.0)
    """
    return np.mod(np.asarray(offset_m, dtype=float) + 0.5 * side_m, side_m) - 0.5 * side_m


__all__ = ["Surface", "minimum_image_m"]
