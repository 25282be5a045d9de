"""Crater scaling: impactor -> transient -> simple/complex/basin final crater.

The physics of a single impact before any surface exists (Minton, Richardson &
Fassett 2015, hereafter MRF15, Sections 2.1-2.2):

* the transient crater volume by the general gravity + strength solution of
  Holsapple (1993) (MRF15 Eq. 6), using only the **vertical** component
  ``v sin(angle)`` of the impact velocity (as CTEM did, ctem-as-coded 2.2);
* ``V = pi D_t^3 / 24`` (Eq. 7), simple craters ``D_s = 1.25 D_t`` (Eq. 8),
  the simple-to-complex transition ``D_tr = 16533.8 g^-1.0303`` m (Eq. 9),
  complex craters ``D_c = D_s (D_s / D_tr)^0.179`` (Eq. 10) and the Pike (1977)
  maximum floor depth ``h_max = 1.044 D_c^0.301`` km (Eq. 11);
* basins (impactors larger than 35 km) through the crustal-annulus relations of
  Potter et al. (2012) (Eqs. 12-14);
* the transition strength between gravity and strength cratering (Eq. 5).

The targets (:class:`Target`, :data:`TARGETS`) live in :mod:`ctem.targets` and the
ejection velocities of Richardson (2007, 2009, 2011) (Eqs. 1-4) in
:mod:`ctem.ejection_velocity`; both are re-exported here.

Everything is SI (m, s, kg, Pa) and vectorised over NumPy arrays; angles are in
degrees from the horizontal (90 = vertical).
"""

import math

import numpy as np

from ctem import portable
from ctem.ejection_velocity import C_TG, EJECTION_EXPONENTS, c_vpg, c_vps, ejection_velocity_m_s
from ctem.errors import UserError
from ctem.targets import LUNAR_GRAVITY_M_S2, TARGETS, Target, check_range, get_target

#: Impactor density [kg m^-3] (MRF15 Section 2.5, S-type asteroids, Britt et al. 2002).
DEFAULT_IMPACTOR_DENSITY_KG_M3 = 2500.0
#: ``D_s / D_t`` for simple craters (MRF15 Eq. 8; ctem-as-coded ``TRSIM``).
SIMPLE_TO_TRANSIENT_RATIO = 1.25
#: Coefficient [m] and exponent of the rock transition ``D_tr = 16533.8 g^-1.0303`` (MRF15 Eq. 9).
TRANSITION_COEFFICIENT_M = 16533.8
TRANSITION_EXPONENT = -1.0303
#: Complex-crater exponent printed in MRF15 Eq. 10 (Croft 1985).
COMPLEX_EXPONENT = 0.179
#: Complex-crater exponent of the 2015-era code, ``1/0.85 - 1`` (ctem-as-coded 1.7 ``CXEXPS``).
COMPLEX_EXPONENT_AS_CODED = 1.0 / 0.85 - 1.0
#: Impactor diameter [m] above which basin scaling applies (MRF15 Section 2.2).
BASIN_IMPACTOR_DIAMETER_M = 35e3

#: Integer codes of the crater regimes returned by :func:`scale_impactors`.
REGIME_SIMPLE, REGIME_COMPLEX, REGIME_BASIN = 0, 1, 2
#: ``REGIME_NAMES[code]`` is the regime name used in the CLI and JSON output.
REGIME_NAMES = ("simple", "complex", "basin")
#: Potter et al. (2012) crustal-annulus relations of MRF15 Eqs. 12-13 (diameters in km):
#: ``D_ca = a * D_t^b``, and MRF15 Eq. 14 ``D_c = f * D_ca``: ``{profile: (a, b, f)}``.
POTTER_BASIN_CONSTANTS = {1: (0.0469, 1.613, 1.2), 2: (0.103, 1.389, 1.56)}


def _impact_arrays(impactor_diameter_m, velocity_m_s, angle_deg, impactor_density_kg_m3):
    """Validate and broadcast impact parameters; return (a_m, U_m_s, rho_i)."""
    d = np.asarray(impactor_diameter_m, dtype=float)
    v = np.asarray(velocity_m_s, dtype=float)
    ang = np.asarray(angle_deg, dtype=float)
    for name, arr, cond, rng_text in (
        ("impactor_diameter_m", d, lambda x: x > 0, "> 0"),
        ("velocity_m_s", v, lambda x: x > 0, "> 0"),
        ("angle_deg", ang, lambda x: (x > 0) & (x <= 90), "in (0, 90]"),
    ):
        bad = ~(np.isfinite(arr) & cond(arr))
        if np.any(bad):
            raise UserError(f"{name}: must be {rng_text} (got {arr[bad].flat[0]!r})")
    check_range("impactor_density_kg_m3", float(impactor_density_kg_m3), 0.0, 3e4, low_open=True)
    vertical_m_s = v * portable.sin(np.radians(ang))
    return d / 2.0, vertical_m_s, float(impactor_density_kg_m3)


