"""Automatic crater detectors as counters: each writes a counts table and is calibrated like a person.

Owns three off-the-shelf detection methods beside the matched-filter image counter of
:mod:`calibration.synthetic`, and the dict :data:`DETECTORS` that picks one by name:

* ``hough``: circles found by the Hough gradient transform of OpenCV (``cv2.HoughCircles``,
  ``HOUGH_GRADIENT_ALT``) on the shaded relief a person sees (:func:`ctem.hillshade.hillshade`).
* ``log``: Laplacian-of-Gaussian blobs in scale space (the method of
  ``skimage.feature.blob_log``, computed periodically by FFT, peaks by scikit-image's
  ``peak_local_max``), kept when the scale-normalised response over the diameter passes a
  threshold.
* ``template``: normalised cross-correlation of scikit-image (``skimage.feature.match_template``)
  with the fresh v1.1 CTEM form (:func:`calibration.synthetic.template_crater`) at trial
  diameters ``2^(1/8)`` apart.
* ``matched-filter``: :func:`calibration.synthetic.image_counts` (the counter of ``ctem demo``).

Each sees only the elevation grid and ``surface.json`` (a counting package), never the
truth, and returns interfaces.md "Counts" columns, so ``ctem match`` and ``ctem fit`` give
its countability curves exactly as for a person. Their settings (the ``HOUGH_*``
constants and the keyword defaults) were chosen offline on engine sandbox surfaces with
seeds 51-53, which neither the demo (11-13) nor the comparison script (41-43) uses, by
``scripts/detector_comparison.py --tune``; the rule and the numbers are in
``docs/calibration.md`` ("Automatic detectors as counters").

Conventions: the surface is periodic: Hough works on the shaded relief padded periodically
by the largest crater's reach and keeps the circles whose centre falls in the original grid;
LoG and the template correlate periodically (FFT, ``mode="wrap"``); duplicates are found with
minimum-image distances, so a crater across a border is marked once, at its position. Pixel
(row, col) has its centre at ``x_m = col * pixel_size_m``, ``y_m = row * pixel_size_m``
(interfaces.md). Diameters are rim-to-rim, in pixels inside and metres in the table.
This module does not own matching, fitting or the image counter's method.
"""

from __future__ import annotations

import functools
import math

import numpy as np

from calibration.synthetic import (DEFAULT_MIN_DIAMETER_PX, SCALE_STEP, _counts_frame, count_package,
                                   image_counts, template_crater)
from ctem.errors import UserError

#: Two detections are the same crater when their centres are closer than this fraction
#: of the larger diameter and their diameters are within :data:`SAME_CRATER_RATIO`. The
#: matching tolerance of MRF15 (centre within 0.3 D) cannot tell them apart either.
SAME_CRATER_OFFSET = 0.3
SAME_CRATER_RATIO = 1.5

#: Hough defaults: sun azimuth [deg] (the cartographic north-west) and elevation [deg] of
#: the shaded relief; 45 deg was chosen offline over 30 deg (docs/calibration.md).
HOUGH_AZIMUTH_DEG = 315.0
HOUGH_SUN_ELEVATION_DEG = 45.0


def _check_range(ny, nx, min_diameter_px, max_diameter_px):
    """Validate the marked-diameter range [px]; return the maximum (default a quarter grid)."""
    if max_diameter_px is None:
        max_diameter_px = min(ny, nx) / 4
    if not (min_diameter_px >= 4 and max_diameter_px > min_diameter_px):
        raise UserError(f"min_diameter_px: must be >= 4 and < max_diameter_px (got {min_diameter_px}, "
                        f"{max_diameter_px})")
    return float(max_diameter_px)


def _check_unit_interval(name, value, *, closed_low=True):
    if not (math.isfinite(value) and (value >= 0 if closed_low else value > 0) and value <= 1):
        raise UserError(f"{name}: must be in {'[' if closed_low else '('}0, 1] (got {value})")


