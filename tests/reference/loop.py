"""Plain NumPy twin of ctem._kernels.loop: the same stages, one impact at a time.

Each impact goes through the NumPy twins of the stage kernels (tests/reference/stamp.py,
ejecta.py, diffusion.py, tags.py, collapse.py) in the documented order (plane, form, ejecta
with blanketing diffusion, tag, collapse), from a plain Python loop with its own windows
(:func:`window_spec`). No compiled code is called: only the layout constants (the columns
of the ``impacts`` array, the counters, the window fields) come from ``ctem._kernels``; the
form and ejecta records and the loop options are read by field name. The compiled batch must give the same
arrays to rounding.
"""

import numpy as np

from ctem._kernels.loop import (IMPACT_DIAMETER_M, IMPACT_ID, IMPACT_X_M, IMPACT_Y_M, LAYER_BEDROCK,
                                LAYER_NOT_FORMED, LAYER_REGOLITH, STAT_COLLAPSE_ITER, STAT_CUT,
                                STAT_DIFFUSION_SUBSTEPS, STAT_DROPPED, STAT_EJECTA_PIXELS,
                                STAT_TAGGED)
from ctem._kernels.stamp import WIN_COL0, WIN_HEIGHT, WIN_N, WIN_ROW0, WIN_SIZE, WIN_WIDTH
from tests.reference import collapse, diffusion, ejecta, stamp, tags


def window_spec(n, pixel_size_m, x_m, y_m, reach_m, margin_px):
    """The window of every pixel centre within ``reach_m`` of the centre along each axis.

    Along an axis with centre ``c`` [px], the pixels ``ceil(c - r) .. floor(c + r)`` plus
    `margin_px` on each side, starting at grid index ``(ceil(c - r) - margin_px) mod n``;
    ``n`` or more pixels make the whole (periodic) axis, of size ``n``.
    """
    spec = np.zeros(WIN_SIZE, dtype=np.int64)
    for start_entry, size_entry, centre_m in ((WIN_ROW0, WIN_HEIGHT, y_m), (WIN_COL0, WIN_WIDTH, x_m)):
        c, r = centre_m / pixel_size_m, reach_m / pixel_size_m
        first, last = int(np.ceil(c - r)), int(np.floor(c + r))
        spec[start_entry] = (first - margin_px) % n
        spec[size_entry] = min(last - first + 1 + 2 * margin_px, n)
    spec[WIN_N] = n
    return spec


def form_batch(elevation_m, ejecta_thickness_m, tag_layers, crater_diameter_m, pixel_size_m, impacts,
               forms, ejecta_arrays, options, scratch, stats):
    """Same arguments and effects as :func:`ctem._kernels.loop.form_batch` (scratch unused;
    ``STAT_UPDATES``, the form kernel's count of pixel updates, is not counted)."""
    for i in range(impacts.shape[0]):
        _form_impact(i, elevation_m, ejecta_thickness_m, tag_layers, crater_diameter_m, pixel_size_m, impacts,
                     forms, ejecta_arrays, options, stats)
    return np.asarray(stats)


