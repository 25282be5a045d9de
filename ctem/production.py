"""Impactor and crater populations: size-frequency distributions and samplers.

* :class:`PowerLawSFD`: cumulative power law ``N(>D) ~ D^-p`` between bounds;
* :class:`GaultStepPopulation` (:func:`gault_step_population`): the discrete size
  classes of Gault's (1970) sandbox terrains (MRF15 Section 2.4);
* :class:`TabulatedSFD`: a tabulated cumulative SFD, log-log interpolated (the lunar
  production population, the main-belt SFD);
* :func:`expected_impactor_count` / :func:`draw_impactor_count`: the number of
  impactors on a domain from ``N_pf(D_i > 10 km)`` per km^2 (MRF15 Section 3), Poisson drawn;
* :class:`VelocityDistribution`: impact speeds from a tabulated histogram (RMS 18.3
  km/s; MRF15 Section 2.5), optionally shifted to a median of 21 km/s (Section 3.3);
* :func:`sample_impact_angles_deg`: angles from ``P = sin^2(angle)`` (MRF15 Eq. 18).

Every sampler takes a keyword-only ``rng`` (:class:`numpy.random.Generator`);
the same seed gives the same result, bit for bit, on every CPU: the powers, logarithms,
exponentials and angles go through :mod:`ctem.portable` (docs/architecture.md,
"Same bits on every CPU"). Diameters are in metres.
"""

import math
from dataclasses import dataclass, field

import numpy as np

from ctem import datasets, portable
from ctem.errors import UserError
from ctem.portable import decimal_round

#: Reference impactor diameter of ``N_pf`` [m] (MRF15 Section 3: ``N_pf(D_i > 10 km)``).
NPF_REFERENCE_DIAMETER_M = 10e3
#: m^2 per km^2, for ``N_pf`` given per km^2 as in the paper.
M2_PER_KM2 = 1e6
#: Median impact speed of the E-belt runs [m s^-1] (MRF15 Section 3.3).
EBELT_MEDIAN_VELOCITY_M_S = 21e3


def _positive(name, value):
    if not (isinstance(value, (int, float, np.floating, np.integer)) and math.isfinite(value) and value > 0):
        raise UserError(f"{name}: must be > 0 (got {value!r})")
    return float(value)


def _count(name, n):
    if not (isinstance(n, (int, np.integer)) and n >= 0):
        raise UserError(f"{name}: must be an integer >= 0 (got {n!r})")
    return int(n)


@dataclass(frozen=True, kw_only=True)
class PowerLawSFD:
    """Cumulative power law ``N(>D) = C D^-p`` truncated to ``[d_min_m, d_max_m]``.

    For crater or impactor diameters alike. The truncated cumulative fraction
    larger than ``D`` is ``(D^-p - Dmax^-p) / (Dmin^-p - Dmax^-p)``.
    """

    exponent: float
    """Cumulative slope ``p`` > 0 [dimensionless]."""
    d_min_m: float
    """Smallest diameter [m], > 0."""
    d_max_m: float = math.inf
    """Largest diameter [m], > d_min_m (may be infinite)."""

    def __post_init__(self):
        _positive("exponent", self.exponent)
        _positive("d_min_m", self.d_min_m)
        if not self.d_max_m > self.d_min_m:
            raise UserError(f"d_max_m: must be > d_min_m = {self.d_min_m:g} (got {self.d_max_m!r})")

    def fraction_larger(self, diameter_m):
        """Fraction of the population with diameter > `diameter_m` (1 below Dmin, 0 above Dmax)."""
        d = np.clip(np.asarray(diameter_m, dtype=float), self.d_min_m, self.d_max_m)
        p = self.exponent
        top = 0.0 if math.isinf(self.d_max_m) else portable.power(self.d_max_m, -p)
        return (portable.power(d, -p) - top) / (portable.power(self.d_min_m, -p) - top)

    def cdf(self, diameter_m):
        """Cumulative distribution ``P(D <= diameter_m)``."""
        return 1.0 - self.fraction_larger(diameter_m)

    def sample(self, n, *, rng):
        """Draw `n` diameters [m] by inverting :meth:`fraction_larger`."""
        n = _count("n", n)
        u = rng.random(n)
        p = self.exponent
        top = 0.0 if math.isinf(self.d_max_m) else portable.power(self.d_max_m, -p)
        # fraction larger = 1 - u keeps d_min_m reachable and d_max_m excluded
        return portable.power(top + (1.0 - u) * (portable.power(self.d_min_m, -p) - top), -1.0 / p)


