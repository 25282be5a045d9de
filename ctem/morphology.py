"""Crater dimensions and the crater form (bowl, flat floor, rim) on a :class:`Surface`.

The form is that of the v1.1 CTEM (ctem-as-coded 2.3), relative to the pre-impact
mean plane of the terrain inside the crater (:func:`ctem._kernels.stamp.mean_plane`):

* depth ``d = 0.19 D`` from the rim crest to the parabola vertex (v1.1 ``DDRATIO``);
* rim height ``h`` above the plane: ``0.039 D`` for simple craters (v1.1 ``RDRATIO``),
  and for complex craters one of the models of :data:`RIM_HEIGHT_MODELS`;
* a parabolic bowl ``z(r) = -(d - h) + d (r/R)^2`` inside ``r < R``;
* a flat floor at the Pike (1977) depth ``h_max = 1.044 D^0.301`` km (MRF15 Eq. 11,
  :func:`ctem.scaling.pike_floor_depth_m`) for complex craters;
* the exterior rim uplift ``h (R/r)^4.2`` (v1.1 ``RIMDROP``), blended into the old
  terrain within ``1.5 R`` (v1.1 ``RIMFAC``) and cut where it falls below
  ``1e-3`` pixel, at most one grid side away. (The v1.1 cut-off ``domain%small`` was
  ``1e-5`` px; below a thousandth of a pixel the uplift is invisible, and the cut at
  ``1e-5`` px reaches ``(100)^(1/4.2) = 3`` times farther, i.e. 9 times more pixels per
  crater. :data:`RIM_CUTOFF_PX` is a module constant that can be set back.)

Rim height of complex craters (the choice the issue asks to document). The v1.1 code
used ``0.039 D_tr + 0.039 (D - D_tr)^0.399`` "in metres", which mixes units and gives
an almost constant rim (402 m at D = 930 km). Pike (1977) measured ``0.236 D^0.399`` km
for complex lunar craters, which jumps from 0.39 km to 0.59 km at ``D_tr`` = 10 km
(the simple rim ``0.039 D`` and Pike's complex law do not meet). The default,
``"continuous"``, keeps Pike's exponent 0.399 and scales it to meet the simple rim at
``D_tr``: ``h = 0.039 D_tr (D/D_tr)^0.399``; ``"pike1977"`` and ``"as-coded"`` are the
other two. :func:`rim_height_m` and ``docs/validation.md`` show all three.

Flat floor. The paper (Eq. 11) caps the floor depth of complex craters at ``h_max``;
Pike's depth is measured from the rim crest, so the default floor sits ``h_max`` below
the rim crest (``h - h_max`` relative to the plane) for every ``D > D_tr``. The v1.1 code
clipped at ``h_max`` below the plane and only for ``D > 2 D_tr`` (``floor="as-coded"``).
"""

from dataclasses import dataclass

import numpy as np

from ctem import portable, scaling
from ctem._kernels import stamp as _stamp
from ctem._numba import record
from ctem.errors import UserError
from ctem.surface import Surface

#: Depth / diameter, rim crest to bowl vertex (v1.1 ``DDRATIO``; ctem-as-coded 1.7).
DEPTH_TO_DIAMETER = 0.19
#: Rim height / diameter of simple craters (v1.1 ``RDRATIO``; ctem-as-coded 1.7).
RIM_TO_DIAMETER = 0.039
#: Pike (1977) complex-crater rim height ``0.236 D^0.399`` (km in, km out).
PIKE_RIM_COEFF_KM = 0.236
PIKE_RIM_EXPONENT = 0.399
#: Exterior rim power-law index (v1.1 ``RIMDROP``; ctem-as-coded 2.3).
RIM_DROP = 4.2
#: Outer radius of the rim-blending zone in crater radii (v1.1 ``RIMFAC``).
RIM_BLEND_FACTOR = 1.5
#: Exponent p of the rim-blending weight ``((1.5 R - r) / (0.5 R))^p``: 2 in v1.1, 20 in the
#: 2024 code (ctem-as-coded 2.3). Default 20: with v1.1's 2 the blending fills the rest of a
#: partly cookie-cut 1 km crater beside a 2.48 km one (p-score 0.27), while the paper's
#: Fig. 1 shows that crater still countable; with 20 it stays countable (docs/validation.md).
RIM_BLEND_EXPONENT = 20.0
#: The v1.1 value of :data:`RIM_BLEND_EXPONENT`.
RIM_BLEND_EXPONENT_V11 = 2.0
#: The rim uplift is cut where it falls below this many pixels (v1.1 ``domain%small``: 1e-5; see above).
RIM_CUTOFF_PX = 1e-3
#: Rim-height models for complex craters (see the module docstring).
RIM_HEIGHT_MODELS = ("continuous", "pike1977", "as-coded")
#: Flat-floor models (see the module docstring).
FLOOR_MODELS = ("paper", "as-coded")


