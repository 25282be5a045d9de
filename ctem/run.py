"""The impact loop of one run, its outputs and its checkpoints.

Owns: turning a :class:`ctem.config.SimulationConfig` into impacts (drawn and scaled in
bulk), forming them in order with the compiled batch loop (:mod:`ctem._kernels.loop`),
tallying at the cadence, snapshots, checkpoints, and the run directory of
``../shared/interfaces.md``. Owns no physics: scaling, crater form, tagging and tallies
are the other modules'.

Randomness. The seed is the only entropy. Impacts are drawn in *chunks* of
``run.batch_size`` impacts; chunk ``j`` uses its own generator
``default_rng(SeedSequence([seed, 1, j]))`` and the number of impacts comes from
``default_rng(SeedSequence([seed, 0]))``. Every chunk can therefore be redrawn
exactly, which makes checkpoint/resume trivially bit-identical: a checkpoint stores the
state and the position in the impact sequence, and a resumed run redraws its chunk.

Order of one run: the explicit ``[[craters]]`` first, in order, then the random impacts.
Boundaries (tally, snapshot, checkpoint) are positions in that sequence; the compiled
loop runs between two boundaries.

Sub-resolution craters (ctem-as-coded 1.3 step 4): an impact whose crater is smaller
than ``impactors.min_crater_px`` *and* whose ejecta reach (``ejecta.truncation_radii``
crater radii) is below ``impactors.min_ejecta_px`` leaves no resolvable mark. With
``subresolution = "skip"`` (default, as v1.1) it is dropped: not formed, not tracked,
not in truth.csv, but counted. With ``"diffuse"`` its degradation is aggregated as in
the 2024 code's ``crater_subpixel_diffusion``: each one adds
``kappa = subresolution_factor * (D/2)^subresolution_slope`` [m^2], and at each tally the
whole grid is diffused (exactly, spectrally on the periodic grid) with ``K t = sum kappa /
n^2`` [m^2] plus ``degradation.background_diffusivity_m2``. Craters too large for the
grid (rim-blending zone wider than the side) are skipped too, as v1.1 ``maxcrat``.

Cadence. Tallies run every ``tally.cadence`` impacts, adapted after each tally as v1.1
(:func:`ctem.tally.next_tally_after`) when ``tally.adaptive``; in ``mode = "measure"``
intermediate tallies change nothing and are not run.
"""

from __future__ import annotations

import dataclasses
import json
import logging
import math
import time
from pathlib import Path

import numpy as np

from ctem import __version__
from ctem.config import SimulationConfig, to_toml
from ctem.errors import UserError

log = logging.getLogger(__name__)

#: Name of the checkpoint file inside a run directory.
CHECKPOINT_NAME = "checkpoint.npz"
#: Formed columns of the crater table kept during a run (truth.csv's formed part).
_FORMED = ("x_m", "y_m", "diameter_m", "transient_diameter_m", "impactor_diameter_m",
           "impact_velocity_m_s", "impact_angle_deg")


# --------------------------------------------------------------------- impacts
def resolve_target(cfg: SimulationConfig):
    """The :class:`ctem.scaling.Target` of a config (preset, then explicit overrides)."""
    from ctem import scaling

    t = cfg.target
    values = {}
    if t.preset is not None:
        base = scaling.get_target(t.preset)
        values = {k: getattr(base, k) for k in ("gravity_m_s2", "density_kg_m3", "k1", "mu", "strength_pa")}
    for k in ("gravity_m_s2", "density_kg_m3", "k1", "mu", "strength_pa"):
        if getattr(t, k) is not None:
            values[k] = getattr(t, k)
    name = t.preset if t.preset and all(getattr(t, k) is None for k in values) else "custom"
    return scaling.Target(name=name, **values)


def num_random_impacts(cfg: SimulationConfig) -> int:
    """How many random impacts the run forms (drawn once from the setup stream)."""
    imp = cfg.impactors
    if imp is None:
        return 0
    if imp.num_impacts is not None:
        return int(imp.num_impacts)
    area = cfg.surface.side_m**2
    if imp.density_per_m2 is not None:
        mean = imp.density_per_m2 * area
    elif imp.npf_per_m2 is not None:
        from ctem import production

        sampler = _Sampler(cfg, resolve_target(cfg))
        d_min = imp.min_diameter_m or float(sampler.sfd.diameters_m[0])
        mean = production.expected_impactor_count(imp.npf_per_m2 * 1e6, area, sampler.sfd, d_min_m=d_min)
    elif imp.population == "tabulated":
        table = _production_table(imp)
        d_min = imp.min_diameter_m or float(table.diameters_m[0])
        mean = float(table.number_larger(d_min)) * imp.exposure * area
    else:
        raise UserError("impactors: give num_impacts or density_per_m2")
    rng = np.random.default_rng(np.random.SeedSequence([cfg.run.seed, 0]))
    return int(rng.poisson(mean))