def form_batch_layered(elevation_m, ejecta_thickness_m, tag_layers, crater_diameter_m, pixel_size_m, impacts,
                       forms, ejecta_arrays, options, scratch, stats, layered):
    """Same arguments and effects as :func:`ctem._kernels.loop.form_batch_layered` without the
    tile grid: the layer of each impact from the cover at its centre pixel at that moment."""
    alt_d, alt_forms, alt_params, alt_index, burial_m, formable, layer_out, next_id = layered
    params, index = ejecta_arrays[:2]
    n = elevation_m.shape[0]
    for i in range(impacts.shape[0]):
        row = int(np.floor(impacts[i, IMPACT_Y_M] / pixel_size_m + 0.5)) % n
        col = int(np.floor(impacts[i, IMPACT_X_M] / pixel_size_m + 0.5)) % n
        layer = LAYER_BEDROCK if burial_m[i] > ejecta_thickness_m[row, col] else LAYER_REGOLITH
        if layer == LAYER_BEDROCK:
            impacts[i, IMPACT_DIAMETER_M] = alt_d[i]
            forms[i] = alt_forms[i]
            params[i] = alt_params[i]
            index[i] = alt_index[i]
        if not (int(formable[i]) >> layer) & 1:
            layer_out[i] = layer + LAYER_NOT_FORMED
            impacts[i, IMPACT_ID] = 0
            continue
        layer_out[i] = layer
        if impacts[i, IMPACT_ID] > 0:
            impacts[i, IMPACT_ID] = next_id[0]
            next_id[0] += 1
            crater_diameter_m[int(impacts[i, IMPACT_ID])] = impacts[i, IMPACT_DIAMETER_M]
        _form_impact(i, elevation_m, ejecta_thickness_m, tag_layers, crater_diameter_m, pixel_size_m, impacts,
                     forms, ejecta_arrays, options, stats)
    return np.asarray(stats)


def _form_impact(i, elevation_m, ejecta_thickness_m, tag_layers, crater_diameter_m, pixel_size_m, impacts,
                 forms, ejecta_arrays, options, stats):
    """Impact `i`: plane, form, ejecta with blanketing diffusion, tag (id > 0 only), collapse."""
    tag_id, tag_is_rim, tag_baseline_m, tag_original_depth_m = tag_layers
    params, index, profiles, ray_u = ejecta_arrays
    n = elevation_m.shape[0]
    x_m, y_m, d_m = impacts[i, IMPACT_X_M], impacts[i, IMPACT_Y_M], impacts[i, IMPACT_DIAMETER_M]
    plane = stamp.mean_plane(elevation_m, pixel_size_m, x_m, y_m, 0.5 * d_m)
    forms[i]["plane_z0_m"], forms[i]["plane_dzdx"], forms[i]["plane_dzdy"] = plane
    stamp.form_crater(elevation_m, ejecta_thickness_m, tag_id, tag_baseline_m, pixel_size_m, x_m, y_m,
                      forms[i])
    if options.ejecta and params[i]["max_radius_m"] > 0:
        spec = window_spec(n, pixel_size_m, x_m, y_m, params[i]["max_radius_m"], 1)
        window = np.zeros((spec[WIN_HEIGHT], spec[WIN_WIDTH]))
        cont_m = params[i]["continuous_radius_m"]
        rays_m = cont_m + (params[i]["max_radius_m"] - cont_m) * ray_u[i]  # uniform in [l_c, l_max)
        stats[STAT_EJECTA_PIXELS] += ejecta.ejecta_window(window, spec, pixel_size_m, x_m, y_m, params[i],
                                                          profiles[index[i]], rays_m)
        if options.soften_factor > 0:
            kappa = options.soften_factor * window / pixel_size_m
            stats[STAT_DIFFUSION_SUBSTEPS] += diffusion.diffuse_window(elevation_m, spec, kappa, None)
        ejecta.add_window(elevation_m, ejecta_thickness_m, spec, window)
    if int(impacts[i, IMPACT_ID]) > 0:
        t, c, d = tags.tag_crater(tag_id, tag_is_rim, tag_baseline_m, tag_original_depth_m,
                                  elevation_m, pixel_size_m, x_m, y_m, d_m, int(impacts[i, IMPACT_ID]),
                                  *plane, crater_diameter_m, options.cookie_cut_ratio)
        stats[STAT_TAGGED] += t
        stats[STAT_CUT] += c
        stats[STAT_DROPPED] += d
    if options.collapse:
        spec = window_spec(n, pixel_size_m, x_m, y_m, d_m, 1)
        stats[STAT_COLLAPSE_ITER] += collapse.collapse_window(
            elevation_m, ejecta_thickness_m, spec, pixel_size_m, options.critical_tangent,
            options.collapse_tolerance_m, options.collapse_max_iter, None)
