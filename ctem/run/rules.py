"""The run's stop rule (``[run] stop_crater_diameter_m``, ``stop_crater_count``) and the
run.json entries of its rules.

The paper ended a global run "if a crater this large was generated" (MRF15 Sec. 3.2): a
run with the rule ends right after the impact that forms the ``stop_crater_count``-th crater
larger than ``stop_crater_diameter_m``. The chunk is drawn whole either way, so the impacts
before the stop are those of the run without the rule; run.json records each such crater's
position, diameter and expected N_pf.
"""

from __future__ import annotations

import numpy as np

from ctem.config import SimulationConfig
from ctem.run.impacts import npf_at_index


class StopRule:
    """The craters larger than `diameter_m` seen so far (in the layer that makes them
    largest), and the position after which the run ends at the `count`-th."""

    def __init__(self, diameter_m: float, count: int):
        self.diameter_m = diameter_m
        self.count = int(count)
        #: (position, diameter_m) of the rule's craters drawn so far
        self.large: list = []

    def watch(self, diameter_m: np.ndarray, ok: np.ndarray, c0: int, first: int, end: int) -> int | None:
        """Note the craters larger than the stop diameter among the formable impacts (`ok`)
        at positions ``first:end`` of a chunk that starts at `c0` (`diameter_m`: the chunk's
        largest diameter of each impact [m]). Returns the run's new total (the position
        after the `count`-th crater) when it is reached here, else None."""
        if len(self.large) >= self.count:
            return None
        a, b = first - c0, end - c0
        for i in np.flatnonzero(ok[a:b] & (diameter_m[a:b] > self.diameter_m)) + a:
            self.large.append((c0 + int(i), float(diameter_m[i])))
            if len(self.large) == self.count:
                return c0 + int(i) + 1
        return None


def rules_summary(cfg: SimulationConfig, rule: StopRule | None, *, position: int, num_explicit: int,
                  num_random: int, num_too_large: int) -> dict:
    """run.json entries of the run's rules: ``num_over_max_crater`` (with
    ``impactors.max_crater_diameter_m``); ``stop_rule`` (with a `rule`): its craters formed
    before `position` (position in the sequence, 0-based with the ``[[craters]]`` first;
    diameter; for a random impact of an ``npf_per_m2`` population the expected N_pf at which
    it formed, :func:`ctem.run.impacts.npf_at_index`), whether the run stopped and where, and
    the impacts it would have had without the rule."""
    out, imp = {}, cfg.impactors
    if imp is not None and imp.max_crater_diameter_m is not None:
        out["num_over_max_crater"] = int(num_too_large)
    if rule is None:
        return out
    npf = imp.npf_per_m2 if imp is not None else None
    craters = []
    for pos, d in rule.large:
        if pos >= position:  # drawn, not formed yet (a run stopped by stop_after)
            continue
        row = {"position": pos, "diameter_m": d}
        if npf is not None and pos >= num_explicit:
            row["npf_per_m2"] = float(npf_at_index(pos - num_explicit, num_random, npf))
        craters.append(row)
    stopped = len(craters) >= rule.count
    out["stop_rule"] = {"crater_diameter_m": rule.diameter_m, "crater_count": rule.count, "craters": craters,
                        "stopped": stopped, "stopped_at_position": craters[-1]["position"] if stopped else None,
                        "stopped_npf_per_m2": craters[-1].get("npf_per_m2") if stopped else None,
                        "num_impacts_planned": num_explicit + num_random}
    return out


__all__ = ["StopRule", "rules_summary"]
