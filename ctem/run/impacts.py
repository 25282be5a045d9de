"""Impacts of a run: drawn and scaled in bulk, as the compiled loop takes them.

Owns: the number of random impacts, the chunked sampler (sizes, speeds, angles, scaling),
the explicit ``[[craters]]``, the resolvability rule, and the per-crater form and ejecta
vectors of :mod:`ctem._kernels.loop`. Owns no physics: scaling, crater form and ejecta are
:mod:`ctem.scaling`, :mod:`ctem.morphology` and :mod:`ctem.ejecta`.

Randomness. The seed is the only entropy. Impacts are drawn in *chunks* of
``run.batch_size`` impacts; chunk ``j`` uses its own generator
``default_rng(SeedSequence([seed, 1, j]))``, the explicit craters' rays
``default_rng(SeedSequence([seed, 2]))``, and the number of impacts comes from
``default_rng(SeedSequence([seed, 0]))``. Every chunk can therefore be redrawn
exactly, which makes checkpoint/resume bit-identical: a checkpoint stores the
state and the position in the impact sequence, and a resumed run redraws its chunk.

Sub-resolution craters (ctem-as-coded 1.3 step 4): an impact whose crater is smaller
than ``impactors.min_crater_px`` *and* whose ejecta reach (``ejecta.truncation_radii``
crater radii) is below ``impactors.min_ejecta_px`` leaves no resolvable mark
(:func:`resolvable`). Craters too large for the grid (rim-blending zone wider than the
side) are skipped too, as v1.1 ``maxcrat``.
"""

from __future__ import annotations

import threading

import numpy as np
import pandas as pd

from ctem import ejecta, morphology, portable, production, scaling
from ctem._kernels import ejecta as ek
from ctem._kernels import stamp
from ctem.config import SimulationConfig
from ctem.errors import UserError
from ctem.run import layers


def resolve_target(cfg: SimulationConfig):
    """The :class:`ctem.scaling.Target` of a config (:meth:`ctem.config.TargetConfig.resolve`)."""
    return cfg.target.resolve()


def num_random_impacts(cfg: SimulationConfig) -> int:
    """How many random impacts the run forms (drawn once from the setup stream)."""
    imp = cfg.impactors
    if imp is None:
        return 0
    if imp.num_impacts is not None:
        return int(imp.num_impacts)
    area = cfg.surface.side_m * cfg.surface.side_m
    if imp.density_per_m2 is not None:
        mean = imp.density_per_m2 * area
    elif imp.npf_per_m2 is not None:

        sampler = Sampler(cfg, resolve_target(cfg))
        d_min = sampler.min_diameter_m or float(sampler.sfd.diameters_m[0])
        mean = production.expected_impactor_count(imp.npf_per_m2 * 1e6, area, sampler.sfd, d_min_m=d_min)
    elif imp.population == "tabulated":
        table = _production_table(imp)
        d_min = smallest_impactor_m(cfg, resolve_target(cfg)) or float(table.diameters_m[0])
        mean = float(table.number_larger(d_min)) * imp.exposure * area
    else:
        raise UserError("impactors: give num_impacts or density_per_m2")
    rng = np.random.default_rng(np.random.SeedSequence([cfg.run.seed, 0]))
    return int(rng.poisson(mean))


def _production_table(imp):

    if imp.file is None:
        return production.lunar_production_sfd()
    arr = np.loadtxt(imp.file, ndmin=2)
    if arr.shape[1] < 2:
        raise UserError(f"impactors.file: {imp.file} needs two columns (diameter m, N(>D) per m^2)")
    return production.TabulatedSFD(diameters_m=arr[:, 0], cumulative_number=arr[:, 1])


def max_speed_m_s(cfg: SimulationConfig, velocities=None) -> float:
    """The highest impact speed of a config's population [m/s]: the fixed speed, or the top of
    the speed table's last non-empty bin (`velocities`, a :class:`ctem.production.VelocityDistribution`)."""
    if cfg.impactors.velocity == "fixed" or velocities is None:
        return float(cfg.impactors.velocity_m_s)
    return float(velocities.quantile_m_s(1.0))


def _velocities(imp):
    """The speed distribution of ``[impactors]`` (None for a fixed speed), shifted to the median
    ``velocity_median_m_s`` when given."""
    if imp.velocity == "lunar-mba":
        return production.VelocityDistribution.from_table(median_m_s=imp.velocity_median_m_s)
    if imp.velocity == "file":
        arr = np.loadtxt(imp.velocity_file, ndmin=2)
        return production.VelocityDistribution.from_table(
            pd.DataFrame({"velocity_m_s": arr[:, 0], "weight": arr[:, 1]}), median_m_s=imp.velocity_median_m_s)
    return None