#: Gault (1970) sandbox terrains: (k, number of projectile classes, extra large class [m]).
GAULT_TERRAINS = {
    "terra-alta": (6, 6, 0.35),
    "mare-exemplum": (10, 6, None),
    "mare-nostrum": (16, 6, None),
}


@dataclass(frozen=True, kw_only=True)
class GaultStepPopulation:
    """Discrete crater size classes of a Gault (1970)-style step population.

    Each class is about twice the diameter of the next smaller one and ``k`` times
    as numerous as the next larger one (MRF15 Section 2.4).
    """

    name: str
    """Terrain name or ``"k=<k>"``."""
    k: float
    """Number ratio between consecutive classes [dimensionless]."""
    diameters_m: np.ndarray = field(repr=False)
    """Crater diameters of the classes, ascending [m]."""
    relative_numbers: np.ndarray = field(repr=False)
    """Number of craters per class, relative to the largest class (= 1)."""

    @property
    def fractions(self):
        """Probability of each class (sums to 1)."""
        return self.relative_numbers / self.relative_numbers.sum()

    @property
    def equivalent_exponent(self):
        """``p = log(k + 1) / log 2``, the cumulative power law quoted by MRF15 Section 2.4."""
        return float(portable.log(self.k + 1.0) / portable.log(2.0))

    def cumulative_fraction_at_least(self, diameter_m):
        """Fraction of craters with diameter >= `diameter_m`."""
        d = np.asarray(diameter_m, dtype=float)
        cum = np.concatenate([np.cumsum(self.fractions[::-1])[::-1], [0.0]])
        return cum[np.searchsorted(self.diameters_m, d, side="left")]

    def sample(self, n, *, rng):
        """Draw `n` crater diameters [m] from the classes (independent draws)."""
        n = _count("n", n)
        return self.diameters_m[rng.choice(self.diameters_m.size, size=n, p=self.fractions)]


def integer_powers(k, n: int) -> np.ndarray:
    """``[k^(n-1), ..., k^1, k^0]`` by repeated multiplication (exact for an integer `k` while
    below 2^53, and the same bits on every CPU, unlike ``k ** np.arange(...)``, which calls ``pow``)."""
    out = np.ones(int(n))
    for i in range(int(n) - 2, -1, -1):
        out[i] = out[i + 1] * float(k)
    return out


def gault_step_population(name_or_k, *, n_classes=None, d_min_m=5e-3, d_max_m=0.17,
                          extra_class_m=None):
    """Gault (1970) sandbox step population by terrain name or ratio `k`.

    Parameters
    ----------
    name_or_k : {"terra-alta", "mare-exemplum", "mare-nostrum"} or float
        Terra Alta: k = 6 with a seventh 35 cm class; Mare Exemplum: k = 10;
        Mare Nostrum: k = 16 (MRF15 Section 2.4). A number gives that `k`.
    n_classes, d_min_m, d_max_m : int, float, float
        The projectile classes: `n_classes` diameters spaced geometrically from
        `d_min_m` to `d_max_m` (MRF15: six classes, 5 mm to 17 cm, "each about
        twice the next smaller": the ratio is ``34^(1/5) = 2.024``). These classes,
        0.50, 1.01, 2.05, 4.15, 8.40 and 17.0 cm, reproduce the smallest counted
        sizes of MRF15 Table 1 (1.01, 2.05, 4.15, 8.40 cm). Used only with a number
        or to override a named terrain's defaults.
    extra_class_m : float, optional
        An extra largest class [m] (Terra Alta: 0.35 m, made by explosives).

    Returns
    -------
    GaultStepPopulation
    """
    if isinstance(name_or_k, str):
        if name_or_k not in GAULT_TERRAINS:
            raise UserError(f"terrain: must be one of {', '.join(GAULT_TERRAINS)} (got {name_or_k!r})")
        k, default_classes, default_extra = GAULT_TERRAINS[name_or_k]
        name = name_or_k
        n_classes = default_classes if n_classes is None else n_classes
        extra_class_m = extra_class_m if extra_class_m is not None else default_extra
    else:
        k = _positive("k", name_or_k)
        name = f"k={k:g}"
        n_classes = 6 if n_classes is None else n_classes
    if not (isinstance(n_classes, int) and n_classes >= 1):
        raise UserError(f"n_classes: must be an integer >= 1 (got {n_classes!r})")
    _positive("d_min_m", d_min_m)
    if n_classes > 1 and not d_max_m > d_min_m:
        raise UserError(f"d_max_m: must be > d_min_m = {d_min_m:g} (got {d_max_m!r})")
    # rounded to 12 significant digits: the shipped presets hold these values as literals
    # (written before ctem.portable.geomspace; np.geomspace's last bit depended on the CPU)
    diameters = decimal_round(portable.geomspace(d_min_m, d_max_m, n_classes)) if n_classes > 1 \
        else np.array([float(d_min_m)])
    if extra_class_m is not None:
        if not extra_class_m > diameters[-1]:
            raise UserError(f"extra_class_m: must be > {diameters[-1]:g} m (got {extra_class_m!r})")
        diameters = np.append(diameters, float(extra_class_m))
    relative = integer_powers(k, diameters.size)
    return GaultStepPopulation(name=name, k=float(k), diameters_m=diameters, relative_numbers=relative)


