"""Terrain-free basin statistics of the global and E-belt runs (MRF15 Secs. 3.2, 3.3).

Whether a run has more megabasins (final diameter above 1200 km) than allowed depends
only on the impactors drawn, not on the terrain. So the statistics are drawn here
directly: for each simulated run, the impactors that can make a megabasin, their speeds,
angles and thermal profiles, scaled with :func:`ctem.scaling.scale_impactors`. No grid.

Which impactors can. A megabasin needs ``D_i > 35 km`` (basin scaling, MRF15 Sec. 2.2):
below it the complex law's largest crater (vertical, at the fastest speed of the table)
is smaller than 1200 km, which :func:`candidate_impactor_min_m` checks and returns. Only
impactors above that size are drawn: their number per run is Poisson with mean
``N_pf A N(>D_cut) / N(>10 km)`` (:func:`ctem.production.expected_impactor_count`), the
run's Poisson total thinned to them, and their sizes follow the SFD above ``D_cut``
(the run's :meth:`ctem.production.TabulatedSFD.sample` with ``d_min_m = D_cut``). Their
times are uniform in N_pf on ``[0, level]``, so the N_pf of the k-th megabasin is the
k-th smallest time among the megabasins.

The result is the same distribution as the terrain runs' (same SFD, speeds, angles,
profiles and scaling), drawn from its own seeded streams: the fractions agree within
their binomial errors (``tests/ctem/test_study.py``; :func:`ctem.study.sequence.replay`
gives the exact megabasins of a terrain run's seed).
"""

from __future__ import annotations

import numpy as np

from ctem import production, scaling
from ctem.errors import UserError
from ctem.study.configs import study_kind
from ctem.study.stats import binomial_fraction

def _fastest_m_s(vel) -> float:
    """Speed of the fastest impactor of a velocity distribution [m/s]: its last bin's upper edge."""
    return float(vel.quantile_m_s(1.0))


def population(kind_name: str):
    """``(sfd, velocities)`` of a study kind: the Marchi et al. (2014) SFD and the lunar
    main-belt speeds (shifted to a 21 km/s median for ``ebelt``), as the terrain runs use."""
    kind = study_kind(kind_name)
    vel = production.VelocityDistribution.from_table()
    if kind.ebelt_speeds:
        vel = vel.with_median(production.EBELT_MEDIAN_VELOCITY_M_S)
    return production.main_belt_sfd(), vel


def candidate_impactor_min_m(target, vel, *, megabasin_m: float, impactor_density_kg_m3: float = 2500.0) -> float:
    """Smallest impactor that can make a crater above `megabasin_m` [m]: the basin threshold
    (35 km), after checking that the complex law stays below `megabasin_m` there at the
    fastest speed of `vel` and a vertical impact (module docstring)."""
    d_cut = scaling.BASIN_IMPACTOR_DIAMETER_M
    top = scaling.scale_impactors(d_cut, _fastest_m_s(vel), 90.0, target,
                                  impactor_density_kg_m3=impactor_density_kg_m3, thermal_profile="TP1")
    if float(top["final_diameter_m"]) >= megabasin_m:
        raise UserError(f"megabasin_m: complex craters below the basin threshold reach "
                        f"{float(top['final_diameter_m']):g} m >= {megabasin_m:g} m; the fast path "
                        "would miss them")
    return d_cut


def draw_runs(level_per_km2: float, num_runs: int, *, kind_name: str, area_m2: float, rng,
              megabasin_m: float, basin_variant: str = "paper", target=None,
              impactor_density_kg_m3: float = 2500.0) -> dict:
    """Draw the megabasin-capable impactors of `num_runs` runs at one level.

    Returns
    -------
    dict
        ``num_megabasins`` (int array, per run); ``first_npf``, ``second_npf``: the N_pf
        [km^-2] of each run's first and second megabasin (nan if none); ``num_candidates``;
        ``megabasin_impactor_m`` and ``megabasin_diameter_m`` of every megabasin (Fig. 17).
    """
    if not (np.isfinite(level_per_km2) and level_per_km2 > 0):
        raise UserError(f"level_per_km2: must be > 0 (got {level_per_km2!r})")
    if not (isinstance(num_runs, (int, np.integer)) and num_runs >= 1):
        raise UserError(f"num_runs: must be an integer >= 1 (got {num_runs!r})")
    target = target or scaling.get_target("lunar-hard-rock")
    sfd, vel = population(kind_name)
    d_cut = candidate_impactor_min_m(target, vel, megabasin_m=megabasin_m,
                                     impactor_density_kg_m3=impactor_density_kg_m3)
    mean = production.expected_impactor_count(level_per_km2, area_m2, sfd, d_min_m=d_cut)
    counts = rng.poisson(mean, size=int(num_runs))
    total = int(counts.sum())
    dc, di = _draw_candidates(total, sfd=sfd, vel=vel, d_cut=d_cut, target=target, rng=rng,
                              basin_variant=basin_variant, impactor_density_kg_m3=impactor_density_kg_m3)
    times = rng.random(total) * level_per_km2
    mega = dc > megabasin_m
    run_of = np.repeat(np.arange(int(num_runs)), counts)
    num_mega = np.bincount(run_of[mega], minlength=int(num_runs))
    first = np.full(int(num_runs), np.nan)
    second = np.full(int(num_runs), np.nan)
    order = np.lexsort((times[mega], run_of[mega]))
    r_sorted, t_sorted = run_of[mega][order], times[mega][order]
    start = np.searchsorted(r_sorted, np.arange(int(num_runs)))
    has1, has2 = num_mega >= 1, num_mega >= 2
    first[has1] = t_sorted[start[has1]]
    second[has2] = t_sorted[start[has2] + 1]
    return {"num_megabasins": num_mega, "first_npf": first, "second_npf": second, "num_candidates": counts,
            "megabasin_impactor_m": di[mega], "megabasin_diameter_m": dc[mega],
            "candidate_impactor_min_m": d_cut}


