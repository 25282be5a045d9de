"""Aggregation of a study's rows into per-level results (``DIR/results.json``).

Per level, for every kind: the runs done and the mean number of impacts. Then

* ``regional`` and ``ebelt``: the countable craters in 90.5-128 km (mean, standard
  deviation, the fraction of runs with at least 198 and its binomial error), the fraction
  of produced craters above 90.5 km that are countable, the Nectaris densities N(20) and
  N(64) per 10^6 km^2 and the fractions of runs within Fassett et al.'s (2012) +- 1 sigma,
  and the box-plot statistics of R in every R-plot bin (Figs. 13, 15);
* ``global``: the fraction of runs with at most one megabasin (> 1200 km) and its error,
  the N_pf of each run's first and second megabasin, and the check that the terrain runs
  formed exactly the megabasins that the replayed draws say.

Wall times are kept apart under ``cost`` (they differ between identical runs).
"""

from __future__ import annotations

import numpy as np

from ctem.rplot import bin_edge_m
from ctem.study import configs, stats


def _r_values(rows, k: int, area_m2: float) -> list:
    """R of bin `k` in every run (0 where the bin is empty); the bin's mean diameter is the
    run's geometric mean, or the bin centre when empty (MRF15 Eqs. 19-21)."""
    lo, hi = float(bin_edge_m(k)), float(bin_edge_m(k + 1))
    out = []
    for r in rows:
        n, dmean = r["bins"].get(str(k), (0, (lo * hi) ** 0.5))
        out.append(dmean**3 * n / (area_m2 * (hi - lo)))
    return out


def level_results(kind_name: str, rows: list) -> dict:
    """The results of one level's rows (module docstring)."""
    kind = configs.study_kind(kind_name)
    area = kind.area_m2
    out = {"runs": len(rows), "seeds": [r["seed"] for r in rows],
           "mean_num_impacts": float(np.mean([r["num_impacts"] for r in rows]))}
    n90 = np.array([r["n_90_128"] for r in rows])
    sat = int(np.sum(n90 >= stats.REGIONAL_OBSERVED))
    out["n_90_128"] = {"values": n90.tolist(), "mean": float(n90.mean()),
                       "std": float(n90.std(ddof=1)) if n90.size > 1 else 0.0,
                       "satisfied": sat, **stats.binomial_fraction(sat, n90.size)}
    prod = np.array([r["produced_gt_90"] for r in rows], float)
    cnt = np.array([r["countable_gt_90"] for r in rows], float)
    frac = cnt[prod > 0] / prod[prod > 0]
    out["observable_gt_90"] = {"fraction": float(cnt.sum() / max(prod.sum(), 1.0)),
                               "mean_of_runs": float(frac.mean()) if frac.size else float("nan"),
                               "std_of_runs": float(frac.std(ddof=1)) if frac.size > 1 else 0.0}
    for name in stats.NECTARIS:
        v = np.array([r[name] for r in rows])
        ok = int(sum(stats.nectaris_satisfied(x, name) for x in v))
        out[name] = {"mean": float(v.mean()), "std": float(v.std(ddof=1)) if v.size > 1 else 0.0,
                     "satisfied": ok, **stats.binomial_fraction(ok, v.size)}
    ks = sorted({int(k) for r in rows for k in r["bins"]})
    out["rplot_boxes"] = [{"k": k, "bin_low_m": float(bin_edge_m(k)), "bin_high_m": float(bin_edge_m(k + 1)),
                           **stats.box_statistics(_r_values(rows, k, area))} for k in ks]
    allowed = configs.ALLOWED_MEGABASINS.get(kind.name)
    if kind.max_crater_m is None and allowed is not None:
        drawn = np.array([r["num_megabasins_drawn"] for r in rows])
        ok = int(np.sum(drawn <= allowed))
        first = [r["megabasins"][0]["npf_per_km2"] if r["megabasins"] else None for r in rows]
        second = [r["megabasins"][1]["npf_per_km2"] if len(r["megabasins"]) > 1 else None for r in rows]
        out["basin_constraint"] = {"allowed": allowed, "satisfied": ok, **stats.binomial_fraction(ok, drawn.size),
                                   "first_npf_per_km2": first, "second_npf_per_km2": second,
                                   "terrain_matches_draws": int(sum(r["num_megabasins_terrain"]
                                                                    == r["num_megabasins_formed"] for r in rows))}
    return out


def aggregate(kind_name: str, rows: list, *, levels: list, runs: int, grid_size: int) -> dict:
    """Results of a study (module docstring); `rows` in any order."""
    by_level = {}
    for r in sorted(rows, key=lambda r: (r["level_per_km2"], r["index"])):
        by_level.setdefault(r["level_per_km2"], []).append(r)
    out = {"kind": kind_name, "grid_size": int(grid_size), "runs_per_level": int(runs),
           "levels_per_km2": [float(x) for x in levels], "levels": {}, "cost": {}}
    for level in sorted(by_level):
        lr = by_level[level]
        out["levels"][f"{level:.3e}"] = {"level_per_km2": level, **level_results(kind_name, lr)}
        wall = np.array([r["wall_s"] for r in lr])
        out["cost"][f"{level:.3e}"] = {"mean_wall_s": float(wall.mean()), "total_wall_s": float(wall.sum())}
    return out


__all__ = ["level_results", "aggregate"]
