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
1. **Matched filter.** For trial diameters ``D`` 2^(1/8) apart, the local relief
   ``rim - floor`` is the mean elevation in the annulus ``0.8 R <= r <= 1.2 R`` minus the
   mean in the disk ``r <= 0.5 R`` (R = D/2), for every pixel at once by periodic FFT
   convolution (:func:`relief_response`). Divided by D it is scale-free: about 0.15 for
   a fresh crater, small for noise or for a crater seen at a wrong scale.
2. **Candidates** are local maxima over position (a window of half the trial diameter)
   and scale above ``min_relief`` (0.06 of D). The scale is refined by a parabola in log D
   and turned into the rim-to-rim diameter by :func:`filter_scale_per_diameter` (the
   filter peaks at 0.895 D on the fresh v1.1 CTEM form, :func:`template_crater`: a
   property of the filter and the form, not fitted to any engine truth).
3. **Most prominent first**: candidates are taken in order of the relief in pixels (score
   x D), as a person sees the big crater before the pits on its floor; a candidate is
   dropped as the same feature again when its centre is within 0.35 of the larger
   diameter of an accepted mark (sizes within a factor 2.5), or within 0.5 at similar
   size (1.3).
4. **Tests a careful person applies** (:func:`crater_shape_measures`): a closed rim (at
   least ``min_sectors`` = 12 of 16 sectors of the ring stand above the floor by half the
   relief), a circular rim crest (the crest radius of 8 sectors scatters by at most
   ``max_crest_scatter`` = 15 %), and contrast against the terrain around it (the relief
   at least ``min_contrast`` = 1.5 robust standard deviations of the terrain in
   ``1.6-2.4 R``). Only marks of at least ``min_diameter_px`` (8 px) are made: people do
   not count craters a few pixels across (MRF15 Table 1's smallest counted craters were
   9-21 px).