def _wrapped(image, margin):
    """`image` padded periodically by `margin` pixels on every side."""
    return np.pad(image, int(margin), mode="wrap")


def _inside(rows, cols, margin, shape):
    """Mask of padded-grid centres that lie in the original grid, and their original (row, col)."""
    rows = np.asarray(rows, float) - margin
    cols = np.asarray(cols, float) - margin
    keep = (rows >= -0.5) & (rows < shape[0] - 0.5) & (cols >= -0.5) & (cols < shape[1] - 0.5)
    return keep, rows, cols


def suppress_duplicates(rows, cols, diameters_px, scores, shape):
    """Indices of the detections kept when each crater may be marked once, best score first.

    A detection is dropped when its centre lies within ``SAME_CRATER_OFFSET`` (0.3) of the
    larger diameter of an already kept one (minimum-image distance on the periodic grid)
    and the two diameters are within a factor ``SAME_CRATER_RATIO`` (1.5): the same crater
    found again at a neighbouring position or scale. Small craters on a large one's floor
    or rim (size ratio above 1.5) are kept.

    Parameters
    ----------
    rows, cols : (n,) array_like
        Centres [px, fractional].
    diameters_px : (n,) array_like
        Diameters [px].
    scores : (n,) array_like
        Larger is better [any unit].
    shape : (int, int)
        Grid ``(ny, nx)`` [px].

    Returns
    -------
    keep : (m,) int ndarray
        Indices into the inputs, in decreasing score.

    Examples
    --------
    >>> suppress_duplicates([10, 11, 10], [10, 10, 40], [20, 21, 20], [1.0, 2.0, 0.5], (64, 64)).tolist()
    [1, 2]
    """
    rows, cols = np.asarray(rows, float), np.asarray(cols, float)
    d = np.asarray(diameters_px, float)
    ny, nx = shape
    kept = []
    for i in np.argsort(-np.asarray(scores, float), kind="stable"):
        if kept:
            k = np.asarray(kept)
            dy = (rows[i] - rows[k] + ny / 2) % ny - ny / 2
            dx = (cols[i] - cols[k] + nx / 2) % nx - nx / 2
            big = np.maximum(d[i], d[k])
            near = np.hypot(dy, dx) < SAME_CRATER_OFFSET * big
            if np.any(near & (big / np.minimum(d[i], d[k]) < SAME_CRATER_RATIO)):
                continue
        kept.append(int(i))
    return np.asarray(kept, dtype=int)


def _table(rows, cols, diameters_px, scores, surface_meta, counter, min_diameter_px, max_diameter_px):
    """Counts table of the detections in range, duplicates removed, best first."""
    ny, nx = surface_meta["shape"]
    d = np.asarray(diameters_px, float)
    ok = (d >= min_diameter_px) & (d <= max_diameter_px)
    rows, cols, d, scores = (np.asarray(a, float)[ok] for a in (rows, cols, d, scores))
    keep = suppress_duplicates(rows, cols, d, scores, (ny, nx))
    px = float(surface_meta["pixel_size_m"])
    return _counts_frame(str(surface_meta["surface_id"]), cols[keep] * px, rows[keep] * px,
                         d[keep] * px, counter, (nx * px, ny * px))


def _parabolic_shift(a, b, c):
    """Offset in steps of the maximum of the parabola through (-1, a), (0, b), (1, c), in [-0.5, 0.5]."""
    den = a - 2 * b + c
    return float(np.clip(0.5 * (a - c) / den, -0.5, 0.5)) if den < 0 else 0.0


