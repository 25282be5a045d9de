"""Synthetic crater counters that stand in for a person in tests, CI and the demo.

Owns two counters that write counts tables (interfaces.md "Counts"):

* the **oracle** counter (:func:`oracle_counts`) counts each crater with a
  probability given by a chosen set of curves of R_d and R_sigma (the p-score of
  :mod:`ctem.countability` with *its own* parameters, never the engine's
  ``p_score`` or ``countable`` columns), adds position and diameter errors of the
  size Robbins et al. (2014) found between professional counters (5-10 %), and a
  few false positives. It is the planted truth of the calibration tests.
* the **image** counter (:func:`image_counts`) sees only the elevation grid and the
  pixel size (a counting package: ``dem.tif`` + ``surface.json``) and knows nothing
  of the truth. It finds bowl-shaped depressions with a raised rim by a multiscale
  matched filter (below) and stands in for a person in ``ctem demo``.

Image counter method
--------------------
For each trial diameter ``D`` (a geometric sequence, 2^(1/8) apart), the local
relief ``rim - floor`` is the mean elevation in the annulus
``0.8 R <= r <= 1.2 R`` minus the mean in the disk ``r <= 0.5 R`` (R = D/2),
computed for every pixel at once by periodic FFT convolution. Divided by D it is a
scale-free depth-to-diameter measure: about 0.2 for a fresh simple crater (the
usual depth/diameter ratio, Pike 1977) and small for noise or for the same crater
seen at a wrong scale. Candidates are local maxima in position and scale above
``min_relief`` (default 0.03, i.e. a relief of 3 % of D), which must also be
*round*: the rim must stand above the floor in at least 6 of 8 angular sectors of
the annulus. Overlapping detections of one feature are resolved by keeping the
strongest (non-maximum suppression in position and scale), and the diameter is
the rim crest: twice the radius (between 0.7 and 1.4 times the detected one) at
which the azimuthal mean elevation is highest, which is where a person marks it.
"""

from __future__ import annotations

import math

import numpy as np

from ctem.countability import CountabilityParams, p_score
from ctem.errors import UserError

#: Robbins et al. (2014): typical position and diameter errors of professional
#: counters are 5-10 % of the diameter; the oracle's defaults sit in the middle.
ROBBINS_2014_POSITION_ERROR = 0.075
ROBBINS_2014_DIAMETER_ERROR = 0.075
#: Fewer than 1 % of the paper's 744 marks were false positives (4 of 744).
PAPER_FALSE_POSITIVE_FRACTION = 4 / 744


def _counts_frame(surface_id, x_m, y_m, diameter_m, counter, side_m):
    import pandas as pd

    x_m = np.mod(np.asarray(x_m, float), side_m[0])
    y_m = np.mod(np.asarray(y_m, float), side_m[1])
    n = len(x_m)
    return pd.DataFrame({
        "mark_id": np.arange(1, n + 1, dtype=np.int64),
        "surface_id": [surface_id] * n,
        "x_m": x_m, "y_m": y_m, "diameter_m": np.asarray(diameter_m, float),
        "counter": [counter] * n,
        # A fixed time: synthetic counts must be reproducible bit for bit.
        "created_utc": ["2015-01-01T00:00:00Z"] * n,
    })


