"""Sample data for the counting plugin: a small synthetic counting package.

A thin adapter for napari's sample-data menu. The surface is made here in plain NumPy:
a 128 x 128 periodic grid of 10 m pixels with gentle seeded roughness and a few
parabolic bowl craters with raised rims, written as a counting package (``dem.tif`` +
``surface.json``) into a temporary folder so that a session can be started on it.
It is a toy for trying the tool, not an engine surface.
"""

from __future__ import annotations

import tempfile
from pathlib import Path

import numpy as np

#: Craters of the sample surface: (row, col, diameter) in pixels. Two cross the grid
#: edges, to show the periodic wrap; one is below the 10 px countable size.
SAMPLE_CRATERS_PX = (
    (40.0, 42.0, 34.0),
    (90.0, 80.0, 22.0),
    (20.0, 100.0, 14.0),
    (110.0, 20.0, 18.0),
    (64.0, 124.0, 26.0),
    (2.0, 60.0, 16.0),
    (70.0, 40.0, 7.0),
)

#: Sample grid: size [px] and pixel size [m].
SAMPLE_GRID_SIZE = 128
SAMPLE_PIXEL_SIZE_M = 10.0

#: Depth/diameter and rim-height/diameter of the sample bowls [dimensionless]:
#: the fresh simple-crater ratios of Pike (1977), d/D = 0.196 and h/D = 0.036.
DEPTH_TO_DIAMETER = 0.196
RIM_TO_DIAMETER = 0.036


def synthetic_crater_dem(n, pixel_size_m, craters_px, *, rng, roughness_m=0.5):
    """A periodic DEM [m] with parabolic craters on a rough plain.

    Each crater of radius ``R`` (depth ``d = 0.196 D``, rim height ``h = 0.036 D``,
    Pike 1977) adds ``(h + d) (r/R)^2 - d`` inside the rim and ``h (r/R)^-3`` outside
    (the rim falls off as the ejecta of McGetchin et al. 1973), with ``r`` the
    minimum-image distance. The plain is white noise of standard deviation
    `roughness_m`, smoothed over 3 x 3 pixels (periodically).

    Parameters
    ----------
    n : int
        Grid size [px].
    pixel_size_m : float
        Pixel size [m].
    craters_px : sequence of (row, col, diameter_px)
        Crater centres and diameters [px].
    rng : numpy.random.Generator, keyword-only
        Source of the roughness.
    roughness_m : float, keyword-only
        Standard deviation of the unsmoothed noise [m].

    Returns
    -------
    elevation_m : (n, n) float64 ndarray

    Examples
    --------
    >>> z = synthetic_crater_dem(32, 1.0, [(16, 16, 10)], rng=np.random.default_rng(0),
    ...                          roughness_m=0.0)
    >>> round(float(z[16, 16]), 3)      # -d = -0.196 * 10 m
    -1.96
    """
    noise = rng.normal(0.0, roughness_m, size=(n, n))
    z = sum(np.roll(np.roll(noise, i, 0), j, 1) for i in (-1, 0, 1) for j in (-1, 0, 1)) / 9.0
    rows, cols = np.indices((n, n), dtype=float)
    for row, col, diameter_px in craters_px:
        dr = (rows - row + n / 2) % n - n / 2
        dc = (cols - col + n / 2) % n - n / 2
        rho = np.hypot(dr, dc) / (diameter_px / 2.0)
        diameter_m = diameter_px * pixel_size_m
        depth_m, rim_m = DEPTH_TO_DIAMETER * diameter_m, RIM_TO_DIAMETER * diameter_m
        inside = rho < 1.0
        z += np.where(inside, (rim_m + depth_m) * rho**2 - depth_m,
                      rim_m * np.maximum(rho, 1.0) ** -3.0)
    return z


def make_sample_package(directory, *, seed=2015, pixel_size_m=SAMPLE_PIXEL_SIZE_M,
                        grid_size=SAMPLE_GRID_SIZE) -> Path:
    """Write the sample counting package into `directory`; return the folder.

    `pixel_size_m` [m] and `grid_size` [px] change the scale (e.g. 1.25e-3 for a
    Gault-style sandbox) and the size; the craters keep their size in pixels (their
    positions scale with the grid).
    """
    from ctem import io as ctem_io

    directory = Path(directory)
    directory.mkdir(parents=True, exist_ok=True)
    scale = grid_size / SAMPLE_GRID_SIZE
    craters = [(r * scale, c * scale, d) for r, c, d in SAMPLE_CRATERS_PX]
    # Roughness 0.05 pixel: 0.5 m on the 10 m sample, as before; the same look at any scale.
    z = synthetic_crater_dem(grid_size, pixel_size_m, craters, rng=np.random.default_rng(seed),
                             roughness_m=0.05 * pixel_size_m)
    ctem_io.write_dem(directory / "dem.tif", z)
    ctem_io.write_surface_json(directory / "surface.json", {
        "pixel_size_m": pixel_size_m, "shape": [grid_size, grid_size],
        "periodic": True, "surface_id": "sample-0001",
        "smallest_counted_diameter_m": 10.0 * pixel_size_m,
    })
    return directory


def sample_package():
    """npe2 sample-data command: the sample package, as the plugin's layers."""
    from counting._reader import package_layer_data
    from counting.io import load_package

    directory = make_sample_package(Path(tempfile.mkdtemp(prefix="ctem-counting-sample-")))
    return package_layer_data(load_package(directory))