# ------------------------------------------------------------------- Hough circles
def hough_counts(elevation_m, surface_meta, *, min_diameter_px=DEFAULT_MIN_DIAMETER_PX,
                 max_diameter_px=None, azimuth_deg=HOUGH_AZIMUTH_DEG,
                 sun_elevation_deg=HOUGH_SUN_ELEVATION_DEG, upsample=2, canny_high=100.0,
                 min_perfectness=0.9, counter="hough"):
    """Craters as circles of the Hough gradient transform on the shaded relief.

    The hillshade (:func:`ctem.hillshade.hillshade`, brightness in [0, 1] scaled to 0-255),
    enlarged `upsample` times by bicubic interpolation (OpenCV's edge and circle tests need
    rims of more than a few pixels: a 16 px crater's rim crest is only about 50 px long),
    is passed to ``cv2.HoughCircles`` with ``HOUGH_GRADIENT_ALT`` (Canny edges with
    high threshold `canny_high` and low half of it, circle centres voted along the edge
    gradients, then radii; ``param2`` = `min_perfectness`, how complete and circular the
    edge must be), accumulator resolution ``dp = 1.5`` (OpenCV's recommended value),
    centres at least `min_diameter_px` / 2 apart. The radius is that of the edge circle,
    which on the shaded relief is the rim crest (where the slope turns), so the diameter
    needs no scale factor. Detections keep the order OpenCV returns them in (its own
    ranking) and are deduplicated (:func:`suppress_duplicates`).

    Parameters
    ----------
    elevation_m, surface_meta, min_diameter_px, max_diameter_px
        As :func:`calibration.synthetic.image_counts`: elevation [m] (periodic),
        ``surface.json`` contents, range of marked diameters [px] (minimum >= 4, maximum
        by default a quarter of the grid).
    azimuth_deg, sun_elevation_deg : float
        Sun direction of the shaded relief [deg] (as the counting plugin's sliders).
    upsample : int
        Enlargement of the shaded relief before the transform [dimensionless], 1-4.
    canny_high : float
        High Canny threshold on the 0-255 shaded relief gradient [grey levels], > 0.
    min_perfectness : float
        OpenCV's circle perfectness threshold [dimensionless], in (0, 1].
    counter : str
        Name in the ``counter`` column.

    Returns
    -------
    counts : pandas.DataFrame
        interfaces.md counts columns, strongest first.

    References
    ----------
    .. [1] Yuen, H. K., Princen, J., Illingworth, J., & Kittler, J. (1990). Comparative
       study of Hough transform methods for circle finding. Image Vis. Comput., 8(1), 71-77.
    .. [2] OpenCV 4.x documentation, ``cv::HoughCircles`` (HOUGH_GRADIENT_ALT).
    """
    import cv2

    from ctem.hillshade import hillshade

    z = np.asarray(elevation_m, float)
    ny, nx = z.shape
    max_d = _check_range(ny, nx, min_diameter_px, max_diameter_px)
    if not (math.isfinite(canny_high) and canny_high > 0):
        raise UserError(f"canny_high: must be > 0 (got {canny_high})")
    _check_unit_interval("min_perfectness", min_perfectness, closed_low=False)
    if upsample not in (1, 2, 3, 4):
        raise UserError(f"upsample: must be 1, 2, 3 or 4 (got {upsample!r})")
    shade = hillshade(z, float(surface_meta["pixel_size_m"]), azimuth_deg=azimuth_deg,
                      elevation_deg=sun_elevation_deg)
    margin = int(math.ceil(0.6 * max_d)) + 2
    image = np.round(255.0 * _wrapped(shade, margin)).astype(np.uint8)
    if upsample > 1:
        image = cv2.resize(image, None, fx=upsample, fy=upsample, interpolation=cv2.INTER_CUBIC)
    circles = cv2.HoughCircles(image, cv2.HOUGH_GRADIENT_ALT, dp=1.5,
                               minDist=0.5 * min_diameter_px * upsample,
                               param1=float(canny_high), param2=float(min_perfectness),
                               minRadius=int(math.floor(0.5 * min_diameter_px * upsample)),
                               maxRadius=int(math.ceil(0.5 * max_d * upsample)))
    circles = np.empty((0, 3)) if circles is None else circles[0].astype(float)
    # cv2.resize maps pixel centres: source = (enlarged + 0.5) / upsample - 0.5.
    rows = (circles[:, 1] + 0.5) / upsample - 0.5
    cols = (circles[:, 0] + 0.5) / upsample - 0.5
    keep, rows, cols = _inside(rows, cols, margin, (ny, nx))
    d = 2.0 * circles[:, 2] / upsample
    # OpenCV's order is its own ranking: a decreasing score preserves it.
    score = -np.arange(len(d), dtype=float)
    return _table(rows[keep], cols[keep], d[keep], score[keep], surface_meta, counter,
                  min_diameter_px, max_d)