def oracle_counts(truth, surface_meta, curves: CountabilityParams, *, rng,
                  position_error=ROBBINS_2014_POSITION_ERROR,
                  diameter_error=ROBBINS_2014_DIAMETER_ERROR,
                  false_positive_fraction=PAPER_FALSE_POSITIVE_FRACTION,
                  min_diameter_m=0.0, counter="oracle"):
    """Count the craters of a truth table with known probabilities.

    Each live (not erased) crater with finite R_d, R_sigma and diameter at least
    `min_diameter_m` is counted with probability ``min(p_d(R_d), p_sigma(R_sigma))``
    under `curves`. A counted crater's mark is displaced by a normal error of
    standard deviation ``position_error * D`` on each axis, and its diameter is
    multiplied by ``exp(N(0, diameter_error))``. Then ``Poisson(false_positive_fraction
    * num_marks)`` false positives are added at uniform positions with diameters
    drawn from the marks'.

    Parameters
    ----------
    truth : pandas.DataFrame
        interfaces.md truth columns; only ``x_m, y_m, diameter_m, r_d, r_sigma,
        erased`` are read.
    surface_meta : dict
        ``surface.json`` contents (``pixel_size_m``, ``shape``, ``surface_id``).
    curves : CountabilityParams
        The planted curves.
    rng : numpy.random.Generator
        The only randomness.
    position_error, diameter_error : float
        Relative errors [dimensionless], >= 0.
    false_positive_fraction : float
        Mean number of false positives per true mark [dimensionless], >= 0.
    min_diameter_m : float
        Craters smaller than this are never counted [m].
    counter : str
        Name in the ``counter`` column.

    Returns
    -------
    counts : pandas.DataFrame
        interfaces.md counts columns, ``mark_id`` from 1.

    Examples
    --------
    >>> import numpy as np, pandas as pd
    >>> from ctem.countability import PAPER
    >>> t = pd.DataFrame({"x_m": [10.0], "y_m": [10.0], "diameter_m": [5.0], "r_d": [1.0],
    ...                   "r_sigma": [-2.0], "erased": [False]})
    >>> meta = {"pixel_size_m": 1.0, "shape": [64, 64], "surface_id": "s"}
    >>> len(oracle_counts(t, meta, PAPER, rng=np.random.default_rng(1), false_positive_fraction=0))
    1
    """
    for name, v in (("position_error", position_error), ("diameter_error", diameter_error),
                    ("false_positive_fraction", false_positive_fraction)):
        if not (math.isfinite(v) and v >= 0):
            raise UserError(f"{name}: must be >= 0 (got {v})")
    side_m = (surface_meta["shape"][1] * surface_meta["pixel_size_m"],
              surface_meta["shape"][0] * surface_meta["pixel_size_m"])
    d = truth["diameter_m"].to_numpy(float)
    r_d = truth["r_d"].to_numpy(float)
    r_sigma = truth["r_sigma"].to_numpy(float)
    live = ~truth["erased"].to_numpy(bool) & np.isfinite(r_d) & np.isfinite(r_sigma) & (d >= min_diameter_m)
    p = np.where(live, p_score(np.where(live, r_d, 0.0), np.where(live, r_sigma, 0.0), curves), 0.0)
    # Draw for every row, so that the draws of one crater do not depend on the others.
    u = rng.random(len(d))
    ex = rng.normal(size=len(d))
    ey = rng.normal(size=len(d))
    ed = rng.normal(size=len(d))
    hit = u < p
    x = truth["x_m"].to_numpy(float)[hit] + position_error * d[hit] * ex[hit]
    y = truth["y_m"].to_numpy(float)[hit] + position_error * d[hit] * ey[hit]
    dm = d[hit] * np.exp(diameter_error * ed[hit])
    num_fp = int(rng.poisson(false_positive_fraction * max(int(hit.sum()), 1)))
    if num_fp and len(dm):
        x = np.concatenate([x, rng.uniform(0, side_m[0], num_fp)])
        y = np.concatenate([y, rng.uniform(0, side_m[1], num_fp)])
        dm = np.concatenate([dm, rng.choice(dm, num_fp)])
    return _counts_frame(str(surface_meta["surface_id"]), x, y, dm, counter, side_m)


# ------------------------------------------------------------------- image counter
def _disk_kernel_fft(shape, radius_px, inner_px=0.0):
    """FFT of the normalised indicator of ``inner < r <= radius`` centred on (0, 0), periodic."""
    ny, nx = shape
    dy = np.minimum(np.arange(ny), ny - np.arange(ny))[:, None]
    dx = np.minimum(np.arange(nx), nx - np.arange(nx))[None, :]
    r = np.hypot(dy, dx)
    k = ((r <= radius_px) & (r >= inner_px)).astype(float)
    k /= k.sum()
    return np.fft.rfft2(k)