def rim_height_m(diameter_m, transition_diameter_m, *, model="continuous"):
    """Rim height above the pre-impact plane [m] (module docstring for the three models).

    Examples
    --------
    >>> [round(float(rim_height_m(930e3, 10057.9, model=m))) for m in RIM_HEIGHT_MODELS]
    [2388, 3609, 402]
    """
    d = np.asarray(diameter_m, dtype=float)
    dtr = float(transition_diameter_m)
    simple = RIM_TO_DIAMETER * d
    if model == "continuous":
        cx = RIM_TO_DIAMETER * dtr * portable.power_at_least_one(np.maximum(d, dtr) / dtr, PIKE_RIM_EXPONENT)
    elif model == "pike1977":
        cx = 1e3 * PIKE_RIM_COEFF_KM * portable.power(d / 1e3, PIKE_RIM_EXPONENT)
    elif model == "as-coded":
        cx = RIM_TO_DIAMETER * dtr + RIM_TO_DIAMETER * portable.power(np.maximum(d - dtr, 0.0), PIKE_RIM_EXPONENT)
    else:
        raise UserError(f"rim_height_model: must be one of {', '.join(RIM_HEIGHT_MODELS)} (got {model!r})")
    return np.where(d <= dtr, simple, cx)


@dataclass(frozen=True, kw_only=True)
class CraterForm:
    """Dimensions of one crater form (all relative to the pre-impact plane)."""

    diameter_m: float
    """Final rim-to-rim diameter ``D`` [m]."""
    depth_m: float
    """Bowl depth ``d``, rim crest to parabola vertex [m]."""
    rim_height_m: float
    """Rim crest height ``h`` above the plane [m]."""
    floor_m: float
    """Flat-floor elevation relative to the plane [m]; ``-inf`` for a bowl without floor."""
    rim_drop: float = RIM_DROP
    """Exterior rim power-law index [dimensionless]."""
    blend_factor: float = RIM_BLEND_FACTOR
    """Outer radius of the rim-blending zone in crater radii [dimensionless]."""
    blend_exponent: float = RIM_BLEND_EXPONENT
    """Exponent of the rim-blending weight [dimensionless] (:data:`RIM_BLEND_EXPONENT`)."""
    reach_m: float
    """Outer radius of the exterior rim uplift [m]."""

    @property
    def radius_m(self) -> float:
        """``D / 2`` [m]."""
        return 0.5 * self.diameter_m

    def kernel_record(self, z0_m=0.0, dzdx=0.0, dzdy=0.0) -> np.void:
        """The ``form`` record (:data:`ctem._kernels.stamp.FORM_DTYPE`) of
        :func:`ctem._kernels.stamp.form_crater` for a given plane."""
        return record(_stamp.FORM_DTYPE, radius_m=self.radius_m, depth_m=self.depth_m,
                      rim_height_m=self.rim_height_m, floor_m=self.floor_m, rim_drop=self.rim_drop,
                      blend_factor=self.blend_factor, blend_exponent=self.blend_exponent, reach_m=self.reach_m,
                      plane_z0_m=z0_m, plane_dzdx=dzdx, plane_dzdy=dzdy)

    def profile_m(self, r_m):
        """Elevation relative to the plane at distance ``r_m`` on a flat, empty surface [m].

        Bowl and floor inside ``R``; ``h (R/r)^rimdrop`` from ``R`` to ``reach_m``; 0 beyond.
        """
        r = np.abs(np.asarray(r_m, dtype=float))
        radius_m = self.radius_m
        bowl = np.maximum(-(self.depth_m - self.rim_height_m) + self.depth_m * (r / radius_m) ** 2, self.floor_m)
        with np.errstate(divide="ignore"):
            rim = np.where(r <= self.reach_m,
                           self.rim_height_m * portable.power(radius_m / np.maximum(r, radius_m), self.rim_drop), 0.0)
        return np.where(r < radius_m, bowl, rim)

    def cavity_volume_m3(self) -> float:
        """Volume of the interior below the plane, ``int_0^R max(-z, 0) 2 pi r dr`` [m^3].

        The excavated volume of the crater used to normalise its ejecta
        (:mod:`ctem.ejecta`). Computed by quadrature on 4001 radii (relative error < 1e-6).
        """
        r = np.linspace(0.0, self.radius_m, 4001)
        below = np.maximum(-self.profile_m(r), 0.0) * 2.0 * np.pi * r
        return float(np.trapezoid(below, r))


