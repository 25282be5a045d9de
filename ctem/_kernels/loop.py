"""The compiled impact loop: one call forms a whole batch of pre-drawn, pre-scaled impacts.

Kernel rules (docs/architecture.md): only ndarrays and scalars, everything modified in
place, no grid allocated, no random numbers (every draw is made in Python, in bulk, by
:mod:`ctem.run`), only the wrapped window of each crater is touched (each stage kernel
guarantees that). The loop returns to Python only at batch ends, which :mod:`ctem.run`
places at tally, snapshot and checkpoint boundaries.

Order of the stages for each impact (docs/architecture.md "per-impact contract"):

1. ``mean_plane``: the pre-impact plane inside ``R`` (``ctem._kernels.stamp``);
2. ``form_crater``: bowl, floor and rim relative to that plane; rims raise older craters'
   tag baselines (``ctem._kernels.stamp``);
3. tagging and cookie cutting (``ctem._kernels.tags.tag_crater``), on the elevation
   just after the form, so that the stored original depth is that of the fresh crater.

The original v1.1 code emplaced the ejecta *before* the crater form (ctem-as-coded 1.3
steps 8-10) and tagged after both; the 2024 code forms first. We follow the project's
contract (form first). Ejecta with blanketing diffusion and slope collapse are stages
4 and 5 of that contract; their kernels are applied by :mod:`ctem.run` when present
(see the report in ``docs/performance.md``).

The pure-NumPy twin (``tests/reference/loop.py``) calls the same stage kernels one
impact at a time from Python; the tests check the two agree bit for bit.
"""

from ctem._kernels.stamp import FORM_PLANE, form_crater, mean_plane
from ctem._kernels.tags import tag_crater
from ctem._numba import jit

#: Columns of the per-impact ``impacts`` array given to :func:`form_batch`.
IMPACT_X_M = 0  #: centre x [m]
IMPACT_Y_M = 1  #: centre y [m]
IMPACT_DIAMETER_M = 2  #: final diameter [m]
IMPACT_ID = 3  #: crater id (>= 1), as a float
IMPACT_SIZE = 4

#: Counters returned by :func:`form_batch`.
STAT_TAGGED = 0  #: pixels tagged
STAT_CUT = 1  #: tags erased by cookie cutting
STAT_DROPPED = 2  #: tags lost to full layers
STAT_UPDATES = 3  #: pixel updates of the crater form
STAT_SIZE = 4



@jit
def form_batch(elevation_m, ejecta_thickness_m, tag_id, tag_is_rim, tag_baseline_m,
               tag_original_depth_m, crater_diameter_m, pixel_size_m, impacts, forms,
               cookie_cut_ratio, stats):
    """Form every impact of a batch, in order, on the surface and tag layers; in place.

    Parameters
    ----------
    elevation_m, ejecta_thickness_m : (n, n) float64 ndarrays
        Surface [m]; modified in place.
    tag_id, tag_is_rim, tag_baseline_m, tag_original_depth_m : (n, n, L) ndarrays
        Tag layers (int32, uint8, float32, float32); modified in place.
    crater_diameter_m : (num_ids,) float64 ndarray
        Diameter by crater id [m]; the caller has already filled the batch's ids.
    pixel_size_m : float
        Pixel side [m].
    impacts : (m, IMPACT_SIZE) float64 ndarray
        One row per impact (``IMPACT_*`` columns).
    forms : (m, FORM_SIZE) float64 ndarray
        The crater form vectors of ``ctem._kernels.stamp.form_crater``; the plane
        entries are overwritten here with each impact's pre-impact mean plane.
    cookie_cut_ratio : float
        As in ``ctem._kernels.tags.tag_crater``.
    stats : (STAT_SIZE,) int64 ndarray
        Counters, incremented in place.

    Notes
    -----
    Preconditions (checked by :func:`ctem.run.form_impacts`): every form satisfies
    ``form_crater``'s ``2 * blend * R <= n * pixel_size_m``; ids index
    `crater_diameter_m`. This kernel has more than the style guide's 8 parameters: the
    surface and the four tag layers are the shared engine state of docs/architecture.md.
    """
    for i in range(impacts.shape[0]):
        x_m = impacts[i, IMPACT_X_M]
        y_m = impacts[i, IMPACT_Y_M]
        diameter_m = impacts[i, IMPACT_DIAMETER_M]
        crater_id = int(impacts[i, IMPACT_ID])
        form = forms[i]
        z0_m, dzdx, dzdy = mean_plane(elevation_m, pixel_size_m, x_m, y_m, 0.5 * diameter_m)
        form[FORM_PLANE] = z0_m
        form[FORM_PLANE + 1] = dzdx
        form[FORM_PLANE + 2] = dzdy
        stats[STAT_UPDATES] += form_crater(elevation_m, ejecta_thickness_m, tag_id,
                                           tag_baseline_m, pixel_size_m, x_m, y_m, form)
        tagged, cut, dropped = tag_crater(tag_id, tag_is_rim, tag_baseline_m,
                                          tag_original_depth_m, elevation_m, pixel_size_m,
                                          x_m, y_m, diameter_m, crater_id, z0_m, dzdx, dzdy,
                                          crater_diameter_m, cookie_cut_ratio)
        stats[STAT_TAGGED] += tagged
        stats[STAT_CUT] += cut
        stats[STAT_DROPPED] += dropped