def _volume_m3(radius_m, vertical_m_s, rho_i, target, strength_pa):
    """MRF15 Eq. 6 with a given strength (Holsapple 1993, Eq. 19)."""
    rho_t, mu = target.density_kg_m3, target.mu
    mass_kg = rho_i * (4.0 / 3.0) * np.pi * (radius_m * radius_m * radius_m)
    u2 = vertical_m_s * vertical_m_s
    gravity_term = (target.gravity_m_s2 * radius_m / u2) * portable.power(rho_t / rho_i, -1.0 / 3.0)
    # (0 without strength: 0 ** ((2 + mu) / 2) is 0 exactly)
    strength_term = portable.power(strength_pa / (rho_t * u2), (2.0 + mu) / 2.0) if strength_pa > 0.0 else 0.0
    return target.k1 * (mass_kg / rho_t) * portable.power(gravity_term + strength_term, -3.0 * mu / (2.0 + mu))


def transient_volume_m3(impactor_diameter_m, velocity_m_s, angle_deg, target, *,
                        impactor_density_kg_m3=DEFAULT_IMPACTOR_DENSITY_KG_M3):
    """Transient crater volume by the general gravity + strength solution.

    MRF15 Eq. 6 (Holsapple 1993, Eq. 19)::

        V = K1 (m_i / rho_t) [ (g a_i / v_i^2) (rho_t / rho_i)^(-1/3)
                               + (Ybar / (rho_t v_i^2))^((2 + mu)/2) ]^(-3 mu / (2 + mu))

    with ``a_i`` the impactor radius, ``m_i = rho_i 4/3 pi a_i^3`` and ``v_i``
    the vertical velocity component ``v sin(angle)`` (ctem-as-coded 2.2).

    Parameters
    ----------
    impactor_diameter_m : float or array_like
        Impactor diameter ``D_i = 2 a_i`` [m], > 0.
    velocity_m_s : float or array_like
        Impact speed [m s^-1], > 0.
    angle_deg : float or array_like
        Impact angle from the horizontal [deg], in (0, 90].
    target : Target
        Target material and gravity.
    impactor_density_kg_m3 : float
        Impactor density ``rho_i`` [kg m^-3].

    Returns
    -------
    volume_m3 : ndarray
        Transient crater volume [m^3], broadcast shape of the inputs.

    Examples
    --------
    >>> t = TARGETS["ctem-lunar"]
    >>> float(transient_volume_m3(1000.0, 20e3, 90.0, t))  # doctest: +ELLIPSIS
    549534255046.8...
    """
    a, u, rho_i = _impact_arrays(impactor_diameter_m, velocity_m_s, angle_deg, impactor_density_kg_m3)
    return _volume_m3(a, u, rho_i, target, target.strength_pa)


def _radius_from_volume_m(volume_m3):
    """MRF15 Eq. 7: ``V = pi R_t^3 / 3`` (transient depth ~ D_t / 3)."""
    return portable.cbrt(3.0 * volume_m3 / np.pi)


def transient_radius_m(impactor_diameter_m, velocity_m_s, angle_deg, target, *,
                       impactor_density_kg_m3=DEFAULT_IMPACTOR_DENSITY_KG_M3):
    """Transient crater radius ``R_s`` with gravity and strength [m] (MRF15 Eqs. 6-7).

    Same arguments as :func:`transient_volume_m3`; ``R_s = (3 V / pi)^(1/3)``.
    """
    return _radius_from_volume_m(transient_volume_m3(
        impactor_diameter_m, velocity_m_s, angle_deg, target,
        impactor_density_kg_m3=impactor_density_kg_m3))