Defaults were chosen offline on engine sandbox surfaces (400^2, 1.23 mm/px; seeds 21-23,
never the demo's), scoring against their truth, which the counter never sees. Measured
(``docs/calibration.md``, "Image counter on engine surfaces"): 0.4-1.9 % of marks are false
positives (the previous version: 27-41 %; the paper's person: 0.5 %), median
``|ln(D_mark/D)|`` 0.011-0.018 with 89-97 % of diameters within 10 %, and completeness of
craters >= 16 px of 0.87-0.98 at p_score >= 0.5 against 0.06-0.55 below, in about 1 s per
400^2 surface. Caveat: where a size class sits at ``min_diameter_px`` (the 10 mm class is
8.2 px on the demo's surfaces) part of its completeness is the cut, not the terrain.
"""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np

from ctem.countability import CountabilityParams, p_score
from ctem.errors import UserError
from ctem.io import read_dem, read_surface_json, write_counts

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
#: The fresh simple-crater form the matched filter is calibrated on (v1.1 CTEM,
#: ctem-as-coded 1.7 and 2.3): depth rim crest to floor / D (``DDRATIO``), rim height
#: / D (``RDRATIO``) and the exterior power-law index (``RIMDROP``).
TEMPLATE_DEPTH_TO_DIAMETER = 0.19
TEMPLATE_RIM_TO_DIAMETER = 0.039
TEMPLATE_RIM_DROP = 4.2
#: Trial diameters are this factor apart [dimensionless].
SCALE_STEP = 2.0 ** (1 / 8)
#: Default smallest marked diameter [px]. People do not mark craters a few pixels
#: across: the smallest counted craters of MRF15 Table 1 were 9-21 px
#: (:func:`ctem.sandbox.implied_geometry`), and below about 8 px the rim is one or two
#: pixels wide and indistinguishable from the roughness.
DEFAULT_MIN_DIAMETER_PX = 8.0


def _disk_kernel_fft(shape, radius_px, inner_px=0.0):
    """FFT of the normalised indicator of ``inner < r <= radius`` centred on (0, 0), periodic."""
    ny, nx = shape
    dy = np.minimum(np.arange(ny), ny - np.arange(ny))[:, None]
    dx = np.minimum(np.arange(nx), nx - np.arange(nx))[None, :]
    r = np.hypot(dy, dx)
    k = ((r <= radius_px) & (r >= inner_px)).astype(float)
    k /= k.sum()
    return np.fft.rfft2(k)


def relief_response(elevation_m, diameter_px, *, elevation_fft=None):
    """Scale-free rim-minus-floor relief at every pixel for one trial diameter.

    Returns ``(mean z in 0.8R..1.2R - mean z in r <= 0.5R) / D`` [dimensionless]
    with R = D / 2, D in pixels and z in pixel units of length (the elevation divided
    by the pixel size is done by the caller), computed by periodic FFT convolution.
    `elevation_fft` (``numpy.fft.rfft2`` of the grid) may be passed to save a transform.

    Examples
    --------
    >>> z = np.zeros((32, 32)); z[16, 16] = -1.0
    >>> float(relief_response(z, 4.0)[16, 16]) > 0
    True
    """
    z = np.asarray(elevation_m, float)
    zf = np.fft.rfft2(z) if elevation_fft is None else elevation_fft
    radius = 0.5 * diameter_px
    floor = np.fft.irfft2(zf * _disk_kernel_fft(z.shape, 0.5 * radius), s=z.shape)
    rim = np.fft.irfft2(zf * _disk_kernel_fft(z.shape, 1.2 * radius, 0.8 * radius), s=z.shape)
    return (rim - floor) / diameter_px


def template_crater(n, diameter_px, centre=None):
    """A fresh simple crater of the v1.1 CTEM form on a flat periodic ``n x n`` grid [px].

    Parabolic bowl ``z = -(d - h) + d (r/R)^2`` inside R, rim ``h (R/r)^4.2`` outside,
    with ``d = 0.19 D`` and ``h = 0.039 D`` (ctem-as-coded 1.7, 2.3; the module
    constants ``TEMPLATE_*``), elevation in pixel units, centred on `centre` (row, col).
    """
    cy, cx = (n / 2, n / 2) if centre is None else centre
    rows, cols = np.indices((n, n), dtype=float)
    dy = (rows - cy + n / 2) % n - n / 2
    dx = (cols - cx + n / 2) % n - n / 2
    radius = 0.5 * diameter_px
    s = np.maximum(np.hypot(dx, dy) / radius, 1e-9)
    depth = TEMPLATE_DEPTH_TO_DIAMETER * diameter_px
    rim = TEMPLATE_RIM_TO_DIAMETER * diameter_px
    return np.where(s <= 1, -(depth - rim) + depth * s**2, rim * s**-TEMPLATE_RIM_DROP)


_FILTER_SCALE = {}


def filter_scale_per_diameter():
    """Trial diameter at which the matched filter peaks on a fresh crater, over its diameter.

    Computed (once, then cached) on :func:`template_crater` of D = 40 px on a 256^2 grid,
    by the parabolic peak of :func:`relief_response` at the centre over trial diameters
    2^(1/64) apart. The counter divides the best trial diameter by this factor to give
    the rim-to-rim diameter: it is a property of the filter and of the fresh form, not
    fitted to any engine truth. About 0.91 (the annulus 0.8-1.2 R reaches the rim crest
    before R does).
    """
    if "value" not in _FILTER_SCALE:
        n, d = 256, 40.0
        z = template_crater(n, d)
        zf = np.fft.rfft2(z)
        trials = d * 2.0 ** (np.arange(-32, 17) / 64)
        resp = np.array([relief_response(z, t, elevation_fft=zf)[n // 2, n // 2] for t in trials])
        i = int(np.argmax(resp))
        a, b, c = resp[i - 1], resp[i], resp[i + 1]
        shift = 0.5 * (a - c) / (a - 2 * b + c)
        _FILTER_SCALE["value"] = float(trials[i] * 2.0 ** (shift / 64) / d)
    return _FILTER_SCALE["value"]


def _patch(z, row, col, reach):
    """Periodic square patch of half-width `reach` around (row, col), with offsets."""
    ny, nx = z.shape
    dr, dc = np.mgrid[-reach:reach + 1, -reach:reach + 1]
    return z[(row + dr) % ny, (col + dc) % nx], dr, dc


def crater_shape_measures(z_px, row, col, filter_diameter_px, *, num_sectors=16):
    """Measures of how much a candidate looks like a crater, seen from its centre pixel.

    All on the elevation `z_px` in pixel units, around the pixel (row, col), with the
    filter's ring and disk of trial diameter D (R = D/2):

    * ``relief``: mean of the ring ``0.8R..1.2R`` minus the mean of the disk ``r <= 0.5R``,
      over D [dimensionless] (the filter response; about 0.16 for a fresh crater);
    * ``sectors``: how many of `num_sectors` angular sectors of the ring stand above the
      floor by at least half the relief (a closed rim: all of them);
    * ``crest_scatter``: coefficient of variation of the radius of the highest azimuthal
      mean elevation in 8 sectors, searched in ``0.6R..1.6R`` [dimensionless]: 0 for a
      circular rim crest, about 0.3 for random terrain;
    * ``contrast``: the relief [px] over the robust (1.4826 MAD) standard deviation of the
      terrain in the annulus ``1.6R..2.4R`` once its azimuthal mean at each radius is
      removed [px] (how far the crater stands out of the roughness around it).

    Returns
    -------
    dict
        ``relief, sectors, crest_scatter, contrast``.
    """
    radius = 0.5 * filter_diameter_px
    reach = int(math.ceil(2.4 * radius)) + 1
    patch, dr, dc = _patch(z_px, row, col, reach)
    r_px = np.hypot(dr, dc)
    s = r_px / radius
    sector = ((np.arctan2(dr, dc) + np.pi) / (2 * np.pi) * num_sectors).astype(int) % num_sectors
    floor = patch[s <= 0.5].mean()
    ring = (s >= 0.8) & (s <= 1.2)
    relief = patch[ring].mean() - floor
    ring_sector = (np.bincount(sector[ring], weights=patch[ring], minlength=num_sectors)
                   / np.maximum(np.bincount(sector[ring], minlength=num_sectors), 1))
    sectors = int(np.sum(ring_sector - floor >= 0.5 * relief)) if relief > 0 else 0
    # Rim crest radius in 8 sectors: radial bins of max(0.5 px, 0.05 R).
    band = (s >= 0.6) & (s <= 1.6)
    step = max(0.5, 0.05 * radius)
    k = np.floor((r_px[band] - 0.6 * radius) / step).astype(int)
    sec8 = sector[band] * 8 // num_sectors
    num_k = int(k.max()) + 1
    key = sec8 * num_k + k
    cnt = np.bincount(key, minlength=8 * num_k).reshape(8, num_k)
    tot = np.bincount(key, weights=patch[band], minlength=8 * num_k).reshape(8, num_k)
    rad = np.bincount(key, weights=r_px[band], minlength=8 * num_k).reshape(8, num_k)
    mean = np.where(cnt > 0, tot / np.maximum(cnt, 1), -np.inf)
    j = np.argmax(mean, axis=1)
    crest_r = rad[np.arange(8), j] / np.maximum(cnt[np.arange(8), j], 1)
    crest_scatter = float(crest_r.std() / crest_r.mean())
    ext = (s >= 1.6) & (s <= 2.4)
    ke = np.floor(r_px[ext]).astype(int)
    ke -= ke.min()
    trend = np.bincount(ke, weights=patch[ext]) / np.maximum(np.bincount(ke), 1)
    resid = patch[ext] - trend[ke]
    rough = 1.4826 * float(np.median(np.abs(resid - np.median(resid))))
    contrast = float(relief / rough) if rough > 0 else math.inf
    return {"relief": float(relief / filter_diameter_px), "sectors": sectors,
            "crest_scatter": crest_scatter, "contrast": contrast}


def image_counts(elevation_m, surface_meta, *, min_diameter_px=DEFAULT_MIN_DIAMETER_PX,
                 max_diameter_px=None, min_relief=0.06, min_sectors=12, max_crest_scatter=0.15,
                 min_contrast=1.5, counter="image-counter", progress=None):
    """Find craters on an elevation grid alone (no truth), as a careful person would mark them.

    Method in the module docstring ("Image counter method").

    Parameters
    ----------
    elevation_m : (n, n) array_like
        Elevation [m] (periodic).
    surface_meta : dict
        ``surface.json`` contents: ``pixel_size_m``, ``shape``, ``surface_id``.
    min_diameter_px, max_diameter_px : float
        Range of marked diameters [px]; the minimum must be >= 4, the maximum defaults
        to a quarter of the grid.
    min_relief : float
        Smallest filter relief (ring minus floor) / D accepted [dimensionless], in
        [0, 1); a fresh crater gives about 0.16.
    min_sectors : int
        Of 16 sectors of the rim ring, how many must stand above the floor by at least
        half the relief, in [0, 16].
    max_crest_scatter : float
        Largest coefficient of variation of the rim crest radius over 8 sectors
        [dimensionless], >= 0.
    min_contrast : float
        Smallest relief over the robust roughness around the crater [dimensionless], >= 0.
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
    if not (min_diameter_px >= 4 and max_diameter_px > min_diameter_px):
        raise UserError(f"min_diameter_px: must be >= 4 and < max_diameter_px (got {min_diameter_px}, "
                        f"{max_diameter_px})")
    for name, v, lo, hi in (("min_relief", min_relief, 0, 1), ("min_sectors", min_sectors, 0, 16),
                            ("max_crest_scatter", max_crest_scatter, 0, math.inf),
                            ("min_contrast", min_contrast, 0, math.inf)):
        if not (lo <= v <= hi) or (name == "min_relief" and v >= 1):
            raise UserError(f"{name}: must be in [{lo}, {hi}{')' if name == 'min_relief' else ']'} (got {v})")
    factor = filter_scale_per_diameter()
    # Trial diameters of the filter: one step beyond the marked range on each side, so
    # that a crater at either end is a true maximum over scale.
    lo_trial = factor * min_diameter_px / SCALE_STEP
    hi_trial = factor * max_diameter_px * SCALE_STEP
    num_scales = int(math.ceil(math.log(hi_trial / lo_trial) / math.log(SCALE_STEP))) + 1
    trials = lo_trial * SCALE_STEP ** np.arange(num_scales)
    z_px = z_px - z_px.mean()
    zf = np.fft.rfft2(z_px)
    stack = np.empty((num_scales, ny, nx))
    for i, d in enumerate(trials):
        stack[i] = relief_response(z_px, d, elevation_fft=zf)
        if progress is not None:
            progress(i + 1, num_scales)
    # Local maxima over position (a window of about half the diameter) and scale.
    cand_score, cand_scale, cand_row, cand_col = [], [], [], []
    for i in range(1, num_scales - 1):
        size = max(3, int(round(0.5 * trials[i])) | 1)
        neigh = maximum_filter(stack[i - 1:i + 2], size=(3, size, size), mode="wrap")[1]
        rows, cols = np.nonzero((stack[i] >= neigh) & (stack[i] >= min_relief))
        cand_score.append(stack[i, rows, cols])
        cand_scale.append(np.full(len(rows), i))
        cand_row.append(rows)
        cand_col.append(cols)
    score = np.concatenate(cand_score) if cand_score else np.empty(0)
    scale = np.concatenate(cand_scale) if cand_score else np.empty(0, int)
    # The most prominent first: by the relief in pixels (score x trial diameter), so that
    # a crater is found at its own scale before a smaller feature on its floor or wall.
    order = np.argsort(-score * trials[scale], kind="stable")
    scale = scale[order]
    rows = np.concatenate(cand_row)[order] if cand_score else np.empty(0, int)
    cols = np.concatenate(cand_col)[order] if cand_score else np.empty(0, int)
    kept_r, kept_c, kept_d = [], [], []
    for i, r, c in zip(scale, rows, cols):
        # Parabolic refinement of log D over the neighbouring scales.
        a, b, cc = stack[i - 1, r, c], stack[i, r, c], stack[i + 1, r, c]
        den = a - 2 * b + cc
        shift = float(np.clip(0.5 * (a - cc) / den, -0.5, 0.5)) if den < 0 else 0.0
        d_filter = trials[i] * SCALE_STEP ** shift
        d = d_filter / factor
        if not (min_diameter_px <= d <= max_diameter_px):
            continue
        if kept_d:
            kd = np.asarray(kept_d)
            dy = (r - np.asarray(kept_r) + ny / 2) % ny - ny / 2
            dx = (c - np.asarray(kept_c) + nx / 2) % nx - nx / 2
            dist = np.hypot(dy, dx)
            big = np.maximum(d, kd)
            ratio = big / np.minimum(d, kd)
            # The same feature seen again: centres within 0.35 of the larger diameter
            # and sizes within 2.5, or overlapping by half the radius at similar size.
            if np.any(((dist < 0.35 * big) & (ratio < 2.5)) | ((dist < 0.5 * big) & (ratio < 1.3))):
                continue
        m = crater_shape_measures(z_px, int(r), int(c), d_filter)
        if (m["sectors"] < min_sectors or m["crest_scatter"] > max_crest_scatter
                or m["contrast"] < min_contrast):
            continue
        kept_r.append(int(r))
        kept_c.append(int(c))
        kept_d.append(d)
    px = float(surface_meta["pixel_size_m"])
    x = np.array(kept_c, float) * px
    y = np.array(kept_r, float) * px
    dm = np.array(kept_d, float) * px
    return _counts_frame(str(surface_meta["surface_id"]), x, y, dm, counter, (nx * px, ny * px))


def count_package(package_dir, out_csv=None, *, detector=None, min_diameter_m=None, **options):
    """Run a crater counter on a counting package (``dem.tif`` + ``surface.json``); write the counts.

    Reads nothing else from the folder, so the truth cannot leak in. `detector` is a
    function ``(elevation_m, surface_meta, **options) -> counts table``, default
    :func:`image_counts` (:func:`calibration.detectors.detect_package` passes the others).
    `min_diameter_m` [m], if given, becomes the detector's ``min_diameter_px``. Writes the
    counts CSV with :func:`ctem.io.write_counts` to `out_csv` (default
    ``counts-<counter>.csv`` in the folder) and returns the table.
    """
    package_dir = Path(package_dir)
    if not package_dir.is_dir():
        raise UserError(f"package: {package_dir} is not a folder")
    meta = read_surface_json(package_dir / "surface.json")
    dem = read_dem(package_dir / "dem.tif")
    if min_diameter_m is not None:
        if not (math.isfinite(min_diameter_m) and min_diameter_m > 0):
            raise UserError(f"min_diameter_m: must be > 0 (got {min_diameter_m})")
        options["min_diameter_px"] = min_diameter_m / meta["pixel_size_m"]
    table = (detector or image_counts)(dem, meta, **options)
    out_csv = Path(out_csv) if out_csv else package_dir / f"counts-{table['counter'].iloc[0] if len(table) else 'image-counter'}.csv"
    write_counts(out_csv, table)
    return table


__all__ = [
    "ROBBINS_2014_POSITION_ERROR", "ROBBINS_2014_DIAMETER_ERROR", "PAPER_FALSE_POSITIVE_FRACTION",
    "DEFAULT_MIN_DIAMETER_PX", "oracle_counts", "relief_response", "template_crater",
    "filter_scale_per_diameter", "crater_shape_measures", "image_counts", "count_package",
]
