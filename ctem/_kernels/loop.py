"""The compiled impact loop: one call forms a whole batch of pre-drawn, pre-scaled impacts.

Kernel rules (docs/architecture.md): only ndarrays, records, tuples and scalars, everything modified in
place, no grid allocated (scratch windows are passed in), no random numbers (every draw,
the rays' included, is made in Python, in bulk, by :mod:`ctem.run`), only the wrapped
window of each crater is touched (each stage kernel guarantees that). The loop returns to
Python only at batch ends, which :mod:`ctem.run` places at tally, snapshot and
checkpoint boundaries. The batch kernels take their array arguments borrowed
(:func:`ctem._kernels.bitcast.borrowed`): numba then counts no references to them at the
calls of the stages (an atomic add on an owner both threads of the wave kernel share, some
50 an impact before; 8 % of a one-thread kernel's time on a Sinus Medii state).

Order of the stages for each impact (docs/architecture.md "per-impact contract"):

1. ``mean_plane``: the pre-impact plane inside ``R`` (``ctem._kernels.stamp``);
2. ``form_crater``: bowl, floor and rim relative to that plane; rims raise older craters'
   tag baselines (``ctem._kernels.stamp``);
3. ejecta: the blanket on its window (``ctem._kernels.ejecta.ejecta_window``), the
   terrain beneath diffused with ``K_d = soften_factor * b_e * l_px`` (MRF15 Sec. 2.3.3;
   ``ctem._kernels.diffusion.diffuse_blanket``), then the blanket added
   (``ctem._kernels.ejecta.add_window``), exactly as :func:`ctem.ejecta.emplace_ejecta`;
4. tagging and cookie cutting (``ctem._kernels.tags.tag_crater``);
5. slope collapse on the window of half-width ``D`` around the centre (v1.1
   ``crater_slope_collapse`` box), ``ctem._kernels.collapse.collapse_window``.

The original v1.1 code emplaced the ejecta *before* the crater form and tagged after
both, then collapsed (ctem-as-coded 1.3 steps 8-11); the 2024 code forms first and tags
after collapse. We follow the project's contract (form, ejecta, tag, collapse): the
stored original depth is that of the fresh crater with its own ejecta, before collapse.

The twin (``tests/reference/loop.py``) runs the same stages in the same order, one impact
at a time, in plain Python: the NumPy twins of the stage kernels (``tests/reference/``) on
windows of its own, calling no compiled code (only the layout constants come from here).
``tests/ctem/test_run.py`` checks that a compiled batch gives the twin's tags exactly and
its heights to rounding (1e-12 m; tag baselines and depths to float32 rounding).

Changed tiles (for the incremental tally, :mod:`ctem.tally`): :func:`form_batch_marking`
also marks, for each impact, every tile of a coarse periodic tile grid that meets the
window its stages may change: the union of the crater form's reach
(``form.reach_m``), the ejecta and blanketing-diffusion window (``params.max_radius_m``), the
tagged footprint and the collapse window (half-width ``D``), all centred on the impact,
plus the one-pixel margin of ``window_spec``. Outside it no elevation, ejecta cover, tag
or tag baseline changes. :func:`form_batch` is the same loop without the tile grid.

Untracked craters: an impact of id 0 goes through every stage but tagging (no tags, no
cookie cutting); its rim still lifts older craters' tag baselines. Layered targets:
:func:`form_batch_layered` chooses, impact by impact, between two precomputed crater
sizes (regolith and bedrock) from the ejecta cover at the centre pixel at that moment,
then runs the same stages (:func:`form_impact`); see :mod:`ctem.run.layers` for the rule.
It also gives the ids of tracked craters as it forms them, so :mod:`ctem.run` sends a
one-layer run with untracked craters through it too, with the bedrock never chosen.
Moving the stages into :func:`form_impact` left the shipped presets' bits unchanged
(mare-nostrum 300^2 seed 2, compiled afresh).
"""

from typing import NamedTuple

import numpy as np