@dataclass(frozen=True, kw_only=True)
class TabulatedSFD:
    """A tabulated cumulative size-frequency distribution ``N(>D)``, log-log interpolated.

    The number is in whatever unit the table has (per m^2 per year, whole belt,
    ...). Outside the table the nearest segment's power law is extrapolated.
    """

    diameters_m: np.ndarray = field(repr=False)
    """Diameters [m], strictly increasing."""
    cumulative_number: np.ndarray = field(repr=False)
    """``N(>D)`` at each diameter, strictly decreasing and > 0."""
    name: str = ""

    def __post_init__(self):
        d = np.asarray(self.diameters_m, dtype=float)
        n = np.asarray(self.cumulative_number, dtype=float)
        if d.ndim != 1 or d.shape != n.shape or d.size < 2:
            raise UserError("sfd table: needs two equal-length columns of at least 2 rows")
        if np.any(~(d > 0)) or np.any(np.diff(d) <= 0):
            raise UserError("sfd diameters_m: must be > 0 and strictly increasing")
        if np.any(~(n > 0)) or np.any(np.diff(n) >= 0):
            raise UserError("sfd cumulative_number: must be > 0 and strictly decreasing")
        object.__setattr__(self, "diameters_m", d)
        object.__setattr__(self, "cumulative_number", n)

    def number_larger(self, diameter_m):
        """``N(>D)`` at `diameter_m` [m], interpolated linearly in ``log D`` vs ``log N``."""
        x = portable.log(np.asarray(diameter_m, dtype=float))
        lx, ly = portable.log(self.diameters_m), portable.log(self.cumulative_number)
        i = np.clip(np.searchsorted(lx, x) - 1, 0, lx.size - 2)
        slope = (ly[i + 1] - ly[i]) / (lx[i + 1] - lx[i])
        return portable.exp(ly[i] + slope * (x - lx[i]))

    def diameter_at_number(self, cumulative_number):
        """Inverse of :meth:`number_larger`: the diameter [m] where ``N(>D)`` equals the value."""
        y = portable.log(np.asarray(cumulative_number, dtype=float))
        lx, ly = portable.log(self.diameters_m)[::-1], portable.log(self.cumulative_number)[::-1]
        i = np.clip(np.searchsorted(ly, y) - 1, 0, ly.size - 2)
        slope = (lx[i + 1] - lx[i]) / (ly[i + 1] - ly[i])
        return portable.exp(lx[i] + slope * (y - ly[i]))

    def sample(self, n, *, rng, d_min_m=None, d_max_m=None):
        """Draw `n` diameters [m] between `d_min_m` and `d_max_m` (default: the table's range).

        Inverse CDF: ``N* = N(Dmax) + u (N(Dmin) - N(Dmax))`` with ``u`` uniform,
        then :meth:`diameter_at_number` (ctem-as-coded 2.2, without the
        ``1 + 1e-3 u`` jitter that the Fortran needed for diameters as IDs).
        """
        n = _count("n", n)
        lo = float(self.diameters_m[0] if d_min_m is None else _positive("d_min_m", d_min_m))
        hi = float(self.diameters_m[-1] if d_max_m is None else d_max_m)
        if not hi > lo:
            raise UserError(f"d_max_m: must be > d_min_m = {lo:g} (got {hi!r})")
        n_lo, n_hi = float(self.number_larger(lo)), float(self.number_larger(hi))
        u = rng.random(n)
        return self.diameter_at_number(n_hi + (1.0 - u) * (n_lo - n_hi))


