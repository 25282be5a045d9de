"""Ejection velocities of a crater's excavation flow (MRF15 Eqs. 1-4).

The effective ejection speed ``v_ef(r)`` at launch radius ``r`` (MRF15 Eqs. 1-2,
Housen et al. 1983) and its gravity and strength constants ``C_vpg`` (Eq. 3) and
``C_vps`` (Eq. 4) of Richardson (2007, 2009, 2011), used by :mod:`ctem.ejecta`. The
transition strength ``Y_t`` of Eq. 5 is :func:`ctem.scaling.transition_strength_pa`.
:mod:`ctem.scaling` re-exports these names.

Everything is SI (m, s, kg, Pa); a target is a :class:`ctem.targets.Target`.
"""

import math

import numpy as np

from ctem import portable
from ctem.errors import UserError

#: Richardson (2009) constant ``C_Tg`` (the paper gives 0.8-0.9; ctem-as-coded ``KT = 0.85``).
C_TG = 0.85
#: Ejection-velocity exponent conventions of :func:`ejection_velocity_m_s`.
EJECTION_EXPONENTS = {"paper": 2.0, "as-coded": 6.0}


def c_vpg(mu, *, c_tg=C_TG):
    """Gravity ejection-velocity constant ``C_vpg = sqrt(2)/C_Tg * mu/(mu+1)`` (MRF15 Eq. 3).

    Dimensionless (Richardson 2007, Sec. 2.2). For mu = 0.55 and C_Tg = 0.85 this is 0.5904.

    Examples
    --------
    >>> round(c_vpg(0.55), 4)
    0.5904
    """
    return math.sqrt(2.0) / c_tg * mu / (mu + 1.0)


def c_vps(target, *, gravity_transient_radius_m, transient_radius_m, transition_strength_pa,
          c_tg=C_TG, convention="paper"):
    """Strength ejection-velocity constant ``C_vps`` (MRF15 Eq. 4), dimensionless.

    ``C_vps = C_vpg [rho_t g R_g / (Ybar + Y_t)]^(1/2) (R_g / R_s)^(n/(2 mu))`` with
    ``n = 2`` (``convention="paper"``, Eq. 4 as printed) or ``n = 6`` (``"as-coded"``,
    ctem-as-coded 2.4). See :func:`ejection_velocity_m_s` for the evidence.
    """
    n = _exponent(convention)
    rg = np.asarray(gravity_transient_radius_m, dtype=float)
    rs = np.asarray(transient_radius_m, dtype=float)
    bracket = target.density_kg_m3 * target.gravity_m_s2 * rg / (target.strength_pa + transition_strength_pa)
    return c_vpg(target.mu, c_tg=c_tg) * np.sqrt(bracket) * portable.power(rg / rs, n / (2.0 * target.mu))


def _exponent(convention):
    if convention not in EJECTION_EXPONENTS:
        raise UserError(f"ejection_convention: must be one of {', '.join(EJECTION_EXPONENTS)} "
                        f"(got {convention!r})")
    return EJECTION_EXPONENTS[convention]


def ejection_velocity_m_s(launch_radius_m, *, gravity_transient_radius_m, transient_radius_m,
                          target, transition_strength_pa, c_tg=C_TG, convention="paper"):
    """Effective ejection speed at launch radius ``r`` [m s^-1] (MRF15 Eqs. 1-2).

    ``v_ef = [v_e^2 - C_vpg^2 g r - C_vps^2 Ybar / rho_t]^(1/2)``, 0 where the
    bracket is negative, with ``v_e = C_vpg sqrt(g R_g) (r / R_g)^(-1/mu)``
    (Housen et al. 1983).

    Parameters
    ----------
    launch_radius_m : float or array_like
        Distance ``r`` of the launch point from the impact centre [m], > 0.
    gravity_transient_radius_m, transient_radius_m : float
        ``R_g`` and ``R_s`` [m] (:func:`gravity_transient_radius_m`, :func:`transient_radius_m`).
    target : Target
    transition_strength_pa : float
        ``Y_t`` [Pa] (:func:`transition_strength_pa`).
    c_tg : float
        ``C_Tg`` (MRF15: 0.8-0.9).
    convention : {"paper", "as-coded"}
        ``"paper"`` (default): ``v_e^2 ~ (R_g/r)^(2/mu)``, Eq. 2 as printed.
        ``"as-coded"``: ``v_e^2 ~ (R_g/r)^(6/mu)``, as the Fortran does
        (``p = 6.0_DP / mu`` in ``MintonGroup/CTEM:src/ejecta/ejecta_blanket.f90@10db508``,
        used for ``vej1sq`` and for ``ce2sq``; ctem-as-coded 2.4).

    Notes
    -----
    Why the paper's exponent is the default: (1) point-source scaling gives
    ``v / sqrt(g R) ~ (r / R)^(-1/mu)`` (Housen, Schmidt & Holsapple 1983;
    Housen & Holsapple 2011, whose Eq. 14 has the same ``-1/mu``), so
    ``v^2 ~ r^(-2/mu)``; the as-coded power makes ``v ~ r^(-3/mu)`` (``r^-5.5``
    for mu = 0.55), far steeper than any measured ejecta-velocity law. (2) With
    ``2/mu`` and ``Ybar = 0`` the speed falls exactly to zero at the rim,
    ``v_ef(R_g) = 0``, and with strength Eq. 4 is built so that ``v_ef`` is
    close to zero at ``R_s`` (exactly zero when ``(2+mu)/2 -> 1``); with ``6/mu``
    the strength term no longer matches Eq. 6. Both conventions agree at ``r = R_g``.
    """
    n = _exponent(convention)
    r = np.asarray(launch_radius_m, dtype=float)
    if np.any(~(r > 0)):
        raise UserError("launch_radius_m: must be > 0")
    g, rg = target.gravity_m_s2, float(gravity_transient_radius_m)
    c1 = c_vpg(target.mu, c_tg=c_tg)
    c2 = c_vps(target, gravity_transient_radius_m=rg, transient_radius_m=transient_radius_m,
               transition_strength_pa=transition_strength_pa, c_tg=c_tg, convention=convention)
    ve2 = c1 * c1 * g * rg * portable.power(rg / r, n / target.mu)
    bracket = ve2 - c1 * c1 * g * r - c2 * c2 * target.strength_pa / target.density_kg_m3
    return np.sqrt(np.maximum(bracket, 0.0))


__all__ = ["C_TG", "EJECTION_EXPONENTS", "c_vpg", "c_vps", "ejection_velocity_m_s"]