def smallest_impactor_m(cfg: SimulationConfig, target, velocities=None):
    """The smallest impactor of the population [m]: ``min_diameter_m``, or with
    ``min_diameter_rule = "one-pixel-crater"`` the original code's cutoff
    (:func:`ctem.run.layers.one_pixel_impactor_diameter_m` at :func:`max_speed_m_s`, in the
    weaker of the target's layers); None where the config gives none (a table's first row)."""
    imp = cfg.impactors
    if not imp.min_from_rule:
        return imp.min_diameter_m
    regolith = layers.regolith_target(cfg.target, target.gravity_m_s2)
    speed = max_speed_m_s(cfg, _velocities(imp) if velocities is None else velocities)
    return layers.one_pixel_impactor_diameter_m(cfg.surface.pixel_size_m, speed,
                                                [target] + ([regolith] if regolith is not None else []),
                                                impactor_density_kg_m3=cfg.target.impactor_density_kg_m3)


class Sampler:
    """Draws and scales chunks of random impacts of one config (see the module docstring).

    With a regolith layer (``[target] regolith_*``) every impact is scaled in both layers:
    the chunk's diameters are the bedrock's (the ``[target]`` material) and
    ``chunk["regolith"]`` holds the regolith's; the run loop chooses between them
    (:mod:`ctem.run.layers`).
    """

    def __init__(self, cfg: SimulationConfig, target):

        self.cfg, self.target, self.imp = cfg, target, cfg.impactors
        imp = self.imp
        self.regolith = layers.regolith_target(cfg.target, target.gravity_m_s2)
        self.velocities = _velocities(imp)
        #: the smallest impactor [m] (:func:`smallest_impactor_m`)
        self.min_diameter_m = smallest_impactor_m(cfg, target, self.velocities)
        if imp.population == "power-law":
            self.sfd = production.PowerLawSFD(exponent=imp.slope, d_min_m=self.min_diameter_m,
                                              d_max_m=imp.max_diameter_m)
        elif imp.population == "tabulated":
            self.sfd = _production_table(imp)
        else:

            d = np.asarray(imp.class_diameters_m[::-1])
            rel = production.integer_powers(imp.class_ratio, d.size)
            self.sfd = production.GaultStepPopulation(name="config", k=imp.class_ratio, diameters_m=d,
                                           relative_numbers=rel)
        self._inverse = None

    def _sizes(self, n, rng):
        if self.imp.population == "tabulated":
            return self.sfd.sample(n, rng=rng, d_min_m=self.min_diameter_m,
                                   d_max_m=self.imp.max_diameter_m)
        return self.sfd.sample(n, rng=rng)

    def impactor_for_crater(self, diameter_m):
        """Impactor diameters [m] for final diameters, at the stated speed, vertical."""
        d = np.asarray(diameter_m, dtype=float)
        if self._inverse is None:

            if self.imp.population == "gault-steps":
                lo, hi = self.sfd.diameters_m[0], self.sfd.diameters_m[-1]
            else:
                lo, hi = self.imp.min_diameter_m, self.imp.max_diameter_m
            grid = np.unique(np.concatenate([portable.geomspace(lo, hi, 48), [lo, hi]]))
            di = scaling.impactor_diameter_for_crater_m(grid, self.imp.velocity_m_s, 90.0, self.target,
                                                        impactor_density_kg_m3=self.cfg.target.impactor_density_kg_m3)
            self._inverse = (portable.log(grid), portable.log(di))
        return portable.exp(np.interp(portable.log(d), *self._inverse))

    def chunk(self, j: int, n: int) -> dict:
        """Draw and scale chunk `j` of `n` impacts (module docstring)."""

        rng = np.random.default_rng(np.random.SeedSequence([self.cfg.run.seed, 1, int(j)]))
        side = self.cfg.surface.side_m
        imp = self.imp
        x = rng.random(n) * side
        y = rng.random(n) * side
        sizes = self._sizes(n, rng)
        if imp.crater_sizes:
            vel = np.full(n, imp.velocity_m_s)
            ang = np.full(n, 90.0)
            di = self.impactor_for_crater(sizes)
        else:
            di = sizes
            vel = np.full(n, imp.velocity_m_s) if self.velocities is None else self.velocities.sample(n, rng=rng)
            if imp.angle == "isotropic":
                ang = production.sample_impact_angles_deg(n, rng=rng)
            else:
                ang = np.full(n, 90.0 if imp.angle == "vertical" else imp.angle_deg)
        sc = scaling.scale_impactors(di, vel, ang, self.target,
                                     impactor_density_kg_m3=self.cfg.target.impactor_density_kg_m3, rng=rng,
                                     basin_variant=imp.basin_scaling)
        final = sizes if imp.crater_sizes else sc["final_diameter_m"]

        rays_u = rng.random((n, ejecta.NUM_RAYS))
        out = {"x_m": x, "y_m": y, "diameter_m": np.asarray(final, float),
               "transient_diameter_m": sc["transient_diameter_m"], "impactor_diameter_m": di,
               "impact_velocity_m_s": vel, "impact_angle_deg": ang,
               "gravity_transient_radius_m": sc["gravity_transient_radius_m"], "rays_u": rays_u}
        if self.regolith is not None:  # no draw: a basin keeps the thermal profile drawn above
            out["regolith"] = regolith_scaling(self.regolith, di, vel, ang, sc, self.cfg)
        return out


