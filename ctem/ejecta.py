"""Ballistic ejecta blanket: thickness versus distance, and its emplacement.

Physics (MRF15 Section 2.1, Eqs. 1-5; Richardson et al. 2007, 2009, 2011; ctem-as-coded
2.4). Material launched from radius ``r`` inside the transient crater leaves at the
effective speed ``v_ef(r)`` of Eq. 1 (:func:`ctem.scaling.ejection_velocity_m_s`,
gravity term ``C_vpg^2 g r`` and strength term ``C_vps^2 Ybar / rho_t``), at the angle
``55 deg - 20 deg (r / R_g)`` from the horizontal (v1.1 ``ejecta_blanket_func``), and
lands on a flat plane at ``l = r + v_ef^2 sin(2 theta) / g``. The excavation flow
launches a volume ``dV ~ d(r^3)`` from each launch annulus (v1.1 ``ejecta_thickness``:
``V ~ |r_2^3 - r_1^3|``), spread uniformly over the area of its landing annulus. Summing
all annuli on log-spaced landing bins gives the blanket thickness ``T(l)``.

Dimensionless table. With ``R_g`` as the length unit and ``g R_g`` as the speed-squared
unit, ``l / R_g = x + [C_vpg^2 (x^(-n/mu) - x) - s] sin(2 theta(x))`` with
``x = r / R_g`` in ``(0, R_t / R_g]`` and ``s = C_vps^2 Ybar / (rho_t g R_g)``. The profile
depends only on ``(mu, C_Tg, s, R_t/R_g, n)``: in the gravity regime (``Ybar = 0``) one
table per material serves every crater, so the compiled loop never root-finds per
crater (:func:`ejecta_table` is cached; strength-regime callers may tabulate over size).
The table holds ``T_hat = T R_t^2 / V_L`` on ``ln(l / R_t)`` bins, where ``V_L`` is the
launched volume.

Normalisation (the ratio of ejected to excavated volume). ``normalisation="excavated"``
(default, like the 2024 CTEM's mass-conserving rescaling): ``V_L`` is chosen so that the
volume landing between the rim ``R`` and the truncation radius equals the volume of the
crater cavity below the pre-impact plane (:meth:`ctem.morphology.CraterForm.cavity_volume_m3`);
what lands inside the rim or beyond the truncation is the rest of the launched volume.
``normalisation="as-coded"``: the v1.1 ``V = 7.43 D^-0.26 * 0.5 C_vpg^2 pi |r_2^3 - r_1^3|``
(D and r in metres), whatever volume that gives. :class:`EjectaBlanket` reports
``deposited_to_excavated``.

Extent. Continuous blanket to ``l_c = 2.3 R^1.006`` (R in m; Moore et al. 1974 via
Melosh 1989 Eq. 6.3.1, v1.1 ``ejecta_emplace``), then 20 rays of random reach in
``[l_c, 3 l_c]`` (v1.1 ``ejdis``) drawn from the caller's ``rng``; see
:mod:`ctem._kernels.ejecta` for the ray geometry.
"""

import functools
from dataclasses import dataclass

import numpy as np

from ctem import portable, scaling
from ctem._kernels import diffusion as _diffusion
from ctem._kernels import ejecta as _ejecta
from ctem._kernels import stamp as _stamp
from ctem._numba import record
from ctem.errors import UserError
from ctem.surface import Surface

#: Ejection angle at the centre and its decrease to ``r = R_g`` [deg] (v1.1 ``ejecta_blanket_func``).
EJECTION_ANGLE_CENTRE_DEG = 55.0
EJECTION_ANGLE_SLOPE_DEG = 20.0
#: Continuous-blanket radius ``2.3 R^1.006`` (R in m; Moore et al. 1974, Melosh 1989 Eq. 6.3.1; v1.1).
CONTINUOUS_COEFF = 2.3
CONTINUOUS_EXPONENT = 1.006
#: Ray reach limit in continuous radii (v1.1 ``ejdis = 3 * 2.3 R^1.006``).
MAX_REACH_FACTOR = 3.0
#: Number of rays of the v1.1 "splat" (ctem-as-coded 2.4).
NUM_RAYS = 20
#: v1.1 launched-volume factor ``7.43 D^-0.26`` (D in m) of ``ejecta_thickness`` (ctem-as-coded 2.4).
AS_CODED_VOLUME_COEFF = 7.43
AS_CODED_VOLUME_EXPONENT = -0.26
#: Ejecta-blanketing diffusion ``K_d = 2.5 b_e l_px`` over one time unit (MRF15 Sec. 2.3.3);
#: the v1.1/2024 code used 2.0 (ctem-as-coded 2.5).
SOFTEN_FACTOR = 2.5
SOFTEN_FACTOR_AS_CODED = 2.0
NORMALISATIONS = ("excavated", "as-coded")