from ctem._kernels.bitcast import borrowed
from ctem._kernels.collapse import collapse_window
from ctem._kernels.diffusion import diffuse_blanket
from ctem._kernels.ejecta import add_window, ejecta_window, ray_reaches_m
from ctem._kernels.stamp import (WIN_COL0, WIN_HEIGHT, WIN_ROW0, WIN_SIZE,
                                 WIN_WIDTH, form_crater, mean_plane, window_spec, wrap)
from ctem._kernels.tags import footprint_radius_m, tag_crater
from ctem._kernels.tally import mark_window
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
STAT_EJECTA_PIXELS = 4  #: pixels that received ejecta
STAT_DIFFUSION_SUBSTEPS = 5  #: explicit sub-steps of the blanketing diffusion
STAT_COLLAPSE_ITER = 6  #: slope-collapse passes
STAT_SIZE = 7

class LoopOptions(NamedTuple):
    """The switches and constants of the impact loop, the ``options`` argument of
    :func:`form_batch` (a named tuple: numba types it field by field; built by
    ``ctem.run.loop.loop_options`` from the configuration)."""

    cookie_cut_ratio: float  #: as ``ctem._kernels.tags.tag_crater`` [dimensionless]
    soften_factor: float  #: K_d / (b_e l_px); 0 = no blanketing diffusion [dimensionless]
    ejecta: bool  #: emplace ejecta
    collapse: bool  #: slope collapse
    critical_tangent: float  #: tan of the angle of repose [dimensionless]
    collapse_tolerance_m: float  #: collapse tolerance [m]
    collapse_max_iter: int  #: bound on collapse passes

#: Layer codes of :func:`form_batch_layered` (``ctem.run.layers``).
LAYER_REGOLITH = 0  #: scaled in the regolith
LAYER_BEDROCK = 1  #: scaled in the bedrock
LAYER_NOT_FORMED = 2  #: added: no resolvable mark in the layer chosen, not formed



@jit
def form_batch(elevation_m, ejecta_thickness_m, tags, crater_diameter_m, pixel_size_m, impacts,
               forms, ejecta, options, scratch, stats):
    """Form every impact of a batch, in order, on the surface and tag layers; in place.

    :func:`form_batch_marking` with a single tile (no record of what changed where); the
    arguments and effects are those of :func:`form_batch_marking` without the last two.
    """
    form_batch_marking(elevation_m, ejecta_thickness_m, tags, crater_diameter_m, pixel_size_m, impacts,
                       forms, ejecta, options, scratch, stats, np.zeros((1, 1), dtype=np.uint8),
                       elevation_m.shape[0])