def basin_variant(cfg: SimulationConfig) -> str:
    """The basin scaling of a run's impacts (``[impactors] basin_variant``; ``"paper"`` without
    ``[impactors]``)."""
    return cfg.impactors.basin_scaling if cfg.impactors is not None else "paper"


def largest_diameter_m(chunk: dict) -> np.ndarray:
    """Final diameter [m] of each impact of `chunk` in the layer that makes it largest (the
    ``[target]`` material's on a one-layer target)."""
    d = chunk["diameter_m"]
    return d if "regolith" not in chunk else np.maximum(d, chunk["regolith"]["diameter_m"])


def over_max_crater(chunk: dict, cfg: SimulationConfig):
    """True for the impacts of a random chunk that ``[impactors] max_crater_diameter_m`` keeps
    from forming (final diameter above it in the layer that makes it largest); None without
    the key."""
    cap = cfg.impactors.max_crater_diameter_m if cfg.impactors is not None else None
    return None if cap is None else largest_diameter_m(chunk) > cap


def npf_at_index(index, num_impacts: int, npf):
    """Expected N_pf at which random impact `index` (0-based) of `num_impacts` forms, in the
    unit of `npf` (the run's whole N_pf): ``npf (index + 1) / (num_impacts + 1)``.

    The run's impacts are a Poisson process in N_pf on ``[0, npf]`` (MRF15 Sec. 3: the
    bombardment is measured by N_pf); impact `index` is the ``(index + 1)``-th order statistic
    of ``num_impacts`` uniform times, whose expectation this is.
    """
    return npf * (np.asarray(index, dtype=float) + 1.0) / (num_impacts + 1.0)


def regolith_scaling(regolith, impactor_diameter_m, velocity_m_s, angle_deg, bedrock_scaling: dict,
                     cfg: SimulationConfig) -> dict:
    """The regolith's ``diameter_m``, ``transient_diameter_m`` and ``gravity_transient_radius_m`` of
    impacts already scaled in the bedrock (`bedrock_scaling`, of :func:`ctem.scaling.scale_impactors`),
    with the same basin thermal profiles; draws nothing."""
    profile = np.where(bedrock_scaling["thermal_profile"] > 0, bedrock_scaling["thermal_profile"], 1)
    sc = scaling.scale_impactors(impactor_diameter_m, velocity_m_s, angle_deg, regolith,
                                 impactor_density_kg_m3=cfg.target.impactor_density_kg_m3, thermal_profile=profile,
                                 basin_variant=basin_variant(cfg))
    return {"diameter_m": np.asarray(sc["final_diameter_m"], float),
            "transient_diameter_m": sc["transient_diameter_m"],
            "gravity_transient_radius_m": sc["gravity_transient_radius_m"]}