#: Landing bins of the dimensionless table: ``ln(l / R_t)`` from ln(0.5) to ln(128).
_TABLE_LOG_MIN = float(portable.log(0.5))
_TABLE_LOG_MAX = float(portable.log(128.0))
_TABLE_NUM_BINS = 640
_TABLE_NUM_LAUNCH = 20000


@dataclass(frozen=True, eq=False)
class EjectaTable:
    """Dimensionless ballistic blanket of one regime (module docstring)."""

    log_edges: np.ndarray
    """Bin edges in ``ln(l / R_t)`` [dimensionless]."""
    thickness: np.ndarray
    """``T_hat = T R_t^2 / V_L`` per bin [dimensionless]."""
    beyond_fraction: np.ndarray
    """Fraction of ``V_L`` landing beyond each edge [dimensionless]."""
    profile: np.ndarray
    """Kernel form: ``[ln(l_0/R_t), d ln l, T_hat...]`` (:mod:`ctem._kernels.ejecta`)."""

    def fraction_between(self, inner_ratio, outer_ratio):
        """Fraction of the launched volume landing in ``[inner, outer] * R_t`` (a float for
        scalar ratios, else an array of their broadcast shape)."""
        ratios = np.array(np.broadcast_arrays(np.asarray(inner_ratio, dtype=float),
                                              np.asarray(outer_ratio, dtype=float)))
        beyond = np.interp(portable.log(ratios), self.log_edges, self.beyond_fraction)
        frac = beyond[0] - beyond[1]
        return float(frac) if frac.ndim == 0 else frac


def launched_volume_m3(excavated_volume_m3, landing_fraction):
    """Launched volume ``V_L`` [m^3] of the "excavated" normalisation (module docstring):
    the part of ``V_L`` that lands between the rim and the truncation radius
    (`landing_fraction`, :meth:`EjectaTable.fraction_between`) holds the excavated (cavity)
    volume, ``V_L = V_ex / fraction``; 0 where no ejecta lands there (fraction <= 0)."""
    frac = np.asarray(landing_fraction, dtype=float)
    ok = frac > 0
    out = np.where(ok, np.asarray(excavated_volume_m3, dtype=float) / np.where(ok, frac, 1.0), 0.0)
    return float(out) if out.ndim == 0 else out


def ejection_angle_deg(launch_ratio):
    """Ejection angle from the horizontal [deg] at ``r / R_g`` (v1.1 ``ejecta_blanket_func``)."""
    return EJECTION_ANGLE_CENTRE_DEG - EJECTION_ANGLE_SLOPE_DEG * np.asarray(launch_ratio, dtype=float)


def landing_ratio(launch_ratio, mu, *, c_tg=scaling.C_TG, strength_term=0.0, convention="paper"):
    """Landing distance ``l / R_g`` of material launched at ``x = r / R_g`` (flat plane).

    ``x + max(C_vpg^2 (x^(-n/mu) - x) - s, 0) sin(2 theta(x))``, MRF15 Eqs. 1-3 in units of
    ``R_g`` and ``g R_g`` (``n`` = 2 for the paper, 6 as coded; ``s`` the strength term).
    """
    x = np.asarray(launch_ratio, dtype=float)
    n = scaling.EJECTION_EXPONENTS[convention]
    c1 = scaling.c_vpg(mu, c_tg=c_tg)
    v2 = np.maximum(c1 * c1 * (portable.power(x, -n / mu) - x) - strength_term, 0.0)
    return x + v2 * portable.sin(np.deg2rad(2.0 * ejection_angle_deg(x)))