def gravity_transient_radius_m(impactor_diameter_m, velocity_m_s, angle_deg, target, *,
                               impactor_density_kg_m3=DEFAULT_IMPACTOR_DENSITY_KG_M3):
    """Gravity-scaled transient radius ``R_g`` [m]: MRF15 Eqs. 6-7 with ``Ybar = 0``.

    ``R_g`` is the radius the crater would have in a strengthless target (MRF15,
    text after Eq. 2); it sets the ejection-velocity scale of Eq. 2.
    """
    a, u, rho_i = _impact_arrays(impactor_diameter_m, velocity_m_s, angle_deg, impactor_density_kg_m3)
    return _radius_from_volume_m(_volume_m3(a, u, rho_i, target, 0.0))


def transition_diameter_m(gravity_m_s2):
    """Simple-to-complex transition diameter ``D_tr = 16533.8 g^-1.0303`` [m] (MRF15 Eq. 9).

    A fit to Schenk et al. (2004) Fig. 12.18 for silicate rock, with ``g`` in
    m s^-2. For the Moon (g = 1.62) this is 10.06 km.

    Examples
    --------
    >>> round(float(transition_diameter_m(1.62)), 1)
    10057.9
    """
    g = np.asarray(gravity_m_s2, dtype=float)
    if np.any(~(g > 0)):
        raise UserError(f"gravity_m_s2: must be > 0 (got {g[~(g > 0)].flat[0]!r})")
    return TRANSITION_COEFFICIENT_M * portable.power(g, TRANSITION_EXPONENT)


def simple_diameter_m(transient_diameter_m):
    """Simple crater diameter ``D_s = 1.25 D_t`` [m] (MRF15 Eq. 8)."""
    return SIMPLE_TO_TRANSIENT_RATIO * np.asarray(transient_diameter_m, dtype=float)


def final_diameter_m(simple_diameter_m, gravity_m_s2, *, complex_exponent=COMPLEX_EXPONENT):
    """Final rim diameter of simple and complex craters [m] (MRF15 Eq. 10).

    ``D_c = D_s`` for ``D_s <= D_tr`` and ``D_c = D_s (D_s / D_tr)^0.179``
    above (Croft 1985). Continuous at ``D_tr``. `complex_exponent` may be set
    to :data:`COMPLEX_EXPONENT_AS_CODED` (0.176, the 2015-era code).
    """
    ds = np.asarray(simple_diameter_m, dtype=float)
    dtr = transition_diameter_m(gravity_m_s2)
    return ds * portable.power_at_least_one(ds / dtr, complex_exponent)


def pike_floor_depth_m(final_diameter_m):
    """Maximum floor depth of complex craters ``h_max = 1.044 D_c^0.301`` (MRF15 Eq. 11).

    Pike (1977), with ``D_c`` and ``h_max`` in km; converted here so that the
    argument and the result are in metres: ``h_max_m = 1044 (D_c_m / 1000)^0.301``.

    Examples
    --------
    >>> round(float(pike_floor_depth_m(100e3)), 1)
    4175.4
    """
    d_km = np.asarray(final_diameter_m, dtype=float) / 1e3
    return 1e3 * 1.044 * portable.power(d_km, 0.301)


def _profile_codes(thermal_profile, shape):
    """Thermal profile(s) as an int array of 1 (TP1) / 2 (TP2)."""
    if isinstance(thermal_profile, str):
        names = {"TP1": 1, "TP2": 2}
        if thermal_profile.upper() not in names:
            raise UserError(f"thermal_profile: must be TP1 or TP2 (got {thermal_profile!r})")
        return np.full(shape, names[thermal_profile.upper()], dtype=np.int8)
    codes = np.broadcast_to(np.asarray(thermal_profile), shape).astype(np.int8)
    if np.any((codes != 1) & (codes != 2)):
        raise UserError("thermal_profile: must be TP1/TP2 or integer codes 1/2")
    return codes


def crustal_annulus_diameter_m(transient_diameter_m, thermal_profile):
    """Crustal-annulus diameter of a basin [m], Potter et al. (2012) (MRF15 Eqs. 12-13).

    ``D_ca,TP1 = 0.0469 D_t^1.613`` and ``D_ca,TP2 = 0.103 D_t^1.389`` with
    diameters in km (converted here; arguments and results are in metres).

    Parameters
    ----------
    transient_diameter_m : float or array_like
        Transient crater diameter ``D_t`` [m].
    thermal_profile : {"TP1", "TP2"} or array_like of int (1 or 2)
        TP1: warm, weak upper mantle; TP2: cold, strong.
    """
    dt_km = np.asarray(transient_diameter_m, dtype=float) / 1e3
    codes = _profile_codes(thermal_profile, dt_km.shape)
    a = np.where(codes == 1, POTTER_BASIN_CONSTANTS[1][0], POTTER_BASIN_CONSTANTS[2][0])
    b = np.where(codes == 1, POTTER_BASIN_CONSTANTS[1][1], POTTER_BASIN_CONSTANTS[2][1])
    return 1e3 * a * portable.power(dt_km, b)


