"""Targets for crater scaling: the body's gravity and the material's scaling constants.

A :class:`Target` holds what MRF15 Eq. 6 (Holsapple 1993) needs of the target: surface
gravity, bulk density, ``K_1``, ``mu`` and the effective strength ``Ybar``.
:data:`TARGETS` holds the presets (Holsapple 1993 as tabulated by Richardson 2009, the
original CTEM inputs, MRF15). Used by :mod:`ctem.scaling`, which re-exports these names.

Everything is SI (m, s, kg, Pa).
"""

import math
from dataclasses import asdict, dataclass

from ctem.errors import UserError

#: Lunar surface gravity [m s^-2] (MRF15 Fig. 1 caption).
LUNAR_GRAVITY_M_S2 = 1.62


@dataclass(frozen=True, kw_only=True)
class Target:
    """Target body and material for crater scaling (MRF15 Eq. 6).

    Values are checked in ``__post_init__``; a bad value raises
    :class:`ctem.errors.UserError` naming the field and its allowed range.
    """

    name: str
    """Preset name, or ``"custom"``."""
    gravity_m_s2: float
    """Surface gravitational acceleration ``g`` [m s^-2]."""
    density_kg_m3: float
    """Target bulk density ``rho_t`` [kg m^-3]."""
    k1: float
    """Holsapple (1993) volume-scaling coefficient ``K_1`` [dimensionless]."""
    mu: float
    """Holsapple (1993) velocity exponent ``mu`` [dimensionless], 0 < mu < 1."""
    strength_pa: float
    """Effective target strength ``Ybar`` [Pa]; 0 for a strengthless target."""
    source: str = ""
    """Where the values come from."""

    def __post_init__(self):
        check_range("gravity_m_s2", self.gravity_m_s2, 0.0, 1e4, low_open=True)
        check_range("density_kg_m3", self.density_kg_m3, 0.0, 3e4, low_open=True)
        check_range("k1", self.k1, 0.0, 100.0, low_open=True)
        check_range("mu", self.mu, 0.0, 1.0, low_open=True, high_open=True)
        check_range("strength_pa", self.strength_pa, 0.0, 1e11)

    def to_dict(self) -> dict:
        """Plain dict of every field (JSON/TOML-safe)."""
        return asdict(self)


def check_range(name, value, low, high, *, low_open=False, high_open=False):
    """Raise :class:`UserError` naming `name` unless `value` is a finite number in the range.

    The range is ``[low, high]``, open at the ends marked `low_open` / `high_open`.
    """
    ok_low = value > low if low_open else value >= low
    ok_high = value < high if high_open else value <= high
    if not (isinstance(value, (int, float)) and math.isfinite(value) and ok_low and ok_high):
        lo, hi = ("(" if low_open else "["), (")" if high_open else "]")
        raise UserError(f"{name}: must be in {lo}{low:g}, {high:g}{hi} (got {value!r})")


_HOLSAPPLE = "Holsapple (1993), as tabulated in Richardson (2009) Icarus 204, Table 1"
#: The Sinus Medii input stored with the original code ("compatible with v. 1.1").
_SINUS_MEDII_INPUT = "MintonGroup/CTEM trunk/idl/ctem.in@8630aab (the Sinus Medii input)"
TARGETS: dict[str, Target] = {
    t.name: t
    for t in (
        Target(name="lunar-hard-rock", gravity_m_s2=LUNAR_GRAVITY_M_S2, density_kg_m3=2700.0,
               k1=0.22, mu=0.55, strength_pa=18.0e6,
               source="MRF15 Sec. 2.1 (K1 0.22, mu 0.55, 'hard rock'); density 2700 of the MRF15 "
                      "Fig. 1/2 tests; Ybar 18 MPa = Holsapple (1993) hard rock (irrelevant above 20 km)"),
        Target(name="ctem-lunar", gravity_m_s2=LUNAR_GRAVITY_M_S2, density_kg_m3=2250.0,
               k1=0.20, mu=0.55, strength_pa=0.0,
               source="original CTEM example inputs (MintonGroup/CTEM examples/*/ctem.in): "
                      "KV 0.20, mu 0.55, rho 2250, Ybar 0"),
        Target(name="dry-soil", gravity_m_s2=LUNAR_GRAVITY_M_S2, density_kg_m3=1500.0,
               k1=0.24, mu=0.41, strength_pa=0.18e6,
               source=f"MRF15 Sec. 2.4 Sinus Medii test; {_HOLSAPPLE}"),
        Target(name="sinus-medii-bedrock", gravity_m_s2=LUNAR_GRAVITY_M_S2, density_kg_m3=2250.0,
               k1=0.24, mu=0.41, strength_pa=0.18e6,
               source=f"{_SINUS_MEDII_INPUT} bedrock: mu_b 0.41, kv_b 0.24, trho_b 2250, ybar_b 0.18d6"),
        Target(name="sinus-medii-regolith", gravity_m_s2=LUNAR_GRAVITY_M_S2, density_kg_m3=1500.0,
               k1=0.24, mu=0.41, strength_pa=0.0,
               source=f"{_SINUS_MEDII_INPUT} regolith: mu_r 0.41, kv_r 0.24, trho_r 1500, ybar_r 0"),
        Target(name="sand", gravity_m_s2=LUNAR_GRAVITY_M_S2, density_kg_m3=1750.0,
               k1=0.24, mu=0.41, strength_pa=0.0, source=_HOLSAPPLE),
        Target(name="wet-soil", gravity_m_s2=LUNAR_GRAVITY_M_S2, density_kg_m3=2000.0,
               k1=0.20, mu=0.55, strength_pa=1.14e6, source=_HOLSAPPLE),
        Target(name="soft-rock", gravity_m_s2=LUNAR_GRAVITY_M_S2, density_kg_m3=2250.0,
               k1=0.20, mu=0.55, strength_pa=7.6e6, source=_HOLSAPPLE),
        Target(name="hard-rock", gravity_m_s2=LUNAR_GRAVITY_M_S2, density_kg_m3=2500.0,
               k1=0.20, mu=0.55, strength_pa=18.0e6, source=_HOLSAPPLE),
        Target(name="water", gravity_m_s2=LUNAR_GRAVITY_M_S2, density_kg_m3=1000.0,
               k1=2.30, mu=0.55, strength_pa=0.0, source=_HOLSAPPLE),
        Target(name="ice", gravity_m_s2=LUNAR_GRAVITY_M_S2, density_kg_m3=900.0,
               k1=15.625, mu=0.48, strength_pa=0.0, source="Kraus et al. (2011), as in cratermaker"),
    )
}


def get_target(name: str) -> Target:
    """Return the preset called `name`; unknown names raise :class:`UserError`."""
    try:
        return TARGETS[name]
    except KeyError:
        raise UserError(f"target: must be one of {', '.join(TARGETS)} (got {name!r})") from None


__all__ = ["LUNAR_GRAVITY_M_S2", "Target", "TARGETS", "get_target", "check_range"]