@functools.lru_cache(maxsize=256)
def ejecta_table(mu, *, c_tg=scaling.C_TG, strength_term=0.0, transient_to_gravity_ratio=1.0,
                 convention="paper") -> EjectaTable:
    """The dimensionless blanket of one regime, built once and cached.

    Parameters
    ----------
    mu : float
        Holsapple velocity exponent [dimensionless].
    c_tg : float
        Richardson ``C_Tg`` [dimensionless].
    strength_term : float
        ``s = C_vps^2 Ybar / (rho_t g R_g)`` [dimensionless]; 0 in the gravity regime.
    transient_to_gravity_ratio : float
        ``R_t / R_g`` (<= 1) [dimensionless]; 1 in the gravity regime.
    convention : {"paper", "as-coded"}
        Ejection-velocity exponent (:func:`ctem.scaling.ejection_velocity_m_s`).
    """
    if not 0.0 < transient_to_gravity_ratio <= 1.0 + 1e-12:
        raise UserError(f"transient_to_gravity_ratio: must be in (0, 1] (got {transient_to_gravity_ratio!r})")
    rho = float(transient_to_gravity_ratio)
    # launch radii in units of R_t, log-spaced toward the centre (volume ~ r^3: the
    # innermost 1e-4 R_t holds 1e-12 of it)
    q = np.concatenate([[0.0], portable.geomspace(1e-4, 1.0, _TABLE_NUM_LAUNCH)])
    lhat = landing_ratio(np.maximum(q, 1e-12) * rho, mu, c_tg=c_tg, strength_term=strength_term,
                         convention=convention) / rho
    dv = np.diff(q * q * q)  # fraction of V_L launched from each segment
    la = np.minimum(lhat[:-1], lhat[1:])
    lb = np.maximum(lhat[:-1], lhat[1:])
    log_edges = np.linspace(_TABLE_LOG_MIN, _TABLE_LOG_MAX, _TABLE_NUM_BINS + 1)
    e2 = portable.exp(2.0 * log_edges)
    # volume of each segment landing inside each edge, uniform per area over [la, lb]
    area = np.maximum(lb**2 - la**2, 1e-300)
    inside = np.zeros(e2.shape)
    for start in range(0, dv.size, 2000):
        s = slice(start, start + 2000)
        frac = np.clip((e2[None, :] - la[s, None] ** 2) / area[s, None], 0.0, 1.0)
        frac = np.where((lb[s, None] ** 2 - la[s, None] ** 2) > 0, frac, (e2[None, :] >= la[s, None] ** 2))
        # a sum of rows in a fixed order, not ``dv[s] @ frac``: BLAS picks its kernel (and FMA) by CPU
        inside += np.add.reduce(dv[s, None] * frac, axis=0)
    beyond = 1.0 - inside
    thickness = np.diff(inside) / (np.pi * np.diff(e2))
    centres = 0.5 * (log_edges[:-1] + log_edges[1:])
    profile = np.concatenate([[centres[0], log_edges[1] - log_edges[0]], thickness])
    return EjectaTable(log_edges=log_edges, thickness=thickness, beyond_fraction=beyond, profile=profile)


def continuous_radius_m(radius_m):
    """Outer radius of the continuous blanket ``2.3 R^1.006`` [m] (R in m; v1.1, Melosh 1989)."""
    return CONTINUOUS_COEFF * portable.power(np.asarray(radius_m, dtype=float), CONTINUOUS_EXPONENT)