def _draw_candidates(n: int, *, sfd, vel, d_cut, target, rng, basin_variant, impactor_density_kg_m3):
    """Final diameters [m] and impactor diameters [m] of `n` megabasin-capable impactors."""
    di = sfd.sample(n, rng=rng, d_min_m=d_cut)
    v = vel.sample(n, rng=rng)
    ang = production.sample_impact_angles_deg(n, rng=rng)
    sc = scaling.scale_impactors(di, v, ang, target, impactor_density_kg_m3=impactor_density_kg_m3,
                                 basin_variant=basin_variant, rng=rng)
    return sc["final_diameter_m"], di


def megabasin_npf(num_runs: int, *, kind_name: str, area_m2: float, rng, megabasin_m: float,
                  basin_variant: str = "paper", block: int = 32, impactor_density_kg_m3: float = 2500.0,
                  target=None) -> dict:
    """N_pf [km^-2] of the first and second megabasin of `num_runs` unbounded runs.

    Candidates arrive as a Poisson process in N_pf with rate ``A N(>D_cut)/N(>10 km)``
    per km^-2 (exponential gaps); each run draws blocks of `block` candidates until it has
    two megabasins, so nothing is censored.
    """
    target = target or scaling.get_target("lunar-hard-rock")
    sfd, vel = population(kind_name)
    d_cut = candidate_impactor_min_m(target, vel, megabasin_m=megabasin_m,
                                     impactor_density_kg_m3=impactor_density_kg_m3)
    rate = production.expected_impactor_count(1.0, area_m2, sfd, d_min_m=d_cut)
    n = int(num_runs)
    found = [np.full(n, np.nan), np.full(n, np.nan)]
    clock = np.zeros(n)
    todo = np.arange(n)
    while todo.size:
        m = todo.size
        times = clock[todo, None] + np.cumsum(rng.exponential(1.0 / rate, size=(m, block)), axis=1)
        dc, _ = _draw_candidates(m * block, sfd=sfd, vel=vel, d_cut=d_cut, target=target, rng=rng,
                                 basin_variant=basin_variant, impactor_density_kg_m3=impactor_density_kg_m3)
        mega = dc.reshape(m, block) > megabasin_m
        for j in range(block):
            hit = mega[:, j]
            for slot in (0, 1):
                take = hit & np.isnan(found[slot][todo])
                found[slot][todo[take]] = times[take, j]
                hit = hit & ~take
        clock[todo] = times[:, -1]
        todo = todo[np.isnan(found[1][todo])]
    return {"first_npf": found[0], "second_npf": found[1], "candidate_impactor_min_m": d_cut,
            "candidates_per_npf_km2": rate}


def basin_statistics(levels_per_km2, num_runs: int, *, kind_name: str, area_m2: float, allowed: int,
                     megabasin_m: float, seed: int = 1, basin_variant: str = "paper") -> dict:
    """Fraction of runs with at most `allowed` megabasins at each level (`num_runs` runs per
    level), and the mean N_pf of the first and second megabasin (:func:`megabasin_npf`,
    `num_runs` unbounded runs).

    Each level has its own stream ``default_rng(SeedSequence([seed, 7, i]))``; the
    unbounded runs use ``[seed, 8]``.
    """
    levels = [float(x) for x in levels_per_km2]
    rows = []
    for i, level in enumerate(levels):
        rng = np.random.default_rng(np.random.SeedSequence([int(seed), 7, i]))
        d = draw_runs(level, num_runs, kind_name=kind_name, area_m2=area_m2, rng=rng,
                      megabasin_m=megabasin_m, basin_variant=basin_variant)
        ok = int(np.sum(d["num_megabasins"] <= allowed))
        rows.append({"level_per_km2": level, "runs": int(num_runs), "satisfied": ok,
                     **binomial_fraction(ok, int(num_runs)),
                     "mean_megabasins": float(d["num_megabasins"].mean())})
    rng = np.random.default_rng(np.random.SeedSequence([int(seed), 8]))
    t = megabasin_npf(num_runs, kind_name=kind_name, area_m2=area_m2, rng=rng, megabasin_m=megabasin_m,
                      basin_variant=basin_variant)
    out = {"levels": rows, "basin_variant": basin_variant, "runs": int(num_runs),
           "candidate_impactor_min_m": t["candidate_impactor_min_m"],
           "candidates_per_npf_km2": t["candidates_per_npf_km2"]}
    for key in ("first_npf", "second_npf"):
        v = t[key]
        out[f"mean_{key}_per_km2"] = float(v.mean())
        out[f"median_{key}_per_km2"] = float(np.median(v))
        out[f"sem_{key}_per_km2"] = float(v.std(ddof=1) / np.sqrt(v.size)) if v.size > 1 else float("nan")
    return out


__all__ = ["population", "candidate_impactor_min_m", "draw_runs", "megabasin_npf", "basin_statistics"]