@jit
def form_batch_marking(elevation_m, ejecta_thickness_m, tags, crater_diameter_m, pixel_size_m, impacts,
                       forms, ejecta, options, scratch, stats, dirty_tiles, tile_px):
    """Form every impact of a batch, in order, on the surface and tag layers, and mark the
    tiles each impact may change (module docstring); all in place.

    Parameters
    ----------
    elevation_m, ejecta_thickness_m : (n, n) float64 ndarrays
        Surface [m]; modified in place.
    tags : tuple of 4 (n, n, L) ndarrays
        ``(tag_id, tag_is_rim, tag_baseline_m, tag_original_depth_m)`` (int32, uint8,
        float32, float32); modified in place.
    crater_diameter_m : (num_ids,) float64 ndarray
        Diameter by crater id [m]; the caller has already filled the batch's ids.
    pixel_size_m : float
        Pixel side [m].
    impacts : (m, IMPACT_SIZE) float64 ndarray
        One row per impact (``IMPACT_*`` columns). An impact of id 0 is formed but not
        tracked: no tags, no cookie cutting (it could only cut craters smaller than
        itself, and none of those is tracked either).
    forms : (m,) ``ctem._kernels.stamp.FORM_DTYPE`` ndarray
        Crater form records of ``ctem._kernels.stamp.form_crater``; the plane fields
        are overwritten with each impact's pre-impact mean plane.
    ejecta : tuple (params, table_index, profiles, ray_u)
        ``params`` (m,) ``EJECTA_DTYPE`` records (``ctem._kernels.ejecta``), ``table_index`` (m,)
        int64 rows of ``profiles`` (T, P) float64, ``ray_u`` (m, num_rays) float64: the rays'
        uniform draws, which ``ctem._kernels.ejecta.ray_reaches_m`` turns into reaches.
        A crater with ``params[i].max_radius_m <= 0`` gets no ejecta.
    options : LoopOptions
        The loop's switches and constants.
    scratch : tuple (window, kappa, work)
        float64 scratch of shapes (H, W), (H, W), (3, H, W), at least as large as every
        ejecta and collapse window of the batch.
    stats : (STAT_SIZE,) int64 ndarray
        Counters, incremented in place.
    dirty_tiles : (T, T) uint8 ndarray
        Tile flags, ``T = ceil(n / tile_px)`` (``ctem._kernels.tally.mark_window``): set to 1
        in place where an impact may change the surface or the tags; never cleared here.
    tile_px : int
        Tile side [px].

    Notes
    -----
    Preconditions (checked by :func:`ctem.run.simulate`): every form satisfies
    ``form_crater``'s ``2 * blend * R <= n * pixel_size_m``; ids index
    `crater_diameter_m`; scratch is large enough.
    """
    (elevation_m, ejecta_thickness_m, tags, crater_diameter_m, impacts, forms, ejecta, scratch, stats,
     dirty_tiles) = borrowed((elevation_m, ejecta_thickness_m, tags, crater_diameter_m, impacts, forms, ejecta,
                              scratch, stats, dirty_tiles))
    spec = np.zeros(WIN_SIZE, dtype=np.int64)
    reach = np.zeros(ejecta[3].shape[1])
    for i in range(impacts.shape[0]):
        form_impact(i, elevation_m, ejecta_thickness_m, tags, crater_diameter_m, pixel_size_m, impacts, forms,
                    ejecta, options, scratch, stats, dirty_tiles, tile_px, spec, reach)


@jit
def form_batch_layered(elevation_m, ejecta_thickness_m, tags, crater_diameter_m, pixel_size_m, impacts,
                       forms, ejecta, options, scratch, stats, dirty_tiles, tile_px, layered):
    """:func:`form_batch_marking` on a two-layer target: each impact is formed at the size of
    the layer its excavation reaches, chosen from the ejecta cover at the moment of impact.

    The rule of the original code (MintonGroup/CTEM ``crater_generate.f90``@8630aab;
    :mod:`ctem.run.layers`): an impact is scaled in the regolith unless its excavation
    depth ``burial_depth_m[i]`` (0.1 of its regolith transient radius) exceeds the ejecta
    cover ``ejecta_thickness_m`` at its centre pixel ``(floor(y/px + 0.5) mod n,
    floor(x/px + 0.5) mod n)``, in which case it is formed in the bedrock.

    Parameters
    ----------
    elevation_m ... tile_px
        As :func:`form_batch_marking`, with the regolith's values in ``impacts``' diameter
        column, ``forms`` and ``ejecta``.
    layered : tuple (diameter_m, forms, params, table_index, burial_depth_m, formable, layer_out, next_id)
        The bedrock's values, shaped as the regolith's: ``diameter_m`` (m,) float64 [m],
        ``forms`` (m,) FORM_DTYPE, ``params`` (m,) EJECTA_DTYPE, ``table_index`` (m,) int64 (rows
        of the same ``profiles``; the rays' draws ``ray_u`` serve both layers); then ``burial_depth_m``
        (m,) float64 [m]; ``formable`` (m,) uint8, bit ``LAYER_REGOLITH`` (1) set where the
        impact leaves a resolvable mark in the regolith, bit ``LAYER_BEDROCK`` (2) in the
        bedrock; ``layer_out`` (m,) int8, written: the layer chosen (``LAYER_REGOLITH`` 0 or
        ``LAYER_BEDROCK`` 1), plus ``LAYER_NOT_FORMED`` (2) where the impact leaves no
        resolvable mark in it and is not formed; ``next_id`` (1,) int64, the id the next
        tracked crater formed gets, incremented in place.

    Effects
    -------
    Where the bedrock is chosen, its row is copied over the regolith's in ``impacts``
    (diameter), ``forms``, ``params`` and ``table_index``, so that on
    return those arrays hold what was formed. On input ``impacts[i, IMPACT_ID] > 0`` marks an
    impact to be tracked: if it is formed, it gets the id ``next_id`` (written to that
    column) and ``crater_diameter_m[id]`` is set to the diameter formed before it is tagged;
    the id column of an impact not formed is set to 0. The caller makes room for
    ``crater_diameter_m`` and the tag layers' ids.
    """
    (elevation_m, ejecta_thickness_m, tags, crater_diameter_m, impacts, forms, ejecta, scratch, stats,
     dirty_tiles, layered) = borrowed((elevation_m, ejecta_thickness_m, tags, crater_diameter_m, impacts, forms,
                                       ejecta, scratch, stats, dirty_tiles, layered))
    next_id = layered[7]
    spec = np.zeros(WIN_SIZE, dtype=np.int64)
    reach = np.zeros(ejecta[3].shape[1])
    for i in range(impacts.shape[0]):
        tracked = impacts[i, IMPACT_ID] > 0.0
        if not choose_formed(i, ejecta_thickness_m, crater_diameter_m, pixel_size_m, impacts, forms, ejecta, layered,
                             next_id[0]):
            continue
        if tracked:
            next_id[0] += 1
        form_impact(i, elevation_m, ejecta_thickness_m, tags, crater_diameter_m, pixel_size_m, impacts, forms,
                    ejecta, options, scratch, stats, dirty_tiles, tile_px, spec, reach)