def _production_table(imp):
    from ctem import production

    if imp.file is None:
        return production.lunar_production_sfd()
    arr = np.loadtxt(imp.file, ndmin=2)
    if arr.shape[1] < 2:
        raise UserError(f"impactors.file: {imp.file} needs two columns (diameter m, N(>D) per m^2)")
    return production.TabulatedSFD(diameters_m=arr[:, 0], cumulative_number=arr[:, 1])


class _Sampler:
    """Draws and scales chunks of random impacts of one config (see the module docstring)."""

    def __init__(self, cfg: SimulationConfig, target):
        from ctem import production

        self.cfg, self.target, self.imp = cfg, target, cfg.impactors
        imp = self.imp
        if imp.population == "power-law":
            self.sfd = production.PowerLawSFD(exponent=imp.slope, d_min_m=imp.min_diameter_m,
                                              d_max_m=imp.max_diameter_m)
        elif imp.population == "tabulated":
            self.sfd = _production_table(imp)
        else:
            from ctem.production import GaultStepPopulation

            d = np.asarray(imp.class_diameters_m[::-1])
            rel = float(imp.class_ratio) ** np.arange(d.size - 1, -1, -1, dtype=float)
            self.sfd = GaultStepPopulation(name="config", k=imp.class_ratio, diameters_m=d,
                                           relative_numbers=rel)
        self.velocities = None
        if imp.velocity == "lunar-mba":
            self.velocities = production.VelocityDistribution.from_table()
        elif imp.velocity == "file":
            import pandas as pd

            arr = np.loadtxt(imp.velocity_file, ndmin=2)
            self.velocities = production.VelocityDistribution.from_table(
                pd.DataFrame({"velocity_m_s": arr[:, 0], "weight": arr[:, 1]}))
        self._inverse = None

    def _sizes(self, n, rng):
        if self.imp.population == "tabulated":
            return self.sfd.sample(n, rng=rng, d_min_m=self.imp.min_diameter_m,
                                   d_max_m=self.imp.max_diameter_m)
        return self.sfd.sample(n, rng=rng)

    def impactor_for_crater(self, diameter_m):
        """Impactor diameters [m] for final diameters, at the stated speed, vertical."""
        d = np.asarray(diameter_m, dtype=float)
        if self._inverse is None:
            from ctem import scaling

            if self.imp.population == "gault-steps":
                lo, hi = self.sfd.diameters_m[0], self.sfd.diameters_m[-1]
            else:
                lo, hi = self.imp.min_diameter_m, self.imp.max_diameter_m
            grid = np.unique(np.concatenate([np.geomspace(lo, hi, 48), [lo, hi]]))
            di = scaling.impactor_diameter_for_crater_m(grid, self.imp.velocity_m_s, 90.0, self.target,
                                                        impactor_density_kg_m3=self.cfg.target.impactor_density_kg_m3)
            self._inverse = (np.log(grid), np.log(di))
        return np.exp(np.interp(np.log(d), *self._inverse))

    def chunk(self, j: int, n: int) -> dict:
        """Draw and scale chunk `j` of `n` impacts (module docstring)."""
        from ctem import production, scaling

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
                                     impactor_density_kg_m3=self.cfg.target.impactor_density_kg_m3, rng=rng)
        final = sizes if imp.crater_sizes else sc["final_diameter_m"]
        from ctem.ejecta import NUM_RAYS

        rays_u = rng.random((n, NUM_RAYS))
        return {"x_m": x, "y_m": y, "diameter_m": np.asarray(final, float),
                "transient_diameter_m": sc["transient_diameter_m"], "impactor_diameter_m": di,
                "impact_velocity_m_s": vel, "impact_angle_deg": ang,
                "gravity_transient_radius_m": sc["gravity_transient_radius_m"], "rays_u": rays_u}


def explicit_impacts(cfg: SimulationConfig, target) -> tuple[dict, str]:
    """The ``[[craters]]`` as an impact chunk, and how craters given by diameter were inverted."""
    from ctem import scaling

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
                                     thermal_profile="TP1")
        given = np.array([c.diameter_m if c.diameter_m is not None else np.nan for c in cr])
        out["diameter_m"] = np.where(np.isfinite(given), given, sc["final_diameter_m"])
        out["transient_diameter_m"] = sc["transient_diameter_m"]
        out["gravity_transient_radius_m"] = sc["gravity_transient_radius_m"]
    else:
        out["diameter_m"] = out["transient_diameter_m"] = out["gravity_transient_radius_m"] = np.zeros(0)
    from ctem.ejecta import NUM_RAYS

    out["rays_u"] = np.random.default_rng(np.random.SeedSequence([cfg.run.seed, 2])).random((n, NUM_RAYS))
    out["impactor_diameter_m"] = np.array(di, float)
    out["impact_velocity_m_s"] = np.array(vel, float)
    out["impact_angle_deg"] = np.array(ang, float)
    return out, note