def basin_final_diameter_m(transient_diameter_m, thermal_profile, *, variant="paper"):
    """Final rim diameter of a basin [m] (MRF15 Eqs. 12-14; Potter et al. 2012).

    ``D_c = 1.2 D_ca`` (TP1) or ``1.56 D_ca`` (TP2), from the rim/annulus ratios of
    Imbrium and Orientale (MRF15 Eq. 14).

    Parameters
    ----------
    transient_diameter_m : float or array_like
        Transient crater diameter ``D_t`` [m] (MRF15 Eq. 7).
    thermal_profile : {"TP1", "TP2"} or array_like of int (1 or 2)
    variant : {"paper", "as-coded"}
        ``"paper"``: Eqs. 12-13 applied to ``D_t`` as printed. ``"as-coded"``:
        the 2015-era Fortran (ctem-as-coded 2.2), ``D_c = 2 f 71.8 m (R_s/km)^1.613``
        (TP1) or ``2 f 135.4 m (R_s/km)^1.389`` (TP2) with ``R_s = D_s / 2`` the
        *simple* crater radius. These are Potter et al.'s relations in radius form
        (``2 * 0.0718 / 2^1.613 = 0.04695``, ``2 * 0.1354 / 2^1.389 = 0.1034``, the
        paper's 0.0469 and 0.103 rounded) evaluated at ``D_s = 1.25 D_t`` instead of
        ``D_t``, which makes basins about ``1.25^b`` (1.43 for TP1, 1.36 for TP2)
        times larger.
    """
    dt_m = np.asarray(transient_diameter_m, dtype=float)
    codes = _profile_codes(thermal_profile, dt_m.shape)
    factor = np.where(codes == 1, POTTER_BASIN_CONSTANTS[1][2], POTTER_BASIN_CONSTANTS[2][2])
    if variant == "paper":
        return factor * crustal_annulus_diameter_m(dt_m, codes)
    if variant != "as-coded":
        raise UserError(f"basin_variant: must be 'paper' or 'as-coded' (got {variant!r})")
    radius_km = 0.5 * SIMPLE_TO_TRANSIENT_RATIO * dt_m / 1e3
    coefficient_m = np.where(codes == 1, 71.8, 135.4)
    exponent = np.where(codes == 1, POTTER_BASIN_CONSTANTS[1][1], POTTER_BASIN_CONSTANTS[2][1])
    return 2.0 * factor * coefficient_m * portable.power(radius_km, exponent)


