"""Surface: validation, pixel <-> metre conversion and minimum-image geometry."""

import numpy as np
import pytest

from ctem.errors import UserError
from ctem.surface import Surface


def test_flat_surface_sizes_and_volume():
    s = Surface.flat(8, 2.5, elevation_m=3.0)
    assert s.shape == (8, 8) and s.grid_size == 8
    assert s.side_m == 20.0 and s.area_m2 == 400.0
    assert s.volume_m3() == pytest.approx(3.0 * 400.0)
    assert s.ejecta_thickness_m.shape == (8, 8) and not s.ejecta_thickness_m.any()


def test_rowcol_round_trip_and_interface_frame():
    s = Surface.flat(10, 4.0)
    # pixel (row, col) has its centre at x = col * px, y = row * px (interfaces.md)
    assert s.rowcol_to_xy(3, 7) == (28.0, 12.0)
    row, col = s.xy_to_rowcol(28.0, 12.0)
    assert (row, col) == (3.0, 7.0)
    row, col = s.xy_to_rowcol(-2.0, 41.0)  # wraps into [0, n)
    assert row == pytest.approx(0.25) and col == pytest.approx(9.5)


def test_minimum_image_distance_is_periodic_and_symmetric(rng):
    s = Surface.flat(16, 1.5)
    side = s.side_m
    x1, y1, x2, y2 = rng.uniform(0, side, size=(4, 200))
    d = s.distance_m(x1, y1, x2, y2)
    assert np.all(d <= np.sqrt(2) * side / 2 + 1e-12)
    np.testing.assert_allclose(d, s.distance_m(x2, y2, x1, y1))
    np.testing.assert_allclose(d, s.distance_m(x1 + 3 * side, y1 - 2 * side, x2, y2), atol=1e-9)
    assert s.distance_m(0.0, 0.0, side - 1.5, 0.0) == pytest.approx(1.5)


def test_distance_grid_matches_pointwise():
    s = Surface.flat(12, 2.0)
    grid = s.distance_grid_m(1.0, 23.0)
    rows, cols = np.indices(s.shape)
    np.testing.assert_allclose(grid, s.distance_m(1.0, 23.0, cols * 2.0, rows * 2.0))


@pytest.mark.parametrize(
    "kwargs, field",
    [
        (dict(elevation_m=np.zeros((4, 5)), pixel_size_m=1.0), "elevation_m"),
        (dict(elevation_m=np.zeros((4, 4)), pixel_size_m=-1.0), "pixel_size_m"),
        (dict(elevation_m=np.zeros((4, 4)), pixel_size_m=1.0, ejecta_thickness_m=np.zeros((3, 3))), "ejecta_thickness_m"),
    ],
)
def test_bad_input_names_the_field(kwargs, field):
    with pytest.raises(UserError, match=field):
        Surface(**kwargs)