def form_vectors(diameter_m, *, transition_diameter_m: float, pixel_size_m: float,
                 side_m: float, blend_exponent: float | None = None) -> np.ndarray:
    """Crater form vectors of :func:`ctem._kernels.stamp.form_crater` for many craters at once.

    Vectorised :func:`ctem.morphology.crater_dimensions` (default rim-height and floor
    models), with the plane entries zero (the loop fills them). Tested equal to it.
    """
    from ctem import morphology, scaling
    from ctem._kernels import stamp

    d = np.asarray(diameter_m, dtype=float)
    out = np.zeros((d.size, stamp.FORM_SIZE))
    rim = np.asarray(morphology.rim_height_m(d, transition_diameter_m), dtype=float)
    radius = 0.5 * d
    floor = np.where(d > transition_diameter_m, rim - np.asarray(scaling.pike_floor_depth_m(d), float), -np.inf)
    cutoff = morphology.RIM_CUTOFF_PX * pixel_size_m
    reach = radius * np.maximum(rim / cutoff, 1.0) ** (1.0 / morphology.RIM_DROP)
    blend = morphology.RIM_BLEND_FACTOR * radius
    reach = np.minimum(np.maximum(reach, blend), np.maximum(side_m, blend))
    out[:, stamp.FORM_RADIUS_M] = radius
    out[:, stamp.FORM_DEPTH_M] = morphology.DEPTH_TO_DIAMETER * d
    out[:, stamp.FORM_RIM_HEIGHT_M] = rim
    out[:, stamp.FORM_FLOOR_M] = floor
    out[:, stamp.FORM_RIM_DROP] = morphology.RIM_DROP
    out[:, stamp.FORM_BLEND_FACTOR] = morphology.RIM_BLEND_FACTOR
    out[:, stamp.FORM_BLEND_EXPONENT] = morphology.RIM_BLEND_EXPONENT if blend_exponent is None else blend_exponent
    out[:, stamp.FORM_REACH_M] = reach
    return out


def resolvable(diameter_m, cfg: SimulationConfig) -> np.ndarray:
    """True for impacts that leave a resolvable mark (module docstring, "Sub-resolution")."""
    from ctem import morphology

    px = cfg.surface.pixel_size_m
    d = np.asarray(diameter_m, dtype=float)
    from ctem import ejecta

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
    """Cavity volume below the pre-impact plane of each form vector [m^3], analytically.

    For the parabolic bowl ``z = -(d - h) + d (r/R)^2`` clipped at the floor ``f``:
    with ``r0^2 = R^2 (d - h) / d`` (where z = 0) and ``rf^2 = R^2 (f + d - h) / d``
    (where the bowl meets the floor, 0 without floor),
    ``V = pi rf^2 (-f) + pi (d - h)(r0^2 - rf^2) - pi d (r0^4 - rf^4) / (2 R^2)``;
    equal to :meth:`ctem.morphology.CraterForm.cavity_volume_m3` (tested).
    """
    from ctem._kernels import stamp

    r = forms[:, stamp.FORM_RADIUS_M]
    d = forms[:, stamp.FORM_DEPTH_M]
    h = forms[:, stamp.FORM_RIM_HEIGHT_M]
    f = forms[:, stamp.FORM_FLOOR_M]
    r0sq = r * r * (d - h) / d
    with np.errstate(invalid="ignore"):
        rfsq = np.where(np.isfinite(f), np.clip(r * r * (f + d - h) / d, 0.0, r0sq), 0.0)
        ff = np.where(np.isfinite(f), -f, 0.0)
    return (np.pi * rfsq * ff + np.pi * (d - h) * (r0sq - rfsq)
            - np.pi * d * (r0sq**2 - rfsq**2) / (2.0 * r * r))