def lunar_production_sfd():
    """The lunar impactor production population (``MintonLunarProduction.dat``).

    ``N(>D_i)`` per m^2 per year (see ``datasets/PROVENANCE.md``).
    """
    t = datasets.lunar_production()
    return TabulatedSFD(diameters_m=t["impactor_diameter_m"].to_numpy(),
                        cumulative_number=t["cumulative_number_per_m2_yr"].to_numpy(),
                        name="lunar production (per m^2 per yr)")


def main_belt_sfd():
    """Main-belt asteroid SFD of Marchi et al. (2014): ``N(>D)`` for the whole belt."""
    t = datasets.marchi2014_sfd()
    return TabulatedSFD(diameters_m=t["asteroid_diameter_m"].to_numpy(),
                        cumulative_number=t["cumulative_number"].to_numpy(),
                        name="main belt (Marchi et al. 2014)")


def expected_impactor_count(npf_per_km2, area_m2, sfd, *, d_min_m,
                            reference_diameter_m=NPF_REFERENCE_DIAMETER_M):
    """Expected number of impactors larger than `d_min_m` on a domain.

    MRF15 Section 3 sets the bombardment by ``N_pf(D_i > 10 km)``, the expected
    number of impactors larger than 10 km per km^2. The count above `d_min_m` is
    ``N_pf * A_km2 * N(>d_min) / N(>10 km)`` with ``A_km2 = area_m2 / 1e6``
    (the SFD only supplies the shape; its normalisation cancels).

    Parameters
    ----------
    npf_per_km2 : float
        ``N_pf(D_i > reference)`` [km^-2], >= 0.
    area_m2 : float
        Domain area [m^2], > 0.
    sfd : PowerLawSFD or TabulatedSFD
        Shape of the impactor SFD.
    d_min_m : float
        Smallest impactor drawn [m].
    """
    if not (math.isfinite(npf_per_km2) and npf_per_km2 >= 0):
        raise UserError(f"npf_per_km2: must be >= 0 (got {npf_per_km2!r})")
    _positive("area_m2", area_m2)
    _positive("d_min_m", d_min_m)
    n_of = sfd.number_larger if hasattr(sfd, "number_larger") else sfd.fraction_larger
    ref = float(n_of(reference_diameter_m))
    if not ref > 0:
        raise UserError(f"reference_diameter_m: the SFD has no impactors above {reference_diameter_m:g} m")
    return npf_per_km2 * (area_m2 / M2_PER_KM2) * float(n_of(d_min_m)) / ref


def draw_impactor_count(npf_per_km2, area_m2, sfd, *, d_min_m, rng,
                        reference_diameter_m=NPF_REFERENCE_DIAMETER_M):
    """Poisson draw of the actual number of impactors (mean: :func:`expected_impactor_count`)."""
    mean = expected_impactor_count(npf_per_km2, area_m2, sfd, d_min_m=d_min_m,
                                   reference_diameter_m=reference_diameter_m)
    return int(rng.poisson(mean))