def explicit_impacts(cfg: SimulationConfig, target) -> tuple[dict, str]:
    """The ``[[craters]]`` as an impact chunk, and how craters given by diameter were inverted."""

    cr = cfg.craters
    v_stated = cfg.impactors.velocity_m_s if cfg.impactors else 18300.0
    note = ""
    by_d = np.array([c.diameter_m is not None for c in cr], dtype=bool)
    vel = np.array([c.impact_velocity_m_s or v_stated for c in cr], dtype=float)
    ang = np.array([c.impact_angle_deg for c in cr], dtype=float)
    di = np.array([c.impactor_diameter_m or 0.0 for c in cr], dtype=float)
    if by_d.any():
        given_d = np.array([c.diameter_m for c in cr if c.diameter_m is not None], dtype=float)
        di[by_d] = scaling.impactor_diameter_for_crater_m(given_d, vel[by_d], ang[by_d], target,
                                                          impactor_density_kg_m3=cfg.target.impactor_density_kg_m3)
        note = (f"craters given by diameter_m: impactor from the inverse scaling at "
                f"{v_stated:g} m/s (impactors.velocity_m_s) unless impact_velocity_m_s is given")
    n = len(cr)
    out = {"x_m": np.array([c.x_m for c in cr], float) % cfg.surface.side_m if n else np.zeros(0),
           "y_m": np.array([c.y_m for c in cr], float) % cfg.surface.side_m if n else np.zeros(0)}
    if n:
        sc = scaling.scale_impactors(np.array(di), np.array(vel), np.array(ang), target,
                                     impactor_density_kg_m3=cfg.target.impactor_density_kg_m3,
                                     thermal_profile="TP1", basin_variant=basin_variant(cfg))
        given = np.array([c.diameter_m if c.diameter_m is not None else np.nan for c in cr])
        out["diameter_m"] = np.where(np.isfinite(given), given, sc["final_diameter_m"])
        out["transient_diameter_m"] = sc["transient_diameter_m"]
        out["gravity_transient_radius_m"] = sc["gravity_transient_radius_m"]
        regolith = layers.regolith_target(cfg.target, target.gravity_m_s2)
        if regolith is not None:  # a crater given by its diameter has that diameter in either layer
            reg = regolith_scaling(regolith, np.array(di), np.array(vel), np.array(ang), sc, cfg)
            reg["diameter_m"] = np.where(np.isfinite(given), given, reg["diameter_m"])
            out["regolith"] = reg
    else:
        out["diameter_m"] = out["transient_diameter_m"] = out["gravity_transient_radius_m"] = np.zeros(0)

    out["rays_u"] = np.random.default_rng(np.random.SeedSequence([cfg.run.seed, 2])).random((n, ejecta.NUM_RAYS))
    out["impactor_diameter_m"] = np.array(di, float)
    out["impact_velocity_m_s"] = np.array(vel, float)
    out["impact_angle_deg"] = np.array(ang, float)
    return out, note


def form_records(diameter_m, *, transition_diameter_m: float, pixel_size_m: float,
                 side_m: float, blend_exponent: float | None = None) -> np.ndarray:
    """Crater form records (:data:`ctem._kernels.stamp.FORM_DTYPE`) of
    :func:`ctem._kernels.stamp.form_crater` for many craters at once.

    Vectorised :func:`ctem.morphology.crater_dimensions` (default rim-height and floor
    models), with the plane fields zero (the loop fills them). Tested equal to it.
    """

    d = np.asarray(diameter_m, dtype=float)
    out = np.zeros(d.size, dtype=stamp.FORM_DTYPE)
    rim = np.asarray(morphology.rim_height_m(d, transition_diameter_m), dtype=float)
    radius = 0.5 * d
    floor = np.full(d.shape, -np.inf)  # no floor below the transition
    complex_ = d > transition_diameter_m
    if complex_.any():
        floor[complex_] = rim[complex_] - np.asarray(scaling.pike_floor_depth_m(d[complex_]), float)
    cutoff = morphology.RIM_CUTOFF_PX * pixel_size_m
    reach = radius * portable.power_at_least_one(rim / cutoff, 1.0 / morphology.RIM_DROP)
    blend = morphology.RIM_BLEND_FACTOR * radius
    reach = np.minimum(np.maximum(reach, blend), np.maximum(side_m, blend))
    out["radius_m"] = radius
    out["depth_m"] = morphology.DEPTH_TO_DIAMETER * d
    out["rim_height_m"] = rim
    out["floor_m"] = floor
    out["rim_drop"] = morphology.RIM_DROP
    out["blend_factor"] = morphology.RIM_BLEND_FACTOR
    out["blend_exponent"] = morphology.RIM_BLEND_EXPONENT if blend_exponent is None else blend_exponent
    out["reach_m"] = reach
    return out