def scale_impactors(impactor_diameter_m, velocity_m_s, angle_deg, target, *,
                    impactor_density_kg_m3=DEFAULT_IMPACTOR_DENSITY_KG_M3,
                    basin_impactor_diameter_m=BASIN_IMPACTOR_DIAMETER_M,
                    thermal_profile=None, complex_exponent=COMPLEX_EXPONENT,
                    basin_variant="paper", rng=None):
    """Scale impactors to craters: transient, simple and final diameters, and regime.

    Impactors with ``D_i > basin_impactor_diameter_m`` are basins (MRF15
    Eqs. 12-14); the others are simple (``D_s <= D_tr``, Eq. 8) or complex (Eq. 10).

    Parameters
    ----------
    impactor_diameter_m, velocity_m_s, angle_deg : float or array_like
        Impactor diameter [m], impact speed [m s^-1] and angle from the horizontal
        [deg]; broadcast together.
    target : Target
    impactor_density_kg_m3 : float
        Impactor density [kg m^-3].
    basin_impactor_diameter_m : float
        Impactor diameter above which basin scaling applies [m] (MRF15: 35 km).
    thermal_profile : None, {"TP1", "TP2"} or array_like of int
        Basin thermal profile. None: TP1 or TP2 with probability 1/2 each, drawn
        from `rng` for every element (so the stream used depends only on the size).
    complex_exponent : float
        Exponent of Eq. 10.
    basin_variant : {"paper", "as-coded"}
        See :func:`basin_final_diameter_m`.
    rng : numpy.random.Generator, optional
        Required when `thermal_profile` is None and any impactor is a basin.

    Returns
    -------
    dict of ndarray
        ``transient_diameter_m``, ``simple_diameter_m``, ``final_diameter_m`` [m];
        ``regime`` (int8 codes, names in :data:`REGIME_NAMES`); ``transition_diameter_m``
        [m]; ``gravity_transient_radius_m`` and ``transient_radius_m`` [m];
        ``thermal_profile`` (int8: 1 or 2 for basins, 0 otherwise).
    """
    a, u, rho_i = _impact_arrays(impactor_diameter_m, velocity_m_s, angle_deg, impactor_density_kg_m3)
    a, u = np.broadcast_arrays(a, u)
    check_range("basin_impactor_diameter_m", float(basin_impactor_diameter_m), 0.0, math.inf,
                 low_open=True)
    rs = _radius_from_volume_m(_volume_m3(a, u, rho_i, target, target.strength_pa))
    # R_g is R_s in a strengthless target (the same operations: the same bits)
    rg = rs.copy() if target.strength_pa == 0.0 else _radius_from_volume_m(_volume_m3(a, u, rho_i, target, 0.0))
    dt = 2.0 * rs
    ds = simple_diameter_m(dt)
    dtr = float(transition_diameter_m(target.gravity_m_s2))
    dc = final_diameter_m(ds, target.gravity_m_s2, complex_exponent=complex_exponent)
    regime = np.where(ds > dtr, REGIME_COMPLEX, REGIME_SIMPLE).astype(np.int8)
    basin = 2.0 * a > basin_impactor_diameter_m
    profile = np.zeros(dt.shape, dtype=np.int8)
    if thermal_profile is None:
        if rng is not None:
            drawn = rng.integers(1, 3, size=dt.shape).astype(np.int8)
        elif np.any(basin):
            raise UserError("thermal_profile: give TP1 or TP2, or an rng to draw one per basin")
        else:
            drawn = profile
    else:
        drawn = _profile_codes(thermal_profile, dt.shape)
    if np.any(basin):
        dc = np.where(basin, basin_final_diameter_m(dt, np.where(basin, drawn, 1),
                                                    variant=basin_variant), dc)
        regime = np.where(basin, REGIME_BASIN, regime).astype(np.int8)
        profile = np.where(basin, drawn, 0).astype(np.int8)
    return {
        "transient_diameter_m": dt,
        "simple_diameter_m": ds,
        "final_diameter_m": dc,
        "regime": regime,
        "transition_diameter_m": np.full(dt.shape, dtr),
        "gravity_transient_radius_m": rg,
        "transient_radius_m": rs,
        "thermal_profile": profile,
    }