@dataclass(frozen=True, kw_only=True, eq=False)
class EjectaBlanket:
    """The ejecta blanket of one crater, in metres."""

    table: EjectaTable
    """Its dimensionless regime table."""
    transient_radius_m: float
    """``R_t`` [m]."""
    radius_m: float
    """Final rim radius ``R`` [m]; no ejecta lands inside (it is part of the crater)."""
    continuous_radius_m: float
    """``l_c`` [m]."""
    max_radius_m: float
    """Truncation radius, the longest possible ray [m]."""
    launched_volume_m3: float
    """``V_L`` [m^3]."""
    excavated_volume_m3: float
    """Cavity volume below the pre-impact plane [m^3]."""

    @property
    def thickness_scale_m(self) -> float:
        """``V_L / R_t^2`` [m]."""
        return self.launched_volume_m3 / (self.transient_radius_m * self.transient_radius_m)

    @property
    def deposited_volume_m3(self) -> float:
        """Volume landing between ``R`` and the truncation radius [m^3]."""
        return self.launched_volume_m3 * self.table.fraction_between(
            self.radius_m / self.transient_radius_m, self.max_radius_m / self.transient_radius_m)

    @property
    def deposited_to_excavated(self) -> float:
        """Ratio of the ejecta volume in the blanket to the excavated volume [dimensionless]."""
        return self.deposited_volume_m3 / self.excavated_volume_m3

    def thickness_m(self, distance_m):
        """Continuous-blanket thickness at distance ``distance_m`` [m] (0 inside R, beyond l_max)."""
        d = np.asarray(distance_m, dtype=float)
        logs = portable.log(np.maximum(d, 1e-300) / self.transient_radius_m)
        centres = 0.5 * (self.table.log_edges[:-1] + self.table.log_edges[1:])
        t = self.thickness_scale_m * np.interp(logs, centres, self.table.thickness)
        return np.where((d >= self.radius_m) & (d <= self.max_radius_m), t, 0.0)

    def kernel_record(self) -> np.void:
        """The ``params`` record (:data:`ctem._kernels.ejecta.EJECTA_DTYPE`) of
        :func:`ctem._kernels.ejecta.ejecta_window`."""
        return record(_ejecta.EJECTA_DTYPE, transient_radius_m=self.transient_radius_m,
                      thickness_scale_m=self.thickness_scale_m, inner_radius_m=self.radius_m,
                      continuous_radius_m=self.continuous_radius_m, max_radius_m=self.max_radius_m)


def ejecta_blanket(form, transient_radius_m, table: EjectaTable, *, normalisation="excavated",
                   max_reach_factor=MAX_REACH_FACTOR, mu=0.55, c_tg=scaling.C_TG) -> EjectaBlanket:
    """The blanket of a crater of `form` (:class:`ctem.morphology.CraterForm`).

    Parameters
    ----------
    form : CraterForm
        The crater (its radius and cavity volume).
    transient_radius_m : float
        ``R_t`` [m] (:func:`ctem.scaling.transient_radius_m`).
    table : EjectaTable
        The regime's table (:func:`ejecta_table`).
    normalisation : {"excavated", "as-coded"}
        See the module docstring.
    max_reach_factor : float
        Truncation radius in continuous radii (v1.1: 3).
    mu, c_tg : float
        Only for ``"as-coded"``: the ``C_vpg`` of its volume formula.
    """
    if not transient_radius_m > 0:
        raise UserError(f"transient_radius_m: must be > 0 (got {transient_radius_m!r})")
    if not max_reach_factor >= 1.0:
        raise UserError(f"max_reach_factor: must be >= 1 (got {max_reach_factor!r})")
    radius_m = form.radius_m
    cont_m = max(float(continuous_radius_m(radius_m)), radius_m)
    max_m = max_reach_factor * cont_m
    excavated = form.cavity_volume_m3()
    if normalisation == "excavated":
        frac = table.fraction_between(radius_m / transient_radius_m, max_m / transient_radius_m)
        if frac <= 0:
            raise UserError("ejecta: no ejecta lands between the rim and the truncation radius")
        launched = launched_volume_m3(excavated, frac)
    elif normalisation == "as-coded":
        c1, rt = scaling.c_vpg(mu, c_tg=c_tg), transient_radius_m
        launched = (AS_CODED_VOLUME_COEFF * portable.power(form.diameter_m, AS_CODED_VOLUME_EXPONENT)
                    * 0.5 * c1 * c1 * np.pi * rt * rt * rt)
    else:
        raise UserError(f"normalisation: must be one of {', '.join(NORMALISATIONS)} (got {normalisation!r})")
    return EjectaBlanket(table=table, transient_radius_m=float(transient_radius_m), radius_m=radius_m,
                         continuous_radius_m=cont_m, max_radius_m=max_m,
                         launched_volume_m3=float(launched), excavated_volume_m3=excavated)


def draw_ray_reaches_m(blanket: EjectaBlanket, *, rng: np.random.Generator, num_rays=NUM_RAYS):
    """Random reaches of the rays, uniform in ``[l_c, l_max]`` [m] (v1.1 20-ray splat)."""
    u = rng.random(num_rays)
    return blanket.continuous_radius_m + (blanket.max_radius_m - blanket.continuous_radius_m) * u


