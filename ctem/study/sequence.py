"""The impact sequence of a study run: the crater cap, the stop, and its replay without terrain.

A run's impacts are drawn in chunks by :class:`ctem.run.Sampler`, each chunk from its own
seeded generator (:mod:`ctem.run.impacts`), so the sequence of a seed can be drawn again
exactly, without forming anything. This module uses that twice:

* :func:`replay` draws a run's whole sequence and finds its megabasins (final diameter
  above :data:`ctem.study.configs.MEGABASIN_DIAMETER_M`), the position of each, and the
  N_pf at which it forms; from them, the position where a global run stops (at the
  basin that breaks the constraint).
* :class:`StudySampler` is the run's sampler with two rules the engine's config cannot
  express: craters above a cap (the regional runs' 628 km) are not formed, and nothing is
  formed after the stop position. Both are applied by setting the final diameter of
  those impacts to 0, which :func:`ctem.run.impacts.resolvable` treats as an impact that
  leaves no mark: skipped (counted in ``num_skipped``, not in truth.csv). The draws of
  every other impact are untouched (the same generator calls).

The engine has neither rule as a config key (``[impactors] max_crater_diameter_m`` and a
stop position are missing), so :func:`study_sampler` installs the sampler into
:mod:`ctem.run.loop` for the duration of one run, under a lock.

N_pf at a position. The run's impacts are a Poisson process in N_pf on ``[0, level]``;
impact ``i`` (0-based) of ``N`` is the ``(i+1)``-th order statistic, whose expected
N_pf is ``level (i + 1) / (N + 1)``.
"""

from __future__ import annotations

import contextlib
import threading

import numpy as np

from ctem.run import Sampler
from ctem.run.impacts import num_random_impacts, resolve_target

_LOCK = threading.Lock()


class StudySampler(Sampler):
    """:class:`ctem.run.Sampler` that drops craters above `max_crater_m` and every impact at or
    after position `stop_at` (module docstring). Positions count the random impacts from 0."""

    def __init__(self, cfg, target, *, max_crater_m=None, stop_at=None):
        super().__init__(cfg, target)
        self.max_crater_m = None if max_crater_m is None else float(max_crater_m)
        self.stop_at = None if stop_at is None else int(stop_at)

    def chunk(self, j: int, n: int) -> dict:
        out = super().chunk(j, n)
        drop = np.zeros(n, dtype=bool)
        if self.max_crater_m is not None:
            drop |= out["diameter_m"] > self.max_crater_m
        if self.stop_at is not None:
            drop |= (int(j) * self.cfg.run.batch_size + np.arange(n)) >= self.stop_at
        if drop.any():
            out["diameter_m"] = np.where(drop, 0.0, out["diameter_m"])
        return out


@contextlib.contextmanager
def study_sampler(*, max_crater_m=None, stop_at=None):
    """Within the block, runs (:func:`ctem.run.run_config`) draw with a :class:`StudySampler`.

    Runs inside the block are serialised by a lock, so threads of one process cannot mix
    their samplers.
    """
    from ctem.run import loop

    def make(cfg, target):
        return StudySampler(cfg, target, max_crater_m=max_crater_m, stop_at=stop_at)

    with _LOCK:
        original = loop.Sampler
        loop.Sampler = make
        try:
            yield
        finally:
            loop.Sampler = original


def npf_at_position(position, num_impacts: int, level_per_km2: float):
    """Expected N_pf [km^-2] at which impact `position` (0-based) of `num_impacts` forms
    (module docstring)."""
    return level_per_km2 * (np.asarray(position, dtype=float) + 1.0) / (num_impacts + 1.0)


def replay(cfg, level_per_km2: float, *, megabasin_m: float, max_crater_m=None,
           keep_ranges_m=()) -> dict:
    """Draw the whole impact sequence of `cfg` as its run would, without terrain.

    Parameters
    ----------
    cfg : SimulationConfig
        A study run's config (its seed fixes the sequence).
    level_per_km2 : float
        The run's N_pf(D_i > 10 km) [km^-2] (for the N_pf of each megabasin).
    megabasin_m : float
        Final diameter above which a crater is a megabasin [m].
    max_crater_m : float, optional
        The run's crater cap [m]: capped impacts are not craters.
    keep_ranges_m : sequence of (low, high)
        Also return the impactor and crater diameters of the craters whose final
        diameter lies in ``[low, high)`` [m] (for Fig. 17).

    Returns
    -------
    dict
        ``num_impacts``; ``num_capped``; ``megabasins``: a list of dicts (``position``,
        ``npf_per_km2``, ``diameter_m``, ``impactor_diameter_m``, ``impact_velocity_m_s``,
        ``impact_angle_deg``) in formation order; ``kept``: one dict of arrays per range;
        ``num_impactors_gt_10km``.
    """
    from ctem.production import NPF_REFERENCE_DIAMETER_M

    n_total = num_random_impacts(cfg)
    sampler = Sampler(cfg, resolve_target(cfg))
    batch = cfg.run.batch_size
    basins, capped, big = [], 0, 0
    kept = [{"diameter_m": [], "impactor_diameter_m": []} for _ in keep_ranges_m]
    for j in range((n_total + batch - 1) // batch):
        ch = sampler.chunk(j, min(batch, n_total - j * batch))
        d = ch["diameter_m"]
        big += int(np.sum(ch["impactor_diameter_m"] > NPF_REFERENCE_DIAMETER_M))
        live = np.ones(d.size, dtype=bool)
        if max_crater_m is not None:
            live = d <= max_crater_m
            capped += int((~live).sum())
        for i in np.flatnonzero(live & (d > megabasin_m)):
            pos = j * batch + int(i)
            basins.append({"position": pos,
                           "npf_per_km2": float(npf_at_position(pos, n_total, level_per_km2)),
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


def stop_position(megabasins: list, allowed: int):
    """Position of the megabasin that breaks "at most `allowed`" (the run stops there, after
    forming it), or None when the constraint holds."""
    return megabasins[allowed]["position"] if len(megabasins) > allowed else None


__all__ = ["StudySampler", "study_sampler", "npf_at_position", "replay", "stop_position"]
