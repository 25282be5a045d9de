"""Pure-Python twin of ctem._kernels.loop: the same stages, one impact at a time.

Each impact goes through the stage kernels in the documented order (plane, form, ejecta
with blanketing diffusion, tag, collapse) from a plain Python loop that allocates its
own windows; the compiled batch loop must give bit-identical arrays.
"""

import numpy as np

from ctem._kernels import collapse, diffusion, ejecta, stamp, tags
from ctem._kernels import loop as L


def form_batch(elevation_m, ejecta_thickness_m, tag_layers, crater_diameter_m, pixel_size_m, impacts,
               forms, ejecta_arrays, options, scratch, stats):
    """Same arguments and effects as :func:`ctem._kernels.loop.form_batch` (scratch unused)."""
    tag_id, tag_is_rim, tag_baseline_m, tag_original_depth_m = tag_layers
    params, index, profiles, rays = ejecta_arrays
    n = elevation_m.shape[0]
    for i in range(impacts.shape[0]):
        x_m, y_m, d_m = impacts[i, L.IMPACT_X_M], impacts[i, L.IMPACT_Y_M], impacts[i, L.IMPACT_DIAMETER_M]
        plane = stamp.mean_plane(elevation_m, pixel_size_m, x_m, y_m, 0.5 * d_m)
        forms[i, stamp.FORM_PLANE:stamp.FORM_PLANE + 3] = plane
        stats[L.STAT_UPDATES] += stamp.form_crater(elevation_m, ejecta_thickness_m, tag_id,
                                                   tag_baseline_m, pixel_size_m, x_m, y_m, forms[i])
        if options[L.OPT_EJECTA] > 0 and params[i, ejecta.EJ_MAX_RADIUS_M] > 0:
            spec = np.zeros(stamp.WIN_SIZE, dtype=np.int64)
            stamp.window_spec(spec, n, pixel_size_m, x_m, y_m, params[i, ejecta.EJ_MAX_RADIUS_M], 1)
            h, w = int(spec[stamp.WIN_HEIGHT]), int(spec[stamp.WIN_WIDTH])
            window = np.zeros((h, w))
            stats[L.STAT_EJECTA_PIXELS] += ejecta.ejecta_window(window, spec, pixel_size_m, x_m, y_m, params[i],
                                                                profiles[index[i]], rays[i])
            if options[L.OPT_SOFTEN_FACTOR] > 0:
                kappa = options[L.OPT_SOFTEN_FACTOR] * window / pixel_size_m
                stats[L.STAT_DIFFUSION_SUBSTEPS] += diffusion.diffuse_window(elevation_m, spec, kappa,
                                                                             np.zeros((2, h, w)))
            ejecta.add_window(elevation_m, ejecta_thickness_m, spec, window)
        t, c, d = tags.tag_crater(tag_id, tag_is_rim, tag_baseline_m, tag_original_depth_m,
                                  elevation_m, pixel_size_m, x_m, y_m, d_m, int(impacts[i, L.IMPACT_ID]),
                                  *plane, crater_diameter_m, options[L.OPT_COOKIE_CUT_RATIO])
        stats[L.STAT_TAGGED] += t
        stats[L.STAT_CUT] += c
        stats[L.STAT_DROPPED] += d
        if options[L.OPT_COLLAPSE] > 0:
            spec = np.zeros(stamp.WIN_SIZE, dtype=np.int64)
            stamp.window_spec(spec, n, pixel_size_m, x_m, y_m, d_m, 1)
            h, w = int(spec[stamp.WIN_HEIGHT]), int(spec[stamp.WIN_WIDTH])
            stats[L.STAT_COLLAPSE_ITER] += collapse.collapse_window(
                elevation_m, ejecta_thickness_m, spec, pixel_size_m, options[L.OPT_CRITICAL_TANGENT],
                options[L.OPT_COLLAPSE_TOLERANCE_M], int(options[L.OPT_COLLAPSE_MAX_ITER]), np.zeros((3, h, w)))
    return np.asarray(stats)