@jit
def choose_layer(i, ejecta_thickness_m, pixel_size_m, impacts, forms, ejecta, layered):
    """The layer impact `i` forms in (:func:`form_batch_layered`'s rule: the bedrock where its
    excavation depth exceeds the ejecta cover at its centre pixel); where it is the bedrock,
    the bedrock's rows are copied over the regolith's in `impacts`, `forms` and `ejecta`."""
    alt_diameter_m, alt_forms, alt_params, alt_index, burial_depth_m = layered[:5]
    ej_params, table_index = ejecta[:2]
    n = ejecta_thickness_m.shape[0]
    row = wrap(int(np.floor(impacts[i, IMPACT_Y_M] / pixel_size_m + 0.5)), n)
    col = wrap(int(np.floor(impacts[i, IMPACT_X_M] / pixel_size_m + 0.5)), n)
    layer = LAYER_BEDROCK if burial_depth_m[i] > ejecta_thickness_m[row, col] else LAYER_REGOLITH
    if layer == LAYER_BEDROCK:
        impacts[i, IMPACT_DIAMETER_M] = alt_diameter_m[i]
        forms[i] = alt_forms[i]
        ej_params[i] = alt_params[i]
        table_index[i] = alt_index[i]
    return layer


@jit
def choose_formed(i, ejecta_thickness_m, crater_diameter_m, pixel_size_m, impacts, forms, ejecta, layered, crater_id):
    """Choose the layer of impact `i` (:func:`choose_layer`) and write it to
    ``layer_out``; returns whether the impact is formed in it. One not formed gets id 0 and
    ``layer_out >= LAYER_NOT_FORMED``; one formed and to be tracked (id column > 0) gets the
    id `crater_id`, and its diameter is set in `crater_diameter_m`."""
    formable, layer_out = layered[5], layered[6]
    layer = choose_layer(i, ejecta_thickness_m, pixel_size_m, impacts, forms, ejecta, layered)
    if (formable[i] >> layer) & 1 == 0:
        layer_out[i] = layer + LAYER_NOT_FORMED
        impacts[i, IMPACT_ID] = 0.0
        return False
    layer_out[i] = layer
    if impacts[i, IMPACT_ID] > 0.0:
        impacts[i, IMPACT_ID] = crater_id
        crater_diameter_m[crater_id] = impacts[i, IMPACT_DIAMETER_M]
    return True


