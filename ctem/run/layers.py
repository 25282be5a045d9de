"""The layered target (a regolith over the bedrock) and the original impactor cutoff.

Both rules are those of the original code, MintonGroup/CTEM at 8630aab (the version whose
Sinus Medii input, ``trunk/idl/ctem.in``, is "compatible with v. 1.1"):

Layer of a crater (``trunk/src/crater/crater_generate.f90``). Every crater is first
scaled in the regolith (``strflag = 0``). Its excavation depth is
``d_burial = EXFAC R_t`` with ``EXFAC = 0.1`` and ``R_t`` the transient radius in the
regolith; if ``d_burial`` exceeds the ejecta cover ``ejcov`` at the crater's centre pixel
``(nint(x / px), nint(y / px))``, the crater is scaled again in the bedrock
(``strflag = 1``). The cover is the run's ``Surface.ejecta_thickness_m``: ejecta add to
it, a crater's excavation removes it (``ctem._kernels.stamp.form_crater``: inside the
crater the cover changes with the elevation, floored at 0) and slope collapse moves it.
The choice depends on the cover at the moment of impact, so the compiled loop makes it
(:func:`ctem._kernels.loop.form_batch_layered`); :func:`scaled_in_bedrock` is the rule
itself, for Python (the craters that are not formed, tests).

Impactor cutoff (``trunk/src/init/init_domain.f90``, ``smallest_impactor_index``): the
production starts at the smallest impactor whose crater is at least one pixel wide at the
highest impact speed of the speed table, vertical, in whichever layer gives the larger
crater (``fcrat = max(regolithfcrat, bedrockfcrat)``). We solve for it exactly
(:func:`one_pixel_impactor_diameter_m`) instead of taking the first row of the table.

Layers are named as the original: the ``[target]`` material is the bedrock, and the
optional ``[target] regolith_*`` material lies over it; without one the target has one
layer and nothing here changes a run.
"""

from __future__ import annotations

import numpy as np

from ctem import scaling
from ctem._kernels.loop import LAYER_BEDROCK, LAYER_NOT_FORMED, LAYER_REGOLITH

#: ``EXFAC`` of the original code: excavation depth / transient radius (crater_generate.f90).
EXCAVATION_DEPTH_FACTOR = 0.1

_KEYS = ("density_kg_m3", "k1", "mu", "strength_pa")


def regolith_target(target_cfg, gravity_m_s2: float):
    """The :class:`ctem.scaling.Target` of the regolith layer of a ``[target]`` section, or None.

    The ``regolith_preset`` (a :data:`ctem.scaling.TARGETS` name) with the explicit
    ``regolith_*`` values over it; the gravity is the body's (`gravity_m_s2`).
    """
    t = target_cfg
    if not t.layered:
        return None
    values = {}
    if t.regolith_preset is not None:
        base = scaling.get_target(t.regolith_preset)
        values = {k: getattr(base, k) for k in _KEYS}
    values.update({k: getattr(t, f"regolith_{k}") for k in _KEYS if getattr(t, f"regolith_{k}") is not None})
    explicit = any(getattr(t, f"regolith_{k}") is not None for k in _KEYS)
    name = t.regolith_preset if t.regolith_preset and not explicit else "custom-regolith"
    return scaling.Target(name=name, gravity_m_s2=float(gravity_m_s2), **values)


def burial_depth_m(transient_diameter_m):
    """Excavation depth ``EXFAC R_t = 0.1 D_t / 2`` [m] (crater_generate.f90 ``dburial``)."""
    return EXCAVATION_DEPTH_FACTOR * 0.5 * np.asarray(transient_diameter_m, dtype=float)


def centre_pixel(x_m, y_m, pixel_size_m: float, n: int):
    """``(row, col)`` of the pixel holding each centre: ``nint(y / px) mod n``, ``nint(x / px) mod n``.

    Pixel ``(i, j)`` has its centre at ``(x, y) = (j px, i px)`` (``ctem._kernels.stamp``);
    the original's ``crater%xlpx = nint(crater%xl / user%pix)`` wrapped periodically.
    Rounded half up, as the compiled loop (``floor(c + 0.5)``).
    """
    row = np.floor(np.asarray(y_m, float) / pixel_size_m + 0.5).astype(np.int64) % n
    col = np.floor(np.asarray(x_m, float) / pixel_size_m + 0.5).astype(np.int64) % n
    return row, col


def scaled_in_bedrock(burial_m, cover_m):
    """True where a crater is scaled in the bedrock: its excavation depth exceeds the cover."""
    return np.asarray(burial_m, float) > np.asarray(cover_m, float)


def centre_cover_m(ejecta_thickness_m: np.ndarray, x_m, y_m, pixel_size_m: float) -> np.ndarray:
    """The ejecta cover [m] at the centre pixel of each crater (:func:`centre_pixel`)."""
    row, col = centre_pixel(x_m, y_m, pixel_size_m, ejecta_thickness_m.shape[0])
    return ejecta_thickness_m[row, col]


def one_pixel_impactor_diameter_m(pixel_size_m: float, speed_m_s: float, targets, *,
                                  impactor_density_kg_m3: float) -> float:
    """The smallest impactor [m] that makes a crater one pixel wide at `speed_m_s`, vertical,
    in the weaker of `targets` (the one that gives the larger crater; init_domain.f90).

    Examples
    --------
    >>> reg = scaling.Target(name="r", gravity_m_s2=1.62, density_kg_m3=1500.0, k1=0.24, mu=0.41,
    ...                      strength_pa=0.0)
    >>> round(one_pixel_impactor_diameter_m(3.6, 69500.0, [reg], impactor_density_kg_m3=2500.0), 4)
    0.0304
    """
    return float(min(scaling.impactor_diameter_for_crater_m(float(pixel_size_m), float(speed_m_s), 90.0, t,
                                                            impactor_density_kg_m3=impactor_density_kg_m3)
                     for t in targets))


__all__ = ["EXCAVATION_DEPTH_FACTOR", "LAYER_REGOLITH", "LAYER_BEDROCK", "LAYER_NOT_FORMED", "regolith_target",
           "burial_depth_m", "centre_pixel", "scaled_in_bedrock", "centre_cover_m",
           "one_pixel_impactor_diameter_m"]