def crater_dimensions(diameter_m, *, transition_diameter_m, pixel_size_m, side_m=np.inf,
                      rim_height_model="continuous", floor="paper") -> CraterForm:
    """Dimensions of a crater of final diameter ``diameter_m`` (module docstring).

    Parameters
    ----------
    diameter_m : float
        Final rim-to-rim diameter [m], > 0.
    transition_diameter_m : float
        Simple-to-complex transition ``D_tr`` [m] (:func:`ctem.scaling.transition_diameter_m`).
    pixel_size_m : float
        Pixel side [m]; sets the rim cut-off ``RIM_CUTOFF_PX`` px.
    side_m : float
        Side of the periodic grid [m]; the rim reach is at most one side.
    rim_height_model : {"continuous", "pike1977", "as-coded"}
    floor : {"paper", "as-coded"}

    Examples
    --------
    >>> f = crater_dimensions(1000.0, transition_diameter_m=10057.9, pixel_size_m=10.0)
    >>> round(f.depth_m, 3), round(f.rim_height_m, 3), f.floor_m
    (190.0, 39.0, -inf)
    """
    if not (np.isfinite(diameter_m) and diameter_m > 0):
        raise UserError(f"diameter_m: must be > 0 (got {diameter_m!r})")
    if floor not in FLOOR_MODELS:
        raise UserError(f"floor: must be one of {', '.join(FLOOR_MODELS)} (got {floor!r})")
    d = float(diameter_m)
    dtr = float(transition_diameter_m)
    depth_m = DEPTH_TO_DIAMETER * d
    rim_m = float(rim_height_m(d, dtr, model=rim_height_model))
    floor_m = -np.inf
    h_max = float(scaling.pike_floor_depth_m(d))
    if floor == "paper" and d > dtr:
        floor_m = rim_m - h_max
    elif floor == "as-coded" and d > 2.0 * dtr:
        floor_m = -h_max
    radius_m = 0.5 * d
    cutoff_m = RIM_CUTOFF_PX * pixel_size_m
    reach_m = radius_m * float(portable.power(max(rim_m / cutoff_m, 1.0), 1.0 / RIM_DROP))
    reach_m = min(max(reach_m, RIM_BLEND_FACTOR * radius_m), max(side_m, RIM_BLEND_FACTOR * radius_m))
    return CraterForm(diameter_m=d, depth_m=depth_m, rim_height_m=rim_m, floor_m=floor_m, reach_m=reach_m)


def form_crater(surface: Surface, x_m: float, y_m: float, form: CraterForm, *,
                tag_id=None, tag_baseline_m=None) -> tuple[float, float, float]:
    """Form one crater on `surface`; modifies `surface` in place (and `tag_baseline_m`).

    Computes the pre-impact mean plane inside ``R`` (least squares,
    :func:`ctem._kernels.stamp.mean_plane`), then replaces the interior by the bowl
    and floor and adds the exterior rim (:func:`ctem._kernels.stamp.form_crater`).

    Parameters
    ----------
    surface : Surface
    x_m, y_m : float
        Crater centre [m] (wrapped into the domain).
    form : CraterForm
    tag_id : ndarray (n, n, L) int32, optional
    tag_baseline_m : ndarray (n, n, L) float32, optional
        Tag layers; the rim uplift is added to the baselines of tagged layers. Both or neither.

    Returns
    -------
    (z0_m, dzdx, dzdy) : tuple of float
        The pre-impact plane used (value at the centre pixel, slopes along x and y).
    """
    n = surface.grid_size
    if 2.0 * form.blend_factor * form.radius_m > surface.side_m:
        raise UserError(
            f"diameter_m: must be <= {surface.side_m / form.blend_factor:g} m on this grid "
            f"(1.5 D within the side; got {form.diameter_m:g})"
        )
    if (tag_id is None) != (tag_baseline_m is None):
        raise UserError("tag_id, tag_baseline_m: give both or neither")
    if tag_id is None:
        tag_id = np.zeros((n, n, 1), dtype=np.int32)
        tag_baseline_m = np.zeros((n, n, 1), dtype=np.float32)
    if tag_id.shape[:2] != (n, n) or tag_baseline_m.shape != tag_id.shape:
        raise UserError(f"tag_id, tag_baseline_m: must have shape ({n}, {n}, L)")
    if tag_id.dtype != np.int32 or tag_baseline_m.dtype != np.float32:
        raise UserError("tag_id, tag_baseline_m: must be int32 and float32")
    x_m = float(surface.wrap_m(x_m))
    y_m = float(surface.wrap_m(y_m))
    plane = _stamp.mean_plane(surface.elevation_m, surface.pixel_size_m, x_m, y_m, form.radius_m)
    _stamp.form_crater(surface.elevation_m, surface.ejecta_thickness_m, tag_id, tag_baseline_m,
                       surface.pixel_size_m, x_m, y_m, form.kernel_record(*plane))
    return tuple(float(v) for v in plane)


__all__ = [
    "DEPTH_TO_DIAMETER", "RIM_TO_DIAMETER", "PIKE_RIM_COEFF_KM", "PIKE_RIM_EXPONENT", "RIM_DROP",
    "RIM_BLEND_FACTOR", "RIM_BLEND_EXPONENT", "RIM_BLEND_EXPONENT_V11", "RIM_CUTOFF_PX", "RIM_HEIGHT_MODELS", "FLOOR_MODELS", "rim_height_m",
    "CraterForm", "crater_dimensions", "form_crater",
]