def resolvable(diameter_m, cfg: SimulationConfig) -> np.ndarray:
    """True for impacts that leave a resolvable mark (module docstring, "Sub-resolution")."""

    px = cfg.surface.pixel_size_m
    d = np.asarray(diameter_m, dtype=float)

    if cfg.ejecta.enabled:
        radius = 0.5 * d
        trunc = cfg.ejecta.truncation_radii
        reach_px = (ejecta.MAX_REACH_FACTOR * np.maximum(ejecta.continuous_radius_m(radius), radius)
                    if trunc is None else trunc * radius) / px
    else:
        reach_px = np.zeros_like(d)
    marks = (d / px >= cfg.impactors.min_crater_px if cfg.impactors else d > 0) | \
        (reach_px >= (cfg.impactors.min_ejecta_px if cfg.impactors else 1.5))
    fits = morphology.RIM_BLEND_FACTOR * d <= cfg.surface.side_m
    return marks & fits


def cavity_volume_m3(forms: np.ndarray) -> np.ndarray:
    """Cavity volume below the pre-impact plane of each form record [m^3], analytically.

    For the parabolic bowl ``z = -(d - h) + d (r/R)^2`` clipped at the floor ``f``:
    with ``r0^2 = R^2 (d - h) / d`` (where z = 0) and ``rf^2 = R^2 (f + d - h) / d``
    (where the bowl meets the floor, 0 without floor),
    ``V = pi rf^2 (-f) + pi (d - h)(r0^2 - rf^2) - pi d (r0^4 - rf^4) / (2 R^2)``;
    equal to :meth:`ctem.morphology.CraterForm.cavity_volume_m3` (tested).
    """

    r = forms["radius_m"]
    d = forms["depth_m"]
    h = forms["rim_height_m"]
    f = forms["floor_m"]
    r0sq = r * r * (d - h) / d
    with np.errstate(invalid="ignore"):
        rfsq = np.where(np.isfinite(f), np.clip(r * r * (f + d - h) / d, 0.0, r0sq), 0.0)
        ff = np.where(np.isfinite(f), -f, 0.0)
    return (np.pi * rfsq * ff + np.pi * (d - h) * (r0sq - rfsq)
            - np.pi * d * (r0sq**2 - rfsq**2) / (2.0 * r * r))