# ------------------------------------------------------------------- LoG blobs
_LOG_SCALE = {}


def _log_response(z_px, sigma_px, *, elevation_fft=None):
    """Scale-normalised LoG ``sigma^2 lap(G_sigma * z)`` [px] of a periodic grid; positive at a bowl.

    By FFT: the transform of ``lap(G_sigma * z)`` is ``-|k|^2 exp(-sigma^2 |k|^2 / 2) Z(k)``
    (k in radians per pixel), exact on the periodic grid. `elevation_fft` (``rfft2`` of
    `z_px`) may be passed to save a transform.
    """
    z_px = np.asarray(z_px, float)
    ny, nx = z_px.shape
    zf = np.fft.rfft2(z_px) if elevation_fft is None else elevation_fft
    k2 = ((2 * np.pi * np.fft.fftfreq(ny))[:, None] ** 2 + (2 * np.pi * np.fft.rfftfreq(nx))[None, :] ** 2)
    return sigma_px**2 * np.fft.irfft2(-k2 * np.exp(-0.5 * sigma_px**2 * k2) * zf, s=z_px.shape)


def log_sigma_per_diameter():
    """Gaussian scale at which the LoG response of a fresh crater peaks, over its diameter.

    Computed once (then cached) on :func:`calibration.synthetic.template_crater` of
    D = 40 px on a 256^2 grid: the parabolic peak in log sigma of the centre response of
    :func:`_log_response` over sigmas 2^(1/64) apart. A property of the LoG and the fresh
    v1.1 form (0.239; a Gaussian blob of radius R would give 1/(2 sqrt 2) = 0.354),
    not fitted to any engine truth; the detector divides a blob's sigma by it.
    """
    if "value" not in _LOG_SCALE:
        n, d = 256, 40.0
        z = template_crater(n, d)
        zf = np.fft.rfft2(z)
        sigmas = 0.3 * d * 2.0 ** (np.arange(-48, 33) / 64)
        resp = np.array([_log_response(z, s, elevation_fft=zf)[n // 2, n // 2] for s in sigmas])
        i = int(np.argmax(resp))
        shift = _parabolic_shift(resp[i - 1], resp[i], resp[i + 1])
        _LOG_SCALE["value"] = float(sigmas[i] * 2.0 ** (shift / 64) / d)
    return _LOG_SCALE["value"]


def log_counts(elevation_m, surface_meta, *, min_diameter_px=DEFAULT_MIN_DIAMETER_PX,
               max_diameter_px=None, min_response=0.05, counter="log"):
    """Craters as Laplacian-of-Gaussian blobs in scale space (Lindeberg 1998; scikit-image peaks).

    The scale-space blob detector of ``skimage.feature.blob_log``, with three changes for
    crater counting: the LoG is computed by FFT on the periodic grid (:func:`_log_response`;
    ``blob_log`` filters in space, at a cost growing with sigma, with reflecting borders);
    the response is divided by the diameter, so that the threshold is scale-free
    (``blob_log``'s ``sigma^2 LoG`` threshold is in pixels of relief and favours large
    craters); and the scale is refined by a parabola in log sigma. For sigmas 2^(1/8)
    apart covering the marked range (a crater of diameter D peaks at sigma =
    :func:`log_sigma_per_diameter` x D = 0.239 D), the stack ``sigma^2 lap(G * z)`` is
    searched for local maxima over (scale, row, col) by ``skimage.feature.peak_local_max``
    (a 3 x 3 x 3 neighbourhood, as ``blob_log``); a maximum is kept when its response over
    the diameter (0.101 at a fresh v1.1 crater's centre) is at least `min_response`, and the
    same crater found twice is dropped
    (:func:`suppress_duplicates`, in place of ``blob_log``'s overlap pruning).

    Parameters
    ----------
    elevation_m, surface_meta, min_diameter_px, max_diameter_px, counter
        As :func:`hough_counts`.
    min_response : float
        Smallest ``sigma^2 lap(G * z) / D`` [dimensionless], in (0, 1].

    Returns
    -------
    counts : pandas.DataFrame
        interfaces.md counts columns, strongest response first.

    References
    ----------
    .. [1] Lindeberg, T. (1998). Feature detection with automatic scale selection.
       Int. J. Comput. Vis., 30(2), 79-116. doi:10.1023/A:1008045108935
    """
    from skimage.feature import peak_local_max

    z_px = np.asarray(elevation_m, float) / float(surface_meta["pixel_size_m"])
    ny, nx = z_px.shape
    max_d = _check_range(ny, nx, min_diameter_px, max_diameter_px)
    _check_unit_interval("min_response", min_response, closed_low=False)
    k = log_sigma_per_diameter()
    trials = _trial_diameters(min_diameter_px, max_d)
    zf = np.fft.rfft2(z_px - z_px.mean())
    # Scale selection on sigma^2 LoG (Lindeberg's gamma = 1, where k was computed); the
    # threshold on sigma^2 LoG / D, whose least possible value in range bounds the search.
    stack = np.stack([_log_response(z_px, k * d, elevation_fft=zf) for d in trials])
    peaks = peak_local_max(stack, threshold_abs=min_response * trials[0], footprint=np.ones((3, 3, 3)),
                           exclude_border=False)
    peaks = peaks[(peaks[:, 0] > 0) & (peaks[:, 0] < len(trials) - 1)]
    i, r, c = peaks.T
    score = stack[i, r, c] / trials[i]
    d = np.array([trials[a] * SCALE_STEP ** _parabolic_shift(stack[a - 1, b, e], stack[a, b, e],
                                                              stack[a + 1, b, e])
                  for a, b, e in peaks])
    ok = score >= min_response
    return _table(r[ok], c[ok], d[ok], score[ok], surface_meta, counter, min_diameter_px, max_d)


def _trial_diameters(min_diameter_px, max_diameter_px):
    """Trial diameters [px] 2^(1/8) apart, one step beyond the marked range on each side.

    One step beyond so that a crater at either end of the range is a true maximum over scale.
    """
    lo, hi = min_diameter_px / SCALE_STEP, max_diameter_px * SCALE_STEP
    num_scales = int(math.ceil(math.log(hi / lo) / math.log(SCALE_STEP))) + 1
    return lo * SCALE_STEP ** np.arange(num_scales)


# ------------------------------------------------------------------- template matching
def template_counts(elevation_m, surface_meta, *, min_diameter_px=DEFAULT_MIN_DIAMETER_PX,
                    max_diameter_px=None, min_correlation=0.4, counter="template"):
    """Craters as peaks of normalised cross-correlation with the fresh crater form (scikit-image).

    For trial diameters ``D`` 2^(1/8) apart (one step beyond the marked range each side),
    ``skimage.feature.match_template`` correlates the elevation with
    :func:`calibration.synthetic.template_crater` of diameter D on a square of side about
    2 D (the bowl, the rim and its near flank), padded periodically (``mode="wrap"``). The
    normalised cross-correlation is in [-1, 1] and blind to depth, so shallow but
    crater-shaped features score as well as fresh ones. Candidates are local maxima over
    position (a window of half the trial diameter) and over the neighbouring scales with
    correlation of at least `min_correlation`; the diameter is refined by a parabola in
    log D (the template matches itself best at its own diameter, so no scale factor).

    Parameters
    ----------
    elevation_m, surface_meta, min_diameter_px, max_diameter_px, counter
        As :func:`hough_counts`.
    min_correlation : float
        Smallest normalised cross-correlation [dimensionless], in (0, 1].

    Returns
    -------
    counts : pandas.DataFrame
        interfaces.md counts columns, best correlation first.

    References
    ----------
    .. [1] Lewis, J. P. (1995). Fast normalized cross-correlation. Vision Interface, 120-123.
    """
    from scipy.ndimage import maximum_filter
    from skimage.feature import match_template

    z_px = np.asarray(elevation_m, float) / float(surface_meta["pixel_size_m"])
    ny, nx = z_px.shape
    max_d = _check_range(ny, nx, min_diameter_px, max_diameter_px)
    _check_unit_interval("min_correlation", min_correlation, closed_low=False)
    trials = _trial_diameters(min_diameter_px, max_d)
    num_scales = len(trials)
    stack = np.empty((num_scales, ny, nx))
    for i, d in enumerate(trials):
        side = 2 * int(math.ceil(d)) + 1
        c = (side - 1) / 2
        stack[i] = match_template(z_px, template_crater(side, d, centre=(c, c)), pad_input=True,
                                  mode="wrap")
    rows_all, cols_all, d_all, score_all = [], [], [], []
    for i in range(1, num_scales - 1):
        size = max(3, int(round(0.5 * trials[i])) | 1)
        neigh = maximum_filter(stack[i - 1:i + 2], size=(3, size, size), mode="wrap")[1]
        rows, cols = np.nonzero((stack[i] >= neigh) & (stack[i] >= min_correlation))
        for r, c in zip(rows, cols):
            shift = _parabolic_shift(stack[i - 1, r, c], stack[i, r, c], stack[i + 1, r, c])
            rows_all.append(r)
            cols_all.append(c)
            d_all.append(trials[i] * SCALE_STEP**shift)
            score_all.append(stack[i, r, c])
    return _table(rows_all, cols_all, d_all, score_all, surface_meta, counter, min_diameter_px, max_d)


#: The detectors by name (style guide A.5): each ``f(elevation_m, surface_meta, *,
#: min_diameter_px, max_diameter_px, counter)`` returns a counts table.
DETECTORS = {
    "hough": hough_counts,
    "log": log_counts,
    "template": template_counts,
    "matched-filter": image_counts,
}


def detect_craters(elevation_m, surface_meta, method, *, min_diameter_px=DEFAULT_MIN_DIAMETER_PX,
                   max_diameter_px=None, counter=None):
    """Run the detector `method` (a key of :data:`DETECTORS`) with its offline-chosen settings.

    `counter` defaults to the method's name. Raises :class:`UserError` for an unknown
    method or a bad diameter range.
    """
    if method not in DETECTORS:
        raise UserError(f"method: must be one of {', '.join(DETECTORS)} (got {method!r})")
    return DETECTORS[method](elevation_m, surface_meta, min_diameter_px=min_diameter_px,
                             max_diameter_px=max_diameter_px, counter=counter or method)


def detect_package(package_dir, method, out_csv, *, min_diameter_m=None, counter=None):
    """Run the detector `method` on a counting package (``dem.tif`` + ``surface.json`` only).

    :func:`calibration.synthetic.count_package` with :func:`detect_craters`: reads nothing
    else from the folder, so the truth cannot leak in. `min_diameter_m` [m] sets the
    smallest marked diameter (default :data:`DEFAULT_MIN_DIAMETER_PX` pixels). Returns the
    table, also written to `out_csv` with :func:`ctem.io.write_counts`.
    """
    return count_package(package_dir, out_csv, detector=functools.partial(detect_craters, method=method),
                         min_diameter_m=min_diameter_m, counter=counter)


__all__ = ["SAME_CRATER_OFFSET", "SAME_CRATER_RATIO", "DETECTORS", "suppress_duplicates",
           "hough_counts", "log_sigma_per_diameter", "log_counts", "template_counts",
           "detect_craters", "detect_package"]
