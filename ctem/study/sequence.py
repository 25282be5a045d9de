"""The impact sequence of a study run, drawn again without terrain.

A run's impacts are drawn in chunks by :class:`ctem.run.Sampler`, each chunk from its own
seeded generator (:mod:`ctem.run.impacts`), so the sequence of a seed can be drawn again
exactly, without forming anything. :func:`replay` draws a run's whole sequence and finds
its megabasins (final diameter above :data:`ctem.study.configs.MEGABASIN_DIAMETER_M`), the
position of each and the N_pf at which it forms (:func:`ctem.run.impacts.npf_at_index`),
beyond the position where a global run stops: the basin statistics need every basin drawn.

The run's own rules are engine keys in its config (:mod:`ctem.study.configs`): the crater
cap ``[impactors] max_crater_diameter_m`` (applied here too: capped impacts are not
craters) and the stop ``[run] stop_crater_diameter_m`` / ``stop_crater_count``, whose
craters and stop position the run records in its run.json (``stop_rule``).
"""

from __future__ import annotations

import numpy as np

from ctem.production import NPF_REFERENCE_DIAMETER_M
from ctem.run import Sampler
from ctem.run.impacts import npf_at_index, num_random_impacts, over_max_crater, resolve_target


def replay(cfg, level_per_km2: float, *, megabasin_m: float, keep_ranges_m=()) -> dict:
    """Draw the whole impact sequence of `cfg` as its run would, without terrain.

    Parameters
    ----------
    cfg : SimulationConfig
        A study run's config (its seed fixes the sequence).
    level_per_km2 : float
        The run's N_pf(D_i > 10 km) [km^-2] (for the N_pf of each megabasin).
    megabasin_m : float
        Final diameter above which a crater is a megabasin [m].
    keep_ranges_m : sequence of (low, high)
        Also return the impactor and crater diameters of the craters whose final
        diameter lies in ``[low, high)`` [m] (for Fig. 17).

    Returns
    -------
    dict
        ``num_impacts``; ``num_capped`` (impacts above the cap); ``megabasins``: a list of
        dicts (``position``, ``npf_per_km2``, ``diameter_m``, ``impactor_diameter_m``,
        ``impact_velocity_m_s``, ``impact_angle_deg``) in formation order; ``kept``: one dict
        of arrays per range; ``num_impactors_gt_10km``.
    """
    n_total = num_random_impacts(cfg)
    sampler = Sampler(cfg, resolve_target(cfg))
    batch = cfg.run.batch_size
    basins, capped, big = [], 0, 0
    kept = [{"diameter_m": [], "impactor_diameter_m": []} for _ in keep_ranges_m]
    for j in range((n_total + batch - 1) // batch):
        ch = sampler.chunk(j, min(batch, n_total - j * batch))
        d = ch["diameter_m"]
        big += int(np.sum(ch["impactor_diameter_m"] > NPF_REFERENCE_DIAMETER_M))
        over = over_max_crater(ch, cfg)  # the run's [impactors] max_crater_diameter_m
        live = np.ones(d.size, dtype=bool) if over is None else ~over
        capped += int((~live).sum())
        for i in np.flatnonzero(live & (d > megabasin_m)):
            pos = j * batch + int(i)
            basins.append({"position": pos,
                           "npf_per_km2": float(npf_at_index(pos, n_total, level_per_km2)),
                           "diameter_m": float(d[i]), "impactor_diameter_m": float(ch["impactor_diameter_m"][i]),
                           "impact_velocity_m_s": float(ch["impact_velocity_m_s"][i]),
                           "impact_angle_deg": float(ch["impact_angle_deg"][i])})
        for (lo, hi), store in zip(keep_ranges_m, kept):
            w = live & (d >= lo) & (d < hi)
            store["diameter_m"].extend(d[w].tolist())
            store["impactor_diameter_m"].extend(ch["impactor_diameter_m"][w].tolist())
    return {"num_impacts": n_total, "num_capped": capped, "megabasins": basins,
            "num_impactors_gt_10km": big,
            "kept": [{k: np.asarray(v) for k, v in s.items()} for s in kept]}


__all__ = ["replay"]