@dataclass(frozen=True)
class EmplacementReport:
    """What one emplacement did."""

    deposited_volume_m3: float
    """Ejecta volume added to the grid [m^3]."""
    num_pixels: int
    """Pixels that received ejecta."""
    num_substeps: int
    """Explicit diffusion sub-steps of the blanketing diffusion."""


def emplace_ejecta(surface: Surface, x_m, y_m, blanket: EjectaBlanket, *, rng: np.random.Generator,
                   soften_factor=SOFTEN_FACTOR, ray_reach_m=None) -> EmplacementReport:
    """Diffuse the terrain under the blanket, then lay the blanket; modifies `surface` in place.

    The blanket of every periodic image of the crater within ``l_max`` is computed on the
    crater's window (:func:`ctem._kernels.ejecta.ejecta_window`). The existing terrain
    beneath is diffused for one time unit with ``K_d = soften_factor * b_e * l_px``
    (MRF15 Sec. 2.3.3; ``b_e`` the new ejecta thickness, ``l_px`` the pixel size; 0 turns
    it off, 2.0 is the original code's value), then the ejecta is added to the elevation
    and to ``ejecta_thickness_m``.

    Parameters
    ----------
    surface : Surface
    x_m, y_m : float
        Crater centre [m].
    blanket : EjectaBlanket
    rng : numpy.random.Generator
        Draws the ray reaches (unless `ray_reach_m` is given).
    soften_factor : float
        ``K_d / (b_e l_px)`` [dimensionless per unit time], >= 0.
    ray_reach_m : array_like, optional
        Explicit ray reaches [m] in ``[l_c, l_max]``.
    """
    if not soften_factor >= 0:
        raise UserError(f"soften_factor: must be >= 0 (got {soften_factor!r})")
    if ray_reach_m is None:
        ray_reach_m = draw_ray_reaches_m(blanket, rng=rng)
    ray_reach_m = np.ascontiguousarray(ray_reach_m, dtype=float)
    if ray_reach_m.ndim != 1 or ray_reach_m.size < 1:
        raise UserError("ray_reach_m: must be a non-empty 1-D array")
    lo, hi = blanket.continuous_radius_m, blanket.max_radius_m
    if np.any(ray_reach_m < lo * (1 - 1e-12)) or np.any(ray_reach_m > hi * (1 + 1e-12)):
        raise UserError(f"ray_reach_m: must be in [{lo:g}, {hi:g}] m")
    n, pix = surface.grid_size, surface.pixel_size_m
    x_m, y_m = float(surface.wrap_m(x_m)), float(surface.wrap_m(y_m))
    spec = np.zeros(_stamp.WIN_SIZE, dtype=np.int64)
    _stamp.window_spec(spec, n, pix, x_m, y_m, blanket.max_radius_m, 1)
    height, width = int(spec[_stamp.WIN_HEIGHT]), int(spec[_stamp.WIN_WIDTH])
    window = np.zeros((height, width))
    num_pixels = _ejecta.ejecta_window(window, spec, pix, x_m, y_m, blanket.kernel_record(),
                                       blanket.table.profile, ray_reach_m)
    num_substeps = 0
    if soften_factor > 0:
        kappa_px2 = soften_factor * window / pix
        num_substeps = _diffusion.diffuse_window(surface.elevation_m, spec, kappa_px2, np.empty((2, height, width)))
    _ejecta.add_window(surface.elevation_m, surface.ejecta_thickness_m, spec, window)
    return EmplacementReport(float(window.sum()) * pix * pix, int(num_pixels), int(num_substeps))


__all__ = [
    "EJECTION_ANGLE_CENTRE_DEG", "EJECTION_ANGLE_SLOPE_DEG", "CONTINUOUS_COEFF", "CONTINUOUS_EXPONENT",
    "MAX_REACH_FACTOR", "NUM_RAYS", "SOFTEN_FACTOR", "SOFTEN_FACTOR_AS_CODED", "NORMALISATIONS",
    "EjectaTable", "ejection_angle_deg", "landing_ratio", "ejecta_table", "continuous_radius_m",
    "EjectaBlanket", "ejecta_blanket", "launched_volume_m3", "draw_ray_reaches_m", "EmplacementReport", "emplace_ejecta",
]