def impactor_diameter_for_crater_m(final_diameter_m, velocity_m_s, angle_deg, target, *,
                                   impactor_density_kg_m3=DEFAULT_IMPACTOR_DENSITY_KG_M3,
                                   basin_impactor_diameter_m=BASIN_IMPACTOR_DIAMETER_M,
                                   thermal_profile=None, complex_exponent=COMPLEX_EXPONENT,
                                   basin_variant="paper"):
    """Impactor diameter [m] that makes a crater of a given final diameter (inverse).

    Solves ``final_diameter(D_i) = D_c`` by bisection on ``log D_i``, vectorised
    over the array (at most 100 halvings of the bracket ``[1e-9 m, 1e8 m]``, stopping
    once a halving changes no bracket: relative error below 1e-13), separately on the
    non-basin branch (``D_i <= basin_impactor_diameter_m``) and on the basin branch. Each
    branch is strictly increasing. The switch to basin scaling is a downward jump (the
    basin laws give smaller craters than the complex law at 35 km), so craters between
    the two have two impactors; the non-basin one is returned. Where neither branch holds
    a solution :class:`UserError` is raised.

    Parameters
    ----------
    final_diameter_m : float or array_like
        Final rim diameter ``D_c`` [m], > 0.
    velocity_m_s, angle_deg, target, impactor_density_kg_m3, basin_impactor_diameter_m,
    complex_exponent, basin_variant
        As in :func:`scale_impactors`.
    thermal_profile : None or {"TP1", "TP2"}
        Needed only where the answer is a basin impactor.

    Returns
    -------
    impactor_diameter_m : ndarray
    """
    dc = np.asarray(final_diameter_m, dtype=float)
    bad = ~(np.isfinite(dc) & (dc > 0))
    if np.any(bad):
        raise UserError(f"crater_diameter_m: must be > 0 (got {dc[bad].flat[0]!r})")
    dc, v, ang = np.broadcast_arrays(dc, np.asarray(velocity_m_s, float), np.asarray(angle_deg, float))
    _impact_arrays(1.0, v, ang, impactor_density_kg_m3)  # validate once
    bound_m = float(basin_impactor_diameter_m)
    check_range("basin_impactor_diameter_m", bound_m, 0.0, 1e8, low_open=True)
    lo_m, hi_m = 1e-9, 1e8
    kw = dict(impactor_density_kg_m3=impactor_density_kg_m3, complex_exponent=complex_exponent,
              basin_variant=basin_variant)

    def crater(d_i, profile):
        # profile None: the non-basin laws for every d_i; else the basin laws for every d_i
        return scale_impactors(d_i, v, ang, target, thermal_profile=profile or "TP1",
                               basin_impactor_diameter_m=hi_m * 10 if profile is None else lo_m / 10,
                               **kw)["final_diameter_m"]

    def bisect(low_m, high_m, profile):
        lo, hi = np.full(dc.shape, portable.log(low_m)), np.full(dc.shape, portable.log(high_m))
        for _ in range(100):
            mid = 0.5 * (lo + hi)
            above = crater(portable.exp(mid), profile) > dc
            new_hi, new_lo = np.where(above, mid, hi), np.where(above, lo, mid)
            if np.array_equal(new_hi, hi) and np.array_equal(new_lo, lo):
                break  # every bracket is down to adjacent floats: the halvings left change nothing
            hi, lo = new_hi, new_lo
        return portable.exp(0.5 * (lo + hi))

    too_small = crater(np.full(dc.shape, lo_m), None) > dc
    if np.any(too_small):
        raise UserError(f"crater_diameter_m: too small for impactors >= {lo_m:g} m "
                        f"(got {dc[too_small].flat[0]:g})")
    non_basin = crater(np.full(dc.shape, bound_m), None) >= dc
    out = bisect(lo_m, bound_m, None)
    if np.all(non_basin):
        return out
    if thermal_profile is None:
        raise UserError("thermal_profile: required for basin-sized craters (TP1 or TP2)")
    if np.any(crater(np.full(dc.shape, hi_m), thermal_profile)[~non_basin] < dc[~non_basin]):
        raise UserError(f"crater_diameter_m: no impactor below {hi_m:g} m gives it with these settings")
    return np.where(non_basin, out, bisect(bound_m, hi_m, thermal_profile))


def transition_strength_pa(impactor_diameter_m, velocity_m_s, angle_deg, target, *,
                           impactor_density_kg_m3=DEFAULT_IMPACTOR_DENSITY_KG_M3):
    """Transition strength ``Y_t`` between gravity and strength cratering [Pa] (MRF15 Eq. 5).

    ``Y_t = rho_t v_i^2 [ (g a_i / v_i^2) (rho_i / rho_t)^(1/3) ]^(2/(2+mu))`` with
    ``v_i`` the vertical velocity. It is the strength at which the two terms of
    Eq. 6 are equal.
    """
    a, u, rho_i = _impact_arrays(impactor_diameter_m, velocity_m_s, angle_deg, impactor_density_kg_m3)
    rho_t, mu = target.density_kg_m3, target.mu
    pi2 = target.gravity_m_s2 * a / (u * u) * portable.power(rho_i / rho_t, 1.0 / 3.0)
    return rho_t * (u * u) * portable.power(pi2, 2.0 / (2.0 + mu))


__all__ = [
    "LUNAR_GRAVITY_M_S2", "DEFAULT_IMPACTOR_DENSITY_KG_M3", "SIMPLE_TO_TRANSIENT_RATIO",
    "TRANSITION_COEFFICIENT_M", "TRANSITION_EXPONENT", "COMPLEX_EXPONENT",
    "COMPLEX_EXPONENT_AS_CODED", "BASIN_IMPACTOR_DIAMETER_M", "C_TG", "REGIME_SIMPLE",
    "REGIME_COMPLEX", "REGIME_BASIN", "REGIME_NAMES", "POTTER_BASIN_CONSTANTS", "Target",
    "TARGETS", "get_target", "transient_volume_m3", "transient_radius_m",
    "gravity_transient_radius_m", "transition_diameter_m", "simple_diameter_m",
    "final_diameter_m", "pike_floor_depth_m", "crustal_annulus_diameter_m",
    "basin_final_diameter_m", "scale_impactors", "impactor_diameter_for_crater_m",
    "EJECTION_EXPONENTS", "c_vpg", "transition_strength_pa", "c_vps", "ejection_velocity_m_s",
]