@jit
def form_impact(i, elevation_m, ejecta_thickness_m, tags, crater_diameter_m, pixel_size_m, impacts, forms,
                ejecta, options, scratch, stats, dirty_tiles, tile_px, spec, reach):
    """Form impact `i` of a batch (the stages of the module docstring) and mark its tiles;
    arguments as :func:`form_batch_marking`, `spec` a (WIN_SIZE,) int64 scratch, `reach` a
    (num_rays,) float64 scratch (the ray reaches, ``ray_reaches_m``), both written by the
    calling thread alone."""
    tag_id, tag_is_rim, tag_baseline_m, tag_original_depth_m = tags
    ej_params, table_index, profiles, ray_u = ejecta
    window, kappa, work = scratch
    n = elevation_m.shape[0]
    cookie = options.cookie_cut_ratio
    soften = options.soften_factor
    do_ejecta = options.ejecta
    do_collapse = options.collapse
    x_m = impacts[i, IMPACT_X_M]
    y_m = impacts[i, IMPACT_Y_M]
    diameter_m = impacts[i, IMPACT_DIAMETER_M]
    crater_id = int(impacts[i, IMPACT_ID])
    form = forms[i]
    # The union of the stage windows below, all centred on the impact.
    reach_m = max(form.reach_m, footprint_radius_m(diameter_m, pixel_size_m))
    if do_ejecta and ej_params[i].max_radius_m > 0.0:
        reach_m = max(reach_m, ej_params[i].max_radius_m)
    if do_collapse:
        reach_m = max(reach_m, diameter_m)
    window_spec(spec, n, pixel_size_m, x_m, y_m, reach_m, 1)
    mark_window(dirty_tiles, tile_px, spec[WIN_ROW0], spec[WIN_HEIGHT], spec[WIN_COL0], spec[WIN_WIDTH], n)
    z0_m, dzdx, dzdy = mean_plane(elevation_m, pixel_size_m, x_m, y_m, 0.5 * diameter_m)
    form.plane_z0_m = z0_m
    form.plane_dzdx = dzdx
    form.plane_dzdy = dzdy
    stats[STAT_UPDATES] += form_crater(elevation_m, ejecta_thickness_m, tag_id,
                                       tag_baseline_m, pixel_size_m, x_m, y_m, form)
    if do_ejecta and ej_params[i].max_radius_m > 0.0:
        window_spec(spec, n, pixel_size_m, x_m, y_m, ej_params[i].max_radius_m, 1)
        ray_reaches_m(ej_params[i], ray_u[i], reach)
        stats[STAT_EJECTA_PIXELS] += ejecta_window(window, spec, pixel_size_m, x_m, y_m,
                                                   ej_params[i], profiles[table_index[i]],
                                                   reach)
        if soften > 0.0:
            stats[STAT_DIFFUSION_SUBSTEPS] += diffuse_blanket(elevation_m, spec, window, soften, pixel_size_m,
                                                              kappa, work)
        add_window(elevation_m, ejecta_thickness_m, spec, window)
    if crater_id > 0:
        tagged, cut, dropped = tag_crater(tag_id, tag_is_rim, tag_baseline_m,
                                          tag_original_depth_m, elevation_m, pixel_size_m,
                                          x_m, y_m, diameter_m, crater_id, z0_m, dzdx, dzdy,
                                          crater_diameter_m, cookie)
        stats[STAT_TAGGED] += tagged
        stats[STAT_CUT] += cut
        stats[STAT_DROPPED] += dropped
    if do_collapse:
        window_spec(spec, n, pixel_size_m, x_m, y_m, diameter_m, 1)
        stats[STAT_COLLAPSE_ITER] += collapse_window(
            elevation_m, ejecta_thickness_m, spec, pixel_size_m, options.critical_tangent,
            options.collapse_tolerance_m, options.collapse_max_iter, work)