@dataclass(frozen=True, kw_only=True)
class VelocityDistribution:
    """Impact speeds from a tabulated histogram.

    Each table speed ``v_k`` is the centre of a bin of width ``Δv`` (the table
    spacing) holding weight ``w_k``; speeds are uniform inside a bin, so the CDF
    is piecewise linear through ``(v_k + Δv/2, F_k)``. With the shipped main-belt
    table this gives an RMS of 18.35 km/s, the paper's 18.3 km/s (MRF15 Sec. 2.5).
    (The Fortran interpolated linearly through ``(v_k, F_k)`` starting at the first
    bin, which lowers the RMS to 17.9 km/s; ctem-as-coded 2.2.)
    """

    velocity_m_s: np.ndarray = field(repr=False)
    """Bin centres [m s^-1], equally spaced and increasing."""
    weight: np.ndarray = field(repr=False)
    """Histogram weights (any normalisation), >= 0."""
    shift_m_s: float = 0.0
    """Added to every speed [m s^-1] (see :meth:`with_median`)."""

    def __post_init__(self):
        v = np.asarray(self.velocity_m_s, dtype=float)
        w = np.asarray(self.weight, dtype=float)
        if v.ndim != 1 or v.shape != w.shape or v.size < 2:
            raise UserError("velocity table: needs two equal-length columns of at least 2 rows")
        if np.any(np.diff(v) <= 0) or not np.allclose(np.diff(v), v[1] - v[0], rtol=1e-9):
            raise UserError("velocity table: velocity_m_s must be equally spaced and increasing")
        if np.any(w < 0) or not w.sum() > 0:
            raise UserError("velocity table: weights must be >= 0 with a positive sum")
        if not v[0] - (v[1] - v[0]) / 2 + self.shift_m_s > 0:
            raise UserError(f"velocity shift_m_s: gives speeds <= 0 (got {self.shift_m_s!r})")
        object.__setattr__(self, "velocity_m_s", v)
        object.__setattr__(self, "weight", w)

    @classmethod
    def from_table(cls, table=None, *, median_m_s=None):
        """From a DataFrame with ``velocity_m_s`` and ``weight`` (default: the shipped table)."""
        if table is None:
            table = datasets.impactor_velocities()
        dist = cls(velocity_m_s=table["velocity_m_s"].to_numpy(), weight=table["weight"].to_numpy())
        return dist if median_m_s is None else dist.with_median(median_m_s)

    def _knots(self):
        dv = self.velocity_m_s[1] - self.velocity_m_s[0]
        edges = np.concatenate([[self.velocity_m_s[0] - dv / 2], self.velocity_m_s + dv / 2])
        cdf = np.concatenate([[0.0], np.cumsum(self.weight) / self.weight.sum()])
        keep = np.concatenate([[True], np.diff(cdf) > 0])  # drop empty bins (flat CDF)
        return edges[keep] + self.shift_m_s, cdf[keep]

    def cdf(self, velocity_m_s):
        """``P(v <= velocity_m_s)``."""
        edges, cdf = self._knots()
        return np.interp(np.asarray(velocity_m_s, dtype=float), edges, cdf)

    def quantile_m_s(self, probability):
        """Speed [m s^-1] below which a fraction `probability` of impacts lie."""
        edges, cdf = self._knots()
        return np.interp(np.asarray(probability, dtype=float), cdf, edges)

    @property
    def median_m_s(self):
        """Median speed [m s^-1]."""
        return float(self.quantile_m_s(0.5))

    @property
    def rms_m_s(self):
        """Root-mean-square speed [m s^-1] (uniform within each bin)."""
        dv = self.velocity_m_s[1] - self.velocity_m_s[0]
        v = self.velocity_m_s + self.shift_m_s
        return float(np.sqrt(np.sum(self.weight * (v**2 + dv**2 / 12.0)) / self.weight.sum()))

    def with_median(self, median_m_s=EBELT_MEDIAN_VELOCITY_M_S):
        """The same distribution shifted by a constant so that its median is `median_m_s`.

        MRF15 Section 3.3 (E-belt runs) used "a median velocity of 21 km/s instead of
        the 18.3 km/s"; the paper does not say how the distribution was changed, so
        a constant shift (shape kept) is used and documented here.
        """
        _positive("median_m_s", median_m_s)
        base = VelocityDistribution(velocity_m_s=self.velocity_m_s, weight=self.weight)
        return VelocityDistribution(velocity_m_s=self.velocity_m_s, weight=self.weight,
                                    shift_m_s=median_m_s - base.median_m_s)

    def sample(self, n, *, rng):
        """Draw `n` impact speeds [m s^-1] by inverting the piecewise-linear CDF."""
        n = _count("n", n)
        return self.quantile_m_s(rng.random(n))


def impact_angle_cdf(angle_deg):
    """``P(angle' <= angle) = sin^2(angle)`` (MRF15 Eq. 18; Pierazzo & Melosh 2000)."""
    s = portable.sin(np.radians(np.asarray(angle_deg, dtype=float)))
    return s * s


def sample_impact_angles_deg(n, *, rng):
    """Draw `n` impact angles from the horizontal [deg], ``angle = asin(sqrt(u))`` (MRF15 Eq. 18).

    The density ``dP = sin(2 angle) d angle`` peaks at 45 degrees.
    """
    n = _count("n", n)
    # 1 - u lies in (0, 1], so the angle lies in (0, 90] as the scaling requires
    return np.degrees(portable.arcsin(np.sqrt(1.0 - rng.random(n))))


__all__ = [
    "NPF_REFERENCE_DIAMETER_M", "M2_PER_KM2", "EBELT_MEDIAN_VELOCITY_M_S", "PowerLawSFD",
    "GAULT_TERRAINS", "GaultStepPopulation", "gault_step_population", "TabulatedSFD",
    "lunar_production_sfd", "main_belt_sfd", "expected_impactor_count", "draw_impactor_count",
    "VelocityDistribution", "impact_angle_cdf", "sample_impact_angles_deg", "integer_powers",
]