def relief_response(elevation_m, diameter_px):
    """Scale-free rim-minus-floor relief at every pixel for one trial diameter.

    Returns ``(mean z in 0.8R..1.2R - mean z in r <= 0.5R) / D`` [dimensionless]
    with R = D / 2, D in pixels and z in pixel units of length (the elevation divided
    by the pixel size is done by the caller), computed by periodic FFT convolution.

    Examples
    --------
    >>> z = np.zeros((32, 32)); z[16, 16] = -1.0
    >>> float(relief_response(z, 4.0)[16, 16]) > 0
    True
    """
    z = np.asarray(elevation_m, float)
    zf = np.fft.rfft2(z)
    radius = 0.5 * diameter_px
    floor = np.fft.irfft2(zf * _disk_kernel_fft(z.shape, 0.5 * radius), s=z.shape)
    rim = np.fft.irfft2(zf * _disk_kernel_fft(z.shape, 1.2 * radius, 0.8 * radius), s=z.shape)
    return (rim - floor) / diameter_px


def _sector_round(z, row, col, diameter_px, floor_value):
    """Number of the 8 angular sectors of the rim annulus that stand above `floor_value`."""
    ny, nx = z.shape
    radius = 0.5 * diameter_px
    reach = int(math.ceil(1.2 * radius)) + 1
    dr, dc = np.mgrid[-reach:reach + 1, -reach:reach + 1]
    r = np.hypot(dr, dc)
    ring = (r >= 0.8 * radius) & (r <= 1.2 * radius)
    vals = z[(row + dr[ring]) % ny, (col + dc[ring]) % nx]
    sector = ((np.arctan2(dr[ring], dc[ring]) + np.pi) / (2 * np.pi) * 8).astype(int) % 8
    above = 0
    for s in range(8):
        v = vals[sector == s]
        if len(v) and v.mean() > floor_value:
            above += 1
    return above


def _rim_crest_diameter_px(z, row, col, diameter_px):
    """Twice the radius of the highest azimuthal mean elevation within 0.7-1.4 of the
    detected radius: where a person would put the rim."""
    ny, nx = z.shape
    radius = 0.5 * diameter_px
    reach = int(math.ceil(1.45 * radius)) + 1
    dr, dc = np.mgrid[-reach:reach + 1, -reach:reach + 1]
    r = np.hypot(dr, dc)
    sel = (r >= 0.7 * radius) & (r <= 1.4 * radius)
    vals = z[(row + dr[sel]) % ny, (col + dc[sel]) % nx]
    step = 0.5  # radial bins of half a pixel
    k = np.floor(r[sel] / step).astype(int)
    k -= k.min()
    num = np.bincount(k)
    good = num > 0
    mean = np.bincount(k, weights=vals)[good] / num[good]
    radii = (np.bincount(k, weights=r[sel])[good] / num[good])
    return 2.0 * float(radii[int(np.argmax(mean))])