class EjectaModel:
    """Per-crater ejecta parameters for the compiled loop, from :mod:`ctem.ejecta` tables.

    Gravity regime (``Ybar = 0``): one dimensionless table serves every crater. With
    strength, the table depends on ``s = C_vps^2 Ybar / (rho g R_g)`` and ``R_t / R_g``;
    craters use the table at ``log10 s`` rounded to 0.25 and ``R_t/R_g`` rounded to 0.05
    (tables are cached), i.e. the ejecta is tabulated over size as the architecture
    note suggests. Normalisation "excavated": the blanket between the rim and the
    truncation radius holds the cavity volume.
    """

    def __init__(self, cfg: SimulationConfig, target):
        self.cfg, self.target = cfg, target
        self.keys: dict = {}
        self.tables: list = []
        self._lock = threading.Lock()  # the run's drawing thread and its main thread both make tables

    def _table(self, key):
        """Index of the table of `key` ``(mu, s, R_t/R_g)``, made and appended if new. A table's
        index depends on the order the tables were first needed, its values on its key only."""
        with self._lock:
            if key not in self.keys:
                mu, s_term, ratio = key
                self.tables.append(ejecta.ejecta_table(mu, strength_term=s_term,
                                                       transient_to_gravity_ratio=ratio))
                self.keys[key] = len(self.tables) - 1
            return self.keys[key]

    def _table_index(self, mu: float, code: np.ndarray, log_s, ratio) -> np.ndarray:
        """Table index of each impact from its table `code` (-1: the gravity table; else from
        its rounded ``log10 s`` and ``R_t/R_g``, `log_s` and `ratio`); tables not made yet are
        made in the order of the impacts' first use."""
        codes, first, inverse = np.unique(code, return_index=True, return_inverse=True)
        order = np.argsort(first)
        strength = codes[order] != -1
        s_rounded = np.zeros(order.size)
        if strength.any():
            s_rounded[strength] = portable.exp10(log_s[first[order][strength]])
        table_of = np.empty(codes.size, dtype=np.int64)
        for k, u in enumerate(order):
            key = (float(s_rounded[k]), float(ratio[first[u]])) if strength[k] else (0.0, 1.0)
            table_of[u] = self._table((mu,) + key)
        return table_of[inverse]

    def profiles(self) -> np.ndarray:
        return np.ascontiguousarray(np.stack([t.profile for t in self.tables])) if self.tables \
            else np.zeros((1, 3))

    def arrays(self, chunk: dict, sel: np.ndarray, forms: np.ndarray, target=None):
        """``(params, table_index)`` of the selected impacts, in `target` (default: the model's);
        `chunk` holds the diameters in that target. The tables of every target share one
        :meth:`profiles` array. The rays' reaches are made by the compiled loop from the
        chunk's ``rays_u`` (:func:`ctem._kernels.ejecta.ray_reaches_m`)."""

        m = int(sel.sum())
        params = np.zeros(m, dtype=ek.EJECTA_DTYPE)
        index = np.zeros(m, dtype=np.int64)
        if not self.cfg.ejecta.enabled or m == 0:
            return params, index
        t = self.target if target is None else target
        radius = 0.5 * chunk["diameter_m"][sel]
        rt = 0.5 * chunk["transient_diameter_m"][sel]
        rg = chunk["gravity_transient_radius_m"][sel]
        if t.strength_pa > 0:
            yt = scaling.transition_strength_pa(chunk["impactor_diameter_m"][sel], chunk["impact_velocity_m_s"][sel],
                                                chunk["impact_angle_deg"][sel], t,
                                                impactor_density_kg_m3=self.cfg.target.impactor_density_kg_m3)
            cvps = scaling.c_vps(t, gravity_transient_radius_m=rg, transient_radius_m=rt, transition_strength_pa=yt)
            s_term = cvps**2 * t.strength_pa / (t.density_kg_m3 * t.gravity_m_s2 * rg)
            quarters = np.round(portable.log10(np.maximum(s_term, 1e-30)) * 4.0)  # log10 s in steps of 0.25
            log_s = quarters / 4.0
            ratio = np.clip(np.round(rt / rg * 20.0) / 20.0, 0.05, 1.0)
            # one integer per table: the quarter steps of log10 s and the 1/20 steps of R_t/R_g;
            # a negligible strength term (log10 s < -3) takes the gravity table
            code = np.where(log_s < -3, -1, quarters.astype(np.int64) * 64 + np.rint(ratio * 20.0).astype(np.int64))
        else:
            code, log_s, ratio = np.full(m, -1, dtype=np.int64), None, None
        index[:] = self._table_index(t.mu, code, log_s, ratio)
        cont = np.maximum(np.asarray(ejecta.continuous_radius_m(radius)), radius)
        trunc = self.cfg.ejecta.truncation_radii
        lmax = ejecta.MAX_REACH_FACTOR * cont if trunc is None else trunc * radius
        cont = np.minimum(cont, lmax)
        excavated = cavity_volume_m3(forms)
        frac = np.empty(m)
        by_table = np.argsort(index, kind="stable")
        for w in np.split(by_table, np.flatnonzero(np.diff(index[by_table])) + 1):
            frac[w] = self.tables[index[w[0]]].fraction_between(radius[w] / rt[w], lmax[w] / rt[w])
        ok = frac > 0
        launched = ejecta.launched_volume_m3(excavated, frac)
        params["transient_radius_m"] = rt
        params["thickness_scale_m"] = launched / rt**2
        params["inner_radius_m"] = radius
        params["continuous_radius_m"] = cont
        params["max_radius_m"] = np.where(ok, lmax, 0.0)
        return params, index



def drawn_diameters(cfg: SimulationConfig) -> np.ndarray:
    """Final diameters [m] of every impact a run would form (explicit and random, resolvable
    ones only), drawn exactly as :func:`simulate` draws them but without forming anything."""
    target = resolve_target(cfg)
    explicit, _ = explicit_impacts(cfg, target)
    n_rand = num_random_impacts(cfg)
    parts = [explicit["diameter_m"][resolvable(explicit["diameter_m"], cfg)]]
    if n_rand:
        sampler = Sampler(cfg, target)
        b = cfg.run.batch_size
        for j in range((n_rand + b - 1) // b):
            ch = sampler.chunk(j, min(b, n_rand - j * b))
            d = ch["diameter_m"]
            over = over_max_crater(ch, cfg)
            parts.append(d[resolvable(d, cfg) & (True if over is None else ~over)])
    return np.concatenate(parts)



__all__ = ["resolve_target", "num_random_impacts", "Sampler", "explicit_impacts", "form_records",
           "max_speed_m_s", "smallest_impactor_m", "regolith_scaling",
           "resolvable", "cavity_volume_m3", "EjectaModel", "drawn_diameters", "basin_variant",
           "largest_diameter_m", "over_max_crater", "npf_at_index"]