class _EjectaModel:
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

    def _table(self, key):
        from ctem import ejecta

        if key not in self.keys:
            s_term, ratio = key
            self.keys[key] = len(self.tables)
            self.tables.append(ejecta.ejecta_table(self.target.mu, strength_term=s_term,
                                                   transient_to_gravity_ratio=ratio))
        return self.keys[key]

    def profiles(self) -> np.ndarray:
        return np.ascontiguousarray(np.stack([t.profile for t in self.tables])) if self.tables \
            else np.zeros((1, 3))

    def arrays(self, chunk: dict, sel: np.ndarray, forms: np.ndarray):
        """``(params, table_index, ray_reach_m)`` of the selected impacts."""
        from ctem import ejecta, scaling
        from ctem._kernels import ejecta as ek

        m = int(sel.sum())
        params = np.zeros((m, ek.EJ_SIZE))
        index = np.zeros(m, dtype=np.int64)
        rays = np.zeros((m, chunk["rays_u"].shape[1]))
        if not self.cfg.ejecta.enabled or m == 0:
            return params, index, rays
        t = self.target
        radius = 0.5 * chunk["diameter_m"][sel]
        rt = 0.5 * chunk["transient_diameter_m"][sel]
        rg = chunk["gravity_transient_radius_m"][sel]
        if t.strength_pa > 0:
            yt = scaling.transition_strength_pa(chunk["impactor_diameter_m"][sel], chunk["impact_velocity_m_s"][sel],
                                                chunk["impact_angle_deg"][sel], t,
                                                impactor_density_kg_m3=self.cfg.target.impactor_density_kg_m3)
            cvps = scaling.c_vps(t, gravity_transient_radius_m=rg, transient_radius_m=rt, transition_strength_pa=yt)
            s_term = cvps**2 * t.strength_pa / (t.density_kg_m3 * t.gravity_m_s2 * rg)
            log_s = np.round(np.log10(np.maximum(s_term, 1e-30)) * 4.0) / 4.0
            ratio = np.clip(np.round(rt / rg * 20.0) / 20.0, 0.05, 1.0)
            keys = [(0.0, 1.0) if ls < -3 else (float(10.0**ls), float(r)) for ls, r in zip(log_s, ratio)]
        else:
            keys = [(0.0, 1.0)] * m
        uniq = {k: self._table(k) for k in dict.fromkeys(keys)}
        index[:] = [uniq[k] for k in keys]
        cont = np.maximum(np.asarray(ejecta.continuous_radius_m(radius)), radius)
        trunc = self.cfg.ejecta.truncation_radii
        lmax = ejecta.MAX_REACH_FACTOR * cont if trunc is None else trunc * radius
        cont = np.minimum(cont, lmax)
        excavated = cavity_volume_m3(forms)
        frac = np.empty(m)
        for k, ti in uniq.items():
            w = index == ti
            tb = self.tables[ti]
            beyond = np.interp(np.log(np.stack([radius[w] / rt[w], lmax[w] / rt[w]])), tb.log_edges,
                               tb.beyond_fraction)
            frac[w] = beyond[0] - beyond[1]
        ok = frac > 0
        launched = np.where(ok, excavated / np.where(ok, frac, 1.0), 0.0)
        params[:, ek.EJ_TRANSIENT_RADIUS_M] = rt
        params[:, ek.EJ_THICKNESS_SCALE_M] = launched / rt**2
        params[:, ek.EJ_INNER_RADIUS_M] = radius
        params[:, ek.EJ_CONTINUOUS_RADIUS_M] = cont
        params[:, ek.EJ_MAX_RADIUS_M] = np.where(ok, lmax, 0.0)
        rays[:] = cont[:, None] + (lmax - cont)[:, None] * chunk["rays_u"][sel]
        return params, index, rays


# ------------------------------------------------------------------ run state
@dataclasses.dataclass(eq=False)
class RunState:
    """Everything a run carries from one impact to the next (and into a checkpoint)."""

    surface: object
    layers: object
    craters: dict
    num_craters: int = 0
    position: int = 0
    cadence: int = 5000
    next_tally: int = 5000
    num_tallies: int = 0
    num_skipped: int = 0
    num_too_large: int = 0
    kappa_sum_m2: float = 0.0
    last_countable: int = 0
    snapshot_index: int = 0
    stats: np.ndarray = dataclasses.field(default_factory=lambda: np.zeros(7, dtype=np.int64))

    @classmethod
    def fresh(cls, cfg: SimulationConfig, capacity: int = 1024) -> "RunState":
        """A flat surface with empty layers and room for `capacity` crater ids (allocated once,
        so that the per-crater arrays of a 6-million-crater run are not grown by doubling)."""
        from ctem.surface import Surface
        from ctem.tags import TagLayers

        n = cfg.surface.grid_size
        layers = TagLayers.empty(n, num_layers=cfg.tally.num_layers, max_num_craters=int(capacity))
        craters = {k: np.zeros(int(capacity) + 1) for k in _FORMED}
        return cls(surface=Surface.flat(n, cfg.surface.pixel_size_m), layers=layers, craters=craters,
                   cadence=cfg.tally.cadence, next_tally=cfg.tally.cadence)

    def add_craters(self, chunk: dict, sel: np.ndarray) -> np.ndarray:
        """Give the selected impacts of `chunk` the next ids; return the ids."""
        m = int(sel.sum())
        ids = np.arange(self.num_craters + 1, self.num_craters + m + 1)
        need = self.num_craters + m + 1
        if need > self.craters["x_m"].size:  # resumed runs: checkpoints hold only the ids so far
            size = max(need, 2 * self.craters["x_m"].size)
            for k, v in self.craters.items():
                grown = np.zeros(size)
                grown[: v.size] = v
                self.craters[k] = grown
        for k in _FORMED:
            self.craters[k][ids] = chunk[k][sel]
        self.layers.ensure_capacity(int(ids[-1]) if m else 0)
        if m:
            self.layers.crater_diameter_m[ids] = chunk["diameter_m"][sel]
        self.num_craters += m
        return ids

    # -- checkpoints
    def save(self, path, cfg_text: str) -> None:
        """Write the state atomically to `path` (an ``.npz``)."""
        import io as _io

        from ctem.io import atomic_write_bytes

        n = self.num_craters + 1
        arrays = {f"crater_{k}": v[:n] for k, v in self.craters.items()}
        arrays.update(
            elevation_m=self.surface.elevation_m, ejecta_thickness_m=self.surface.ejecta_thickness_m,
            tag_id=self.layers.tag_id, tag_is_rim=self.layers.tag_is_rim,
            tag_baseline_m=self.layers.tag_baseline_m, tag_original_depth_m=self.layers.tag_original_depth_m,
            crater_diameter_m=self.layers.crater_diameter_m[:n], erased=self.layers.erased[:n],
            stats=self.stats,
            scalars=np.array([self.num_craters, self.position, self.cadence, self.next_tally,
                              self.num_tallies, self.num_skipped, self.num_too_large,
                              self.last_countable, self.snapshot_index, self.layers.num_cut,
                              self.layers.num_dropped], dtype=np.int64),
            kappa_sum_m2=np.array([self.kappa_sum_m2]),
            config=np.array(cfg_text),
        )
        buf = _io.BytesIO()
        np.savez(buf, **arrays)
        atomic_write_bytes(path, buf.getvalue())

    @classmethod
    def load(cls, path, cfg: SimulationConfig, cfg_text: str) -> "RunState":
        """Read a checkpoint written by :meth:`save` for the same config."""
        from ctem.surface import Surface
        from ctem.tags import TagLayers

        path = Path(path)
        if not path.is_file():
            raise UserError(f"--resume: no checkpoint at {path}")
        z = np.load(path)
        if str(z["config"]) != cfg_text:
            raise UserError(f"--resume: {path} was written for a different config")
        s = z["scalars"]
        n = int(s[0]) + 1
        layers = TagLayers(tag_id=z["tag_id"].copy(), tag_is_rim=z["tag_is_rim"].copy(),
                           tag_baseline_m=z["tag_baseline_m"].copy(),
                           tag_original_depth_m=z["tag_original_depth_m"].copy(),
                           crater_diameter_m=z["crater_diameter_m"].copy(), erased=z["erased"].copy(),
                           num_cut=int(s[9]), num_dropped=int(s[10]))
        craters = {k: z[f"crater_{k}"].copy() for k in _FORMED}
        surface = Surface(elevation_m=z["elevation_m"].copy(), pixel_size_m=cfg.surface.pixel_size_m,
                          ejecta_thickness_m=z["ejecta_thickness_m"].copy())
        st = cls(surface=surface, layers=layers, craters=craters, num_craters=int(s[0]),
                 position=int(s[1]), cadence=int(s[2]), next_tally=int(s[3]), num_tallies=int(s[4]),
                 num_skipped=int(s[5]), num_too_large=int(s[6]), last_countable=int(s[7]),
                 snapshot_index=int(s[8]), kappa_sum_m2=float(z["kappa_sum_m2"][0]),
                 stats=z["stats"].copy())
        if craters["x_m"].size != n:
            raise UserError(f"--resume: {path} is inconsistent (crater table of {craters['x_m'].size - 1} "
                            f"rows for {n - 1} craters)")
        return st


