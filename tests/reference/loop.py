"""Pure-Python twin of ctem._kernels.loop: the same stages, one impact at a time.

It calls the stage kernels through their public Python wrappers' kernels one impact
per Python iteration, which is obviously the intended order; the compiled batch loop
must give bit-identical arrays.
"""

import numpy as np

from ctem._kernels import stamp, tags
from ctem._kernels.loop import (IMPACT_DIAMETER_M, IMPACT_ID, IMPACT_X_M, IMPACT_Y_M,
                                STAT_CUT, STAT_DROPPED, STAT_TAGGED, STAT_UPDATES)


def form_batch(elevation_m, ejecta_thickness_m, tag_id, tag_is_rim, tag_baseline_m,
               tag_original_depth_m, crater_diameter_m, pixel_size_m, impacts, forms,
               cookie_cut_ratio, stats):
    """Same arguments and effects as :func:`ctem._kernels.loop.form_batch`."""
    for i in range(impacts.shape[0]):
        x_m, y_m, d_m = impacts[i, IMPACT_X_M], impacts[i, IMPACT_Y_M], impacts[i, IMPACT_DIAMETER_M]
        plane = stamp.mean_plane(elevation_m, pixel_size_m, x_m, y_m, 0.5 * d_m)
        forms[i, stamp.FORM_PLANE:stamp.FORM_PLANE + 3] = plane
        stats[STAT_UPDATES] += stamp.form_crater(elevation_m, ejecta_thickness_m, tag_id,
                                                 tag_baseline_m, pixel_size_m, x_m, y_m, forms[i])
        t, c, d = tags.tag_crater(tag_id, tag_is_rim, tag_baseline_m, tag_original_depth_m,
                                  elevation_m, pixel_size_m, x_m, y_m, d_m, int(impacts[i, IMPACT_ID]),
                                  *plane, crater_diameter_m, cookie_cut_ratio)
        stats[STAT_TAGGED] += t
        stats[STAT_CUT] += c
        stats[STAT_DROPPED] += d
    return np.asarray(stats)