def image_counts(elevation_m, surface_meta, *, min_diameter_px=6.0, max_diameter_px=None,
                 min_relief=0.03, counter="image-counter", progress=None):
    """Find craters on an elevation grid alone (no truth), as a person would mark them.

    Parameters
    ----------
    elevation_m : (n, n) array_like
        Elevation [m] (periodic).
    surface_meta : dict
        ``surface.json`` contents: ``pixel_size_m``, ``shape``, ``surface_id``.
    min_diameter_px, max_diameter_px : float
        Range of trial diameters [px]; the maximum defaults to a quarter of the grid.
    min_relief : float
        Smallest rim-to-floor relief accepted, as a fraction of the diameter
        [dimensionless] (module Notes).
    counter : str
        Name in the ``counter`` column.
    progress : callable, optional
        ``progress(done, total)`` over the trial diameters.

    Returns
    -------
    counts : pandas.DataFrame
        interfaces.md counts columns, strongest detection first.
    """
    from scipy.ndimage import maximum_filter

    z_px = np.asarray(elevation_m, float) / float(surface_meta["pixel_size_m"])
    ny, nx = z_px.shape
    if max_diameter_px is None:
        max_diameter_px = min(ny, nx) / 4
    if not (min_diameter_px >= 3 and max_diameter_px > min_diameter_px):
        raise UserError(f"min_diameter_px: must be >= 3 and < max_diameter_px (got {min_diameter_px}, "
                        f"{max_diameter_px})")
    num_scales = int(math.floor(8 * math.log2(max_diameter_px / min_diameter_px))) + 1
    diameters = min_diameter_px * 2.0 ** (np.arange(num_scales) / 8)
    z_px = z_px - z_px.mean()
    stack = np.empty((num_scales, ny, nx))
    for i, d in enumerate(diameters):
        stack[i] = relief_response(z_px, d)
        if progress is not None:
            progress(i + 1, num_scales)
    # Local maxima over position (a window of about half the diameter) and scale.
    cands = []
    for i, d in enumerate(diameters):
        size = max(3, int(round(0.5 * d)) | 1)
        lo, hi = max(i - 1, 0), min(i + 2, num_scales)
        neigh = maximum_filter(stack[lo:hi], size=(hi - lo, size, size), mode="wrap")
        peak = (stack[i] >= neigh[i - lo]) & (stack[i] >= min_relief)
        rows, cols = np.nonzero(peak)
        for r, c in zip(rows, cols):
            cands.append((stack[i, r, c], i, r, c))
    cands.sort(key=lambda t: -t[0])
    kept = []
    for score, i, r, c in cands:
        d = diameters[i]
        # Parabolic refinement of log D from the neighbouring scales.
        if 0 < i < num_scales - 1:
            a, b, cc = stack[i - 1, r, c], stack[i, r, c], stack[i + 1, r, c]
            den = a - 2 * b + cc
            shift = 0.5 * (a - cc) / den if den < 0 else 0.0
            d = d * 2.0 ** (float(np.clip(shift, -0.5, 0.5)) / 8)
        clash = False
        for _, kd, kr, kc in kept:
            dy = (r - kr + ny / 2) % ny - ny / 2
            dx = (c - kc + nx / 2) % nx - nx / 2
            if math.hypot(dy, dx) < 0.35 * max(d, kd) and max(d, kd) / min(d, kd) < 1.6:
                clash = True
                break
        if clash:
            continue
        radius = 0.5 * diameters[i]
        reach = int(math.ceil(0.5 * radius))
        dr, dc = np.mgrid[-reach:reach + 1, -reach:reach + 1]
        inside = np.hypot(dr, dc) <= 0.5 * radius
        floor = z_px[(r + dr[inside]) % ny, (c + dc[inside]) % nx].mean()
        if _sector_round(z_px, r, c, diameters[i], floor) < 6:
            continue
        kept.append((score, _rim_crest_diameter_px(z_px, r, c, d), r, c))
    px = float(surface_meta["pixel_size_m"])
    x = np.array([k[3] for k in kept], float) * px
    y = np.array([k[2] for k in kept], float) * px
    dm = np.array([k[1] for k in kept], float) * px
    return _counts_frame(str(surface_meta["surface_id"]), x, y, dm, counter, (nx * px, ny * px))


def count_package(package_dir, out_csv=None, **options):
    """Run :func:`image_counts` on a counting package (``dem.tif`` + ``surface.json``).

    Reads nothing else from the folder, so the truth cannot leak in. Writes the
    counts CSV to `out_csv` (default ``counts-image-counter.csv`` in the folder) and
    returns the table.
    """
    from pathlib import Path

    from ctem.io import read_dem, read_surface_json, write_counts

    package_dir = Path(package_dir)
    meta = read_surface_json(package_dir / "surface.json")
    dem = read_dem(package_dir / "dem.tif")
    table = image_counts(dem, meta, **options)
    out_csv = Path(out_csv) if out_csv else package_dir / f"counts-{table['counter'].iloc[0] if len(table) else 'image-counter'}.csv"
    write_counts(out_csv, table)
    return table


__all__ = [
    "ROBBINS_2014_POSITION_ERROR", "ROBBINS_2014_DIAMETER_ERROR", "PAPER_FALSE_POSITIVE_FRACTION",
    "oracle_counts", "relief_response", "image_counts", "count_package",
]