# --------------------------------------------------------------- degradation
def diffuse_periodic(elevation_m: np.ndarray, pixel_size_m: float, kt_m2: float) -> None:
    """Diffuse a periodic grid exactly by ``K t = kt_m2`` [m^2]; modifies it in place.

    Solves ``dz/dt = K laplacian(z)`` spectrally: each Fourier mode of wavenumber
    ``k`` is multiplied by ``exp(-K t |k|^2)``, the exact solution on the torus for the
    discrete-Fourier representation. The mean elevation is conserved exactly.

    Examples
    --------
    >>> z = np.zeros((8, 8)); z[0, 0] = 1.0
    >>> diffuse_periodic(z, 1.0, 0.5); round(float(z.sum()), 12)
    1.0
    """
    if not kt_m2 > 0:
        return
    n = elevation_m.shape[0]
    spec = np.fft.rfft2(elevation_m)
    elevation_m[...] = np.fft.irfft2(spec * _diffusion_filter(n, kt_m2 / pixel_size_m**2), s=elevation_m.shape)


def _diffusion_filter(n, kt_px2):
    """``exp(-K t |k|^2)`` on the rfft2 grid of an n x n periodic grid, K t in px^2."""
    ky = 2.0 * np.pi * np.fft.fftfreq(n)
    kx = 2.0 * np.pi * np.fft.rfftfreq(n)
    return np.exp(-kt_px2 * (ky[:, None] ** 2 + kx[None, :] ** 2))


def drawn_diameters(cfg: SimulationConfig) -> np.ndarray:
    """Final diameters [m] of every impact a run would form (explicit and random, resolvable
    ones only), drawn exactly as :func:`simulate` draws them but without forming anything."""
    target = resolve_target(cfg)
    explicit, _ = explicit_impacts(cfg, target)
    n_rand = num_random_impacts(cfg)
    parts = [explicit["diameter_m"][resolvable(explicit["diameter_m"], cfg)]]
    if n_rand:
        sampler = _Sampler(cfg, target)
        b = cfg.run.batch_size
        for j in range((n_rand + b - 1) // b):
            d = sampler.chunk(j, min(b, n_rand - j * b))["diameter_m"]
            parts.append(d[resolvable(d, cfg)])
    return np.concatenate(parts)


# --------------------------------------------------------------------- the run
@dataclasses.dataclass(frozen=True)
class RunResult:
    """What :func:`simulate` returns: the final state, the truth table and timings."""

    state: RunState
    truth: object
    timings_s: dict
    num_impacts: int
    inversion_note: str


def simulate(cfg: SimulationConfig, *, out_dir=None, resume: bool = False, stop_after=None,
             progress=None, on_tally=None) -> RunResult:
    """Run one simulation; write checkpoints and snapshots under `out_dir` if given.

    Parameters
    ----------
    cfg : SimulationConfig
    out_dir : path, optional
        Run directory (checkpoints, snapshots). :func:`write_run_directory` writes the rest.
    resume : bool
        Continue from ``out_dir/checkpoint.npz``.
    stop_after : int, optional
        Stop (after writing a checkpoint) once this many impacts of the sequence are done;
        used to test resuming. The truth of a stopped run is that of its state then.
    progress : bool, optional
        Show a tqdm bar (default ``cfg.run.progress``).
    on_tally : callable, optional
        Called as ``on_tally(position, state, tally_result)`` after every intermediate
        tally (read-only use: for time series such as the approach to equilibrium).

    Returns
    -------
    RunResult
    """
    from ctem import degradation, scaling, tally as tally_mod
    from ctem._kernels import ejecta as ek
    from ctem._kernels import loop

    t_start = time.perf_counter()
    timings = {"draw_scale": 0.0, "form_tag": 0.0, "tally": 0.0, "diffusion": 0.0, "io": 0.0}
    target = resolve_target(cfg)
    dtr = float(scaling.transition_diameter_m(target.gravity_m_s2))
    px, n, side = cfg.surface.pixel_size_m, cfg.surface.grid_size, cfg.surface.side_m
    explicit, note = explicit_impacts(cfg, target)
    n_exp = explicit["x_m"].size
    n_rand = num_random_impacts(cfg)
    total = n_exp + n_rand
    sampler = _Sampler(cfg, target) if cfg.impactors is not None and n_rand else None
    if sampler is not None and cfg.impactors.crater_sizes:
        note = (note + "; " if note else "") + (f"random craters given by diameter: impactor from the "
                                                f"inverse scaling at {cfg.impactors.velocity_m_s:g} m/s, vertical")
    cfg_text = to_toml(cfg.to_dict())
    out_dir = Path(out_dir) if out_dir is not None else None
    ckpt = out_dir / CHECKPOINT_NAME if out_dir is not None else None
    state = RunState.load(ckpt, cfg, cfg_text) if resume else RunState.fresh(cfg, capacity=total)
    if resume:
        for k, v in state.craters.items():
            grown = np.zeros(total + 1)
            grown[: v.size] = v
            state.craters[k] = grown
        state.layers.ensure_capacity(total)
    params = cfg.countability.params()
    mode = cfg.countability.mode
    batch = cfg.run.batch_size
    snaps = [int(round(total * (i + 1) / (cfg.output.snapshots + 1))) for i in range(cfg.output.snapshots)]
    every = cfg.output.checkpoint_every
    show = cfg.run.progress if progress is None else progress
    bar = None
    if show:
        from tqdm import tqdm

        bar = tqdm(total=total, initial=state.position, unit="impact", dynamic_ncols=True, leave=False)
    kappa_on = cfg.impactors is not None and cfg.impactors.subresolution == "diffuse"
    ej_model = _EjectaModel(cfg, target)
    options = np.zeros(loop.OPT_SIZE)
    options[loop.OPT_COOKIE_CUT_RATIO] = cfg.tally.cookie_cut_ratio
    options[loop.OPT_SOFTEN_FACTOR] = cfg.ejecta.soften_factor if cfg.ejecta.blanketing else 0.0
    options[loop.OPT_EJECTA] = 1.0 if cfg.ejecta.enabled else 0.0
    options[loop.OPT_COLLAPSE] = 1.0 if cfg.degradation.slope_collapse else 0.0
    options[loop.OPT_CRITICAL_TANGENT] = cfg.degradation.critical_slope
    options[loop.OPT_COLLAPSE_TOLERANCE_M] = degradation.COLLAPSE_TOLERANCE_PX * px
    options[loop.OPT_COLLAPSE_MAX_ITER] = degradation.MAX_NUM_COLLAPSE_ITER

    def do_tally(final=False):
        t0 = time.perf_counter()
        kt = cfg.degradation.background_diffusivity_m2 + (state.kappa_sum_m2 / n**2 if kappa_on else 0.0)
        if kt > 0:
            diffuse_periodic(state.surface.elevation_m, px, kt)
            state.kappa_sum_m2 = 0.0
        t1 = time.perf_counter()
        timings["diffusion"] += t1 - t0
        res = None
        if final or mode == "remove":
            res = tally_mod.tally(state.layers, state.surface.elevation_m, params=params, mode=mode,
                                  min_pixels=cfg.tally.smallest_countable_px)
            state.num_tallies += 1
            state.last_countable = int(res.countable.sum())
            if not final:
                killed = int(res.erased_now.sum())
                if cfg.tally.adaptive:
                    state.cadence = max(cfg.tally.min_cadence, tally_mod.next_tally_after(
                        state.cadence, killed, n, target_per_px2=cfg.tally.target_kills_per_px2))
        timings["tally"] += time.perf_counter() - t1
        return res

    while state.position < total:
        pos = state.position
        # the chunk holding pos: -1 for the explicit craters, else the random chunk index
        if pos < n_exp:
            chunk_id, c0, c1 = -1, 0, n_exp
        else:
            j = (pos - n_exp) // batch
            chunk_id, c0, c1 = j, n_exp + j * batch, min(n_exp + (j + 1) * batch, total)
        t0 = time.perf_counter()
        chunk = explicit if chunk_id < 0 else sampler.chunk(chunk_id, c1 - c0)
        ok = resolvable(chunk["diameter_m"], cfg)
        timings["draw_scale"] += time.perf_counter() - t0
        while state.position < c1:
            pos = state.position
            stops = [c1, state.next_tally] + [s for s in snaps if s > pos]
            if every:
                stops.append((pos // every + 1) * every)
            if stop_after is not None:
                stops.append(max(int(stop_after), pos + 1))
            end = min(s for s in stops if s > pos)
            t0 = time.perf_counter()
            a, b = pos - c0, end - c0
            sel = np.zeros(chunk["x_m"].size, dtype=bool)
            sel[a:b] = ok[a:b]
            skipped = np.zeros_like(sel)
            skipped[a:b] = ~ok[a:b]
            state.num_skipped += int(skipped.sum())
            if kappa_on and skipped.any():
                d_sk = chunk["diameter_m"][skipped]
                state.kappa_sum_m2 += float(np.sum(cfg.degradation.subresolution_factor
                                                   * (0.5 * d_sk) ** cfg.degradation.subresolution_slope))
            ids = state.add_craters(chunk, sel)
            if ids.size:
                impacts = np.empty((ids.size, loop.IMPACT_SIZE))
                impacts[:, loop.IMPACT_X_M] = chunk["x_m"][sel]
                impacts[:, loop.IMPACT_Y_M] = chunk["y_m"][sel]
                impacts[:, loop.IMPACT_DIAMETER_M] = chunk["diameter_m"][sel]
                impacts[:, loop.IMPACT_ID] = ids
                forms = form_vectors(chunk["diameter_m"][sel], transition_diameter_m=dtr,
                                     pixel_size_m=px, side_m=side,
                                     blend_exponent=cfg.degradation.rim_blend_exponent)
                ej_params, ej_index, rays = ej_model.arrays(chunk, sel, forms)
                reach = np.maximum(ej_params[:, ek.EJ_MAX_RADIUS_M], chunk["diameter_m"][sel])
                size = int(min(n, 2 * np.ceil(reach.max() / px) + 6))
                scratch = (np.zeros((size, size)), np.zeros((size, size)), np.zeros((3, size, size)))
                lay = state.layers
                loop.form_batch(state.surface.elevation_m, state.surface.ejecta_thickness_m,
                                (lay.tag_id, lay.tag_is_rim, lay.tag_baseline_m, lay.tag_original_depth_m),
                                lay.crater_diameter_m, px, impacts, forms,
                                (ej_params, ej_index, ej_model.profiles(), rays), options, scratch,
                                state.stats)
            timings["form_tag"] += time.perf_counter() - t0
            state.position = end
            if end == state.next_tally and end < total:
                tres = do_tally()
                state.next_tally = end + state.cadence
                if on_tally is not None and tres is not None:
                    on_tally(end, state, tres)
            if end in snaps and out_dir is not None:
                t0 = time.perf_counter()
                from ctem.io import write_dem

                state.snapshot_index += 1
                write_dem(out_dir / "snapshots" / f"dem_{state.snapshot_index:04d}.tif",
                          state.surface.elevation_m)
                timings["io"] += time.perf_counter() - t0
            stopping = stop_after is not None and end >= stop_after and end < total
            if ckpt is not None and ((every and end % every == 0 and end < total) or stopping):
                t0 = time.perf_counter()
                state.save(ckpt, cfg_text)
                timings["io"] += time.perf_counter() - t0
            if bar is not None:
                bar.update(end - pos)
                el = max(time.perf_counter() - t_start, 1e-9)
                # before the first tally (always, in measure mode) nothing has been measured yet
                bar.set_postfix(craters_s=f"{state.num_craters / el:.0f}",
                                countable=state.last_countable if state.num_tallies else "-")
            if stopping:
                break
        if stop_after is not None and state.position >= stop_after and state.position < total:
            break
    if bar is not None:
        bar.close()
    finished = state.position >= total
    res = do_tally(final=True) if finished else tally_mod.tally(
        state.layers, state.surface.elevation_m.copy(), params=params, mode="measure",
        min_pixels=cfg.tally.smallest_countable_px)
    truth = truth_table(state, res)
    timings["total"] = time.perf_counter() - t_start
    return RunResult(state=state, truth=truth, timings_s=timings, num_impacts=total, inversion_note=note)


def truth_table(state: RunState, res):
    """The truth.csv table (interfaces.md) of a state and its final tally."""
    import pandas as pd

    ids = np.arange(1, state.num_craters + 1)
    t = {"crater_id": ids}
    for k in _FORMED:
        t[k] = state.craters[k][ids]
    t["formed_index"] = ids - 1
    obs = res.observed_columns()
    # the tally reports every formed id in increasing order
    idx = np.searchsorted(res.crater_id, ids)
    if ids.size and not np.array_equal(res.crater_id[np.minimum(idx, res.crater_id.size - 1)], ids):
        raise RuntimeError("the final tally does not report every formed crater")
    for k, v in obs.items():
        t[k] = np.asarray(v)[idx]
    # interfaces.md: erased = tags removed by cookie cutting or by an *earlier* tally; the
    # final tally's own removals show as countable = False, erased = False
    t["erased"] = np.asarray(t["erased"], bool)
    return pd.DataFrame(t)


# ------------------------------------------------------------------ outputs
def surface_id_for(cfg: SimulationConfig) -> str:
    """A stable id of a run's surface: a short hash of its resolved config."""
    import hashlib

    return "ctem-" + hashlib.sha256(to_toml(cfg.to_dict()).encode()).hexdigest()[:12]


def resolved_config(cfg: SimulationConfig, note: str, command: str = "ctem run") -> SimulationConfig:
    """`cfg` with the ``[provenance]`` filled in (version, git revision, inversion note)."""
    from ctem.config import ProvenanceSection

    return cfg.replace(provenance=ProvenanceSection(ctem_version=__version__, git_revision=_git_revision(),
                                                    command=command, crater_inversion=note or None))


def _git_revision():
    import subprocess

    try:
        out = subprocess.run(["git", "rev-parse", "HEAD"], cwd=Path(__file__).parent, capture_output=True,
                             text=True, timeout=5)
        return out.stdout.strip() or None if out.returncode == 0 else None
    except (OSError, subprocess.SubprocessError):
        return None


def write_run_directory(out_dir, cfg: SimulationConfig, result: RunResult, *, command="ctem run") -> Path:
    """Write config.toml, dem.tif, surface.json, truth.csv, R-plot tables/PNG and run.json."""
    from ctem import io
    from ctem.rplot import plot_rplot, rplot_table

    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    base = cfg.replace(provenance=type(cfg.provenance)())
    sid = surface_id_for(base)
    io.atomic_write_text(out / "config.toml", to_toml(resolved_config(base, result.inversion_note,
                                                                      command).to_dict()))
    io.write_dem(out / "dem.tif", result.state.surface.elevation_m)
    io.write_surface_json(out / "surface.json", {
        "pixel_size_m": cfg.surface.pixel_size_m, "shape": [cfg.surface.grid_size] * 2,
        "periodic": True, "surface_id": sid, "smallest_counted_diameter_m": smallest_counted_m(cfg)})
    io.write_truth(out / "truth.csv", result.truth)
    t = result.truth
    area = cfg.surface.side_m**2
    sets = {"produced": t["diameter_m"].to_numpy(), "tracked": t.loc[~t["erased"], "diameter_m"].to_numpy(),
            "countable": t.loc[t["countable"], "diameter_m"].to_numpy()}
    summary = {"surface_id": sid, "num_impacts": result.num_impacts,
               "num_craters": int(result.state.num_craters), "num_skipped": int(result.state.num_skipped),
               "num_tallies": int(result.state.num_tallies),
               "num_countable": int(t["countable"].sum()), "num_tracked": int((~t["erased"]).sum()),
               "timings_s": {k: round(v, 4) for k, v in result.timings_s.items()},
               "crater_inversion": result.inversion_note}
    if cfg.output.rplots:
        for name, d in sets.items():
            io.atomic_write_text(out / f"rplot_{name}.csv",
                                 rplot_table(d, area).to_csv(index=False, float_format="%.9g"))
        plot_rplot({k: (v, area) for k, v in sets.items() if v.size}, out / "rplot.png",
                   title=f"{sid}: {t.shape[0]} craters")
    io.atomic_write_text(out / "run.json", json.dumps(summary, indent=2, sort_keys=True) + "\n")
    ck = out / CHECKPOINT_NAME
    if ck.exists() and result.state.position >= result.num_impacts:
        ck.unlink()
    return out


def smallest_counted_m(cfg: SimulationConfig) -> float:
    """v1.1 smallest counted crater ``2/(1+0.05) sqrt(N_min/pi) px`` (ctem-as-coded 2.1) [m]."""
    return 2.0 / 1.05 * math.sqrt(cfg.tally.smallest_countable_px / math.pi) * cfg.surface.pixel_size_m


def run_config(cfg: SimulationConfig, out_dir, *, resume=False, progress=None, command="ctem run"):
    """Simulate `cfg` and write its run directory; return the :class:`RunResult`."""
    res = simulate(cfg, out_dir=out_dir, resume=resume, progress=progress)
    write_run_directory(out_dir, cfg, res, command=command)
    return res


__all__ = ["simulate", "run_config", "write_run_directory", "RunState", "RunResult", "truth_table",
           "form_vectors", "resolvable", "drawn_diameters", "num_random_impacts", "explicit_impacts", "resolve_target",
           "diffuse_periodic", "surface_id_for", "smallest_counted_m", "CHECKPOINT_NAME"]
