"""Fitting the countability curves p_d(R_d) and p_sigma(R_sigma) to matched counts.

Owns: the fraction of craters counted in bins of R_d and R_sigma (the paper's
Figs. 5b and 6b), the least-squares fits of a quadratic p_d and a linear p_sigma to
those fractions (Minton et al. 2015, Section 2.4, Eqs. 15-16), an unbinned
maximum-likelihood alternative, bootstrap confidence intervals, and the choice of
the countability threshold. Evaluation of the curves and the parameter file belong
to :mod:`ctem.countability`; this module only produces a
:class:`ctem.countability.CountabilityParams`.

Conventions
-----------
* **Parametrisation.** Both curves are fitted in a form that reaches 0 and 1 at its
  breakpoints and is monotone between them, which the paper's Eqs. 15-16 are (to
  rounding). For the depth ratio, with ``t = (R_d - z) / (o - z)``,
  ``p_d = clip((1 - k) t + k t^2, 0, 1)`` with ``-1 <= k <= 1`` (so it rises from 0 at
  ``z = zero_below`` to 1 at ``o = one_above``); expanding in R_d gives the file's
  ``c0 + c1 R_d + c2 R_d^2``. For the shape deviation,
  ``p_sigma = clip((b - R_sigma) / (b - a), 0, 1)``, 1 at ``a = one_below`` and 0 at
  ``b = zero_above``. The paper's Eq. 15 is ``z = 0.082, o = 0.92, k = 0.70``.
* **Binned fit (the paper's method).** Craters are put in bins of R_d (width 0.1)
  and R_sigma (width 0.25) aligned on 0; each curve is fitted by least squares to
  the fraction counted, at the mean value of the craters in each bin, weighting
  each bin by its number of craters (binomial fractions from bins of very
  different sizes are not equally certain). Each curve is fitted to its own
  marginal fraction, as in the paper; this recovers p_d only where p_sigma is not
  the smaller of the two (and vice versa), which holds on real surfaces because
  R_d and R_sigma are correlated, but not when they are independent.
* **Maximum likelihood.** ``p = min(p_d, p_sigma)`` (the p-score) is the probability
  that each crater is counted; the Bernoulli log-likelihood of every crater's
  counted/not counted is maximised over the five curve parameters at once. This
  accounts for the minimum and uses no bins.
* **Bootstrap.** Craters are resampled with replacement and refitted; intervals
  are percentiles (95 % by default) of every coefficient, breakpoint and of the
  curves on a grid.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

from ctem.countability import CountabilityParams, p_depth, p_score, p_shape
from ctem.errors import UserError

#: Bin widths of the paper's Figs. 5b and 6b (Section 2.4) [dimensionless].
DEPTH_BIN_WIDTH = 0.1
SHAPE_BIN_WIDTH = 0.25
#: The paper's countability threshold on the p-score (Section 2.4) [dimensionless].
PAPER_THRESHOLD = 0.5
#: Probabilities are kept in [EPS, 1 - EPS] where a division or logarithm needs it.
_EPS = 1e-6
#: Lapse rate of the likelihood: the probability of being counted is modelled as
#: ``LAPSE + (1 - 2 LAPSE) p``, so that a few outcomes that contradict the curves
#: (a mark matched to the wrong neighbour, a slip of the counter) cannot dominate the
#: fit. This is the standard guard in fitting psychometric functions (Wichmann & Hill
#: 2001, Percept. Psychophys. 63, 1293-1313); 1 % is of the order of the paper's
#: false positives (4 of 744 marks) [dimensionless].
LAPSE = 0.01


@dataclass(frozen=True, kw_only=True)
class BinnedFraction:
    """Fraction of craters counted in bins of one measure.

    Attributes
    ----------
    edges : (k + 1,) ndarray
        Bin edges [dimensionless].
    mean_value : (k,) ndarray
        Mean measure of the craters in each bin (NaN for an empty bin).
    num_total, num_counted : (k,) int ndarray
        Craters in each bin and how many were counted.
    fraction, stderr : (k,) ndarray
        ``num_counted / num_total`` and its binomial standard error
        ``sqrt(f (1 - f) / n)``; NaN for an empty bin.
    """

    edges: np.ndarray
    mean_value: np.ndarray
    num_total: np.ndarray
    num_counted: np.ndarray
    fraction: np.ndarray
    stderr: np.ndarray

    @property
    def centres(self) -> np.ndarray:
        """Bin centres [dimensionless]."""
        return 0.5 * (self.edges[1:] + self.edges[:-1])


def binned_fraction(values, counted, *, bin_width):
    """Fraction counted in bins of `values` of width `bin_width`, aligned on 0.

    Parameters
    ----------
    values : (n,) array_like
        R_d or R_sigma of each crater; must be finite.
    counted : (n,) bool array_like
        Whether each crater was counted.
    bin_width : float
        Width of the bins (0.1 for R_d, 0.25 for R_sigma in the paper).

    Returns
    -------
    BinnedFraction

    Examples
    --------
    >>> b = binned_fraction([0.05, 0.06, 0.15], [True, False, True], bin_width=0.1)
    >>> b.fraction.tolist(), b.num_total.tolist()
    ([0.5, 1.0], [2, 1])
    """
    x = np.asarray(values, float)
    c = np.asarray(counted, bool)
    if x.shape != c.shape:
        raise ValueError("values and counted must have the same shape")
    if len(x) == 0:
        raise UserError("fit: no craters to bin")
    if not np.all(np.isfinite(x)):
        raise ValueError("values must be finite (filter NaN first)")
    lo = math.floor(x.min() / bin_width + 1e-9)
    hi = math.floor(x.max() / bin_width + 1e-9) + 1
    edges = np.arange(lo, hi + 1) * bin_width
    idx = np.clip(np.floor(x / bin_width + 1e-9).astype(int) - lo, 0, len(edges) - 2)
    k = len(edges) - 1
    num_total = np.bincount(idx, minlength=k)
    num_counted = np.bincount(idx, weights=c, minlength=k).astype(int)
    sums = np.bincount(idx, weights=x, minlength=k)
    with np.errstate(invalid="ignore", divide="ignore"):
        frac = num_counted / num_total
        mean_value = sums / num_total
        stderr = np.sqrt(frac * (1 - frac) / num_total)
    return BinnedFraction(edges=edges, mean_value=mean_value, num_total=num_total,
                          num_counted=num_counted, fraction=frac, stderr=stderr)


# ------------------------------------------------------------------ parametrisation
def depth_coefficients(zero_below, one_above, curvature):
    """Coefficients ``(c0, c1, c2)`` of p_d in R_d from its breakpoints and curvature.

    ``p_d = (1 - k) t + k t^2`` with ``t = (R_d - z) / (o - z)`` (module Notes).

    Examples
    --------
    >>> [round(c, 3) for c in depth_coefficients(0.0, 1.0, 1.0)]
    [0.0, 0.0, 1.0]
    """
    z, o, k = float(zero_below), float(one_above), float(curvature)
    s = o - z
    return (-(1 - k) * z / s + k * z * z / (s * s), (1 - k) / s - 2 * k * z / (s * s), k / (s * s))


def shape_coefficients(one_below, zero_above):
    """Coefficients ``(c0, c1)`` of ``p_sigma = (b - R_sigma) / (b - a)``.

    Examples
    --------
    >>> [round(c, 4) for c in shape_coefficients(-0.93, -0.073)]
    [-0.0852, -1.1669]
    """
    a, b = float(one_below), float(zero_above)
    return (b / (b - a), -1.0 / (b - a))


def depth_curve(r_d, zero_below, one_above, curvature):
    """p_d(R_d) of the fitted family (module Notes), in [0, 1] [dimensionless].

    Examples
    --------
    >>> depth_curve([0.0, 0.5, 1.0, 2.0], 0.0, 1.0, 0.0).tolist()
    [0.0, 0.5, 1.0, 1.0]
    """
    t = (np.asarray(r_d, float) - zero_below) / (one_above - zero_below)
    t = np.clip(t, 0.0, 1.0)
    return np.clip((1 - curvature) * t + curvature * t * t, 0.0, 1.0)


def shape_curve(r_sigma, one_below, zero_above):
    """p_sigma(R_sigma) of the fitted family, in [0, 1] [dimensionless].

    Examples
    --------
    >>> shape_curve([-2.0, -0.5, 1.0], -1.0, 0.0).tolist()
    [1.0, 0.5, 0.0]
    """
    return np.clip((zero_above - np.asarray(r_sigma, float)) / (zero_above - one_below), 0.0, 1.0)


def _unpack_depth(theta):
    z, log_s, u = theta
    return z, z + math.exp(min(max(log_s, -12.0), 5.0)), math.tanh(u)


def _unpack_shape(theta):
    a, log_w = theta
    return a, a + math.exp(min(max(log_w, -12.0), 5.0))


def _pack_depth(z, o, k):
    return np.array([z, math.log(max(o - z, 1e-3)), math.atanh(float(np.clip(k, -0.999, 0.999)))])


def _pack_shape(a, b):
    return np.array([a, math.log(max(b - a, 1e-3))])


# ---------------------------------------------------------------------- fitting
def _lsq(model, x, frac, weight, starts):
    from scipy.optimize import least_squares

    best = None
    for theta0 in starts:
        res = least_squares(lambda th: np.sqrt(weight) * (model(x, th) - frac), theta0,
                            method="trf", diff_step=1e-3)
        if best is None or res.cost < best.cost:
            best = res
    return best.x


def fit_depth_binned(binned: BinnedFraction):
    """Least-squares fit of p_d to the fraction counted in bins of R_d (paper Eq. 15).

    Returns
    -------
    zero_below, one_above, curvature : float
        Parameters of the monotone quadratic (module Notes).
    """
    ok = binned.num_total > 0
    x, f, w = binned.mean_value[ok], binned.fraction[ok], binned.num_total[ok].astype(float)
    lo, hi = float(binned.edges[0]), float(binned.edges[-1])
    span = max(hi - lo, 1e-3)
    starts = [_pack_depth(0.082, 0.92, 0.7), _pack_depth(lo, hi, 0.0),
              _pack_depth(lo + 0.25 * span, lo + 0.75 * span, 0.5)]
    theta = _lsq(lambda xx, th: depth_curve(xx, *_unpack_depth(th)), x, f, w, starts)
    return _unpack_depth(theta)


def fit_shape_binned(binned: BinnedFraction):
    """Least-squares fit of the linear p_sigma to the fraction counted in bins of R_sigma
    (paper Eq. 16).

    Returns
    -------
    one_below, zero_above : float
    """
    ok = binned.num_total > 0
    x, f, w = binned.mean_value[ok], binned.fraction[ok], binned.num_total[ok].astype(float)
    lo, hi = float(binned.edges[0]), float(binned.edges[-1])
    span = max(hi - lo, 1e-3)
    starts = [_pack_shape(-0.93, -0.073), _pack_shape(lo, hi),
              _pack_shape(lo + 0.3 * span, lo + 0.7 * span)]
    theta = _lsq(lambda xx, th: shape_curve(xx, *_unpack_shape(th)), x, f, w, starts)
    return _unpack_shape(theta)


def cell_fraction(r_d, r_sigma, counted):
    """Fraction counted in cells of R_d x R_sigma (widths 0.1 x 0.25, aligned on 0).

    Returns
    -------
    mean_r_d, mean_r_sigma, num_total, fraction : ndarray
        Per non-empty cell: the mean measures of its craters, their number and the
        fraction counted.

    Examples
    --------
    >>> _, _, n, f = cell_fraction([0.05, 0.06, 0.5], [-1.0, -0.9, -1.0], [True, False, True])
    >>> n.tolist(), f.tolist()
    ([2, 1], [0.5, 1.0])
    """
    r_d = np.asarray(r_d, float)
    r_sigma = np.asarray(r_sigma, float)
    c = np.asarray(counted, bool)
    i = np.floor(r_d / DEPTH_BIN_WIDTH + 1e-9).astype(np.int64)
    j = np.floor(r_sigma / SHAPE_BIN_WIDTH + 1e-9).astype(np.int64)
    key = (i - i.min()) * (j.max() - j.min() + 1) + (j - j.min())
    _, cell, num = np.unique(key, return_inverse=True, return_counts=True)
    mean_d = np.bincount(cell, weights=r_d) / num
    mean_s = np.bincount(cell, weights=r_sigma) / num
    frac = np.bincount(cell, weights=c) / num
    return mean_d, mean_s, num, frac


def fit_binned(r_d, r_sigma, counted):
    """Least-squares fit of both curves to the fraction counted in R_d x R_sigma cells.

    The paper fits p_d to the fraction counted in bins of R_d alone and p_sigma to
    bins of R_sigma alone (:func:`fit_depth_binned`, :func:`fit_shape_binned`).
    That is exact only where the other curve is 1; here both curves are fitted at
    once to the cells of width 0.1 in R_d and 0.25 in R_sigma (the paper's bin
    widths), with the model ``min(p_d, p_sigma)`` and each cell weighted by its
    number of craters. The 1-D fits provide the first starting point.

    Returns
    -------
    depth : (zero_below, one_above, curvature)
    shape : (one_below, zero_above)
    """
    from scipy.optimize import least_squares

    mean_d, mean_s, num, frac = cell_fraction(r_d, r_sigma, counted)
    w = np.sqrt(num.astype(float))

    def resid(th):
        p = np.minimum(depth_curve(mean_d, *_unpack_depth(th[:3])), shape_curve(mean_s, *_unpack_shape(th[3:])))
        return w * (p - frac)

    d1 = fit_depth_binned(binned_fraction(r_d, counted, bin_width=DEPTH_BIN_WIDTH))
    s1 = fit_shape_binned(binned_fraction(r_sigma, counted, bin_width=SHAPE_BIN_WIDTH))
    lo_d, hi_d = float(np.min(r_d)), float(np.max(r_d))
    lo_s, hi_s = float(np.min(r_sigma)), float(np.max(r_sigma))
    starts = [
        np.concatenate([_pack_depth(*d1), _pack_shape(*s1)]),
        np.concatenate([_pack_depth(0.082, 0.92, 0.7), _pack_shape(-0.93, -0.073)]),
        np.concatenate([_pack_depth(lo_d, hi_d, 0.0), _pack_shape(lo_s, hi_s)]),
    ]
    best = None
    for theta0 in starts:
        res = least_squares(resid, theta0, method="trf", diff_step=1e-3)
        if best is None or res.cost < best.cost:
            best = res
    return _unpack_depth(best.x[:3]), _unpack_shape(best.x[3:])


def log_likelihood(r_d, r_sigma, counted, depth, shape):
    """Bernoulli log-likelihood of the counts under ``p = min(p_d, p_sigma)``.

    Parameters
    ----------
    r_d, r_sigma : (n,) array_like
        Measures of each crater [dimensionless].
    counted : (n,) bool array_like
    depth : (zero_below, one_above, curvature)
    shape : (one_below, zero_above)

    Returns
    -------
    float
        ``sum(c ln q + (1 - c) ln(1 - q))`` with ``q = LAPSE + (1 - 2 LAPSE) p``
        (see :data:`LAPSE`).

    Examples
    --------
    >>> round(log_likelihood([1.0], [-2.0], [True], (0.0, 0.5, 0.0), (-1.0, 0.0)), 6)
    -0.01005
    """
    p = np.minimum(depth_curve(r_d, *depth), shape_curve(r_sigma, *shape))
    p = LAPSE + (1 - 2 * LAPSE) * p
    c = np.asarray(counted, bool)
    return float(np.sum(np.where(c, np.log(p), np.log1p(-p))))


def fit_mle(r_d, r_sigma, counted, *, start_depth, start_shape, only_start=False):
    """Unbinned maximum-likelihood fit of both curves under ``p = min(p_d, p_sigma)``.

    Maximises :func:`log_likelihood` over the five parameters with Nelder-Mead
    (the likelihood has kinks where the clipped curves meet their bounds, so a
    derivative-free method is used), started from `start_depth`, `start_shape`
    (normally the binned fit), from the paper's curves and from curves spanning the
    data, each restarted from its own optimum until it stops improving; the best
    optimum is kept. With `only_start` (the bootstrap, warm-started from the full
    data's optimum) only the first start is used.

    Returns
    -------
    depth : (zero_below, one_above, curvature)
    shape : (one_below, zero_above)
    """
    from scipy.optimize import minimize

    r_d = np.asarray(r_d, float)
    r_sigma = np.asarray(r_sigma, float)
    c = np.asarray(counted, bool)

    def nll(theta):
        return -log_likelihood(r_d, r_sigma, c, _unpack_depth(theta[:3]), _unpack_shape(theta[3:]))

    starts = [np.concatenate([_pack_depth(*start_depth), _pack_shape(*start_shape)]),
              np.concatenate([_pack_depth(0.082, 0.92, 0.7), _pack_shape(-0.93, -0.073)]),
              np.concatenate([_pack_depth(float(r_d.min()), float(r_d.max()), 0.0),
                              _pack_shape(float(r_sigma.min()), float(r_sigma.max()))])]
    if only_start:
        starts = starts[:1]
    best = None
    for theta in starts:
        # Restart from the optimum until it stops improving: Nelder-Mead can stall on the
        # kinks of the clipped curves.
        value = math.inf
        for _ in range(4):
            res = minimize(nll, theta, method="Nelder-Mead",
                           options={"xatol": 1e-4, "fatol": 1e-6, "maxiter": 4000, "adaptive": True})
            theta = res.x
            if res.fun > value - 1e-6:
                break
            value = res.fun
        if best is None or res.fun < best.fun:
            best = res
    theta = best.x
    return _unpack_depth(theta[:3]), _unpack_shape(theta[3:])


def threshold_for_total(p, counted):
    """The threshold on the p-score that makes the number countable equal the number counted.

    With ``k`` craters counted, returns a value between the k-th and (k+1)-th largest
    p-scores, so that exactly ``k`` craters have ``p >= threshold`` (ties aside).

    Examples
    --------
    >>> threshold_for_total([0.9, 0.7, 0.4, 0.1], [True, False, True, False])
    0.55
    """
    p = np.sort(np.asarray(p, float))[::-1]
    k = int(np.sum(np.asarray(counted, bool)))
    if k == 0:
        return 1.0
    if k >= len(p):
        return float(max(p[-1], _EPS))
    return float(np.clip(0.5 * (p[k - 1] + p[k]), _EPS, 1.0))


# ------------------------------------------------------------------- the result
@dataclass(frozen=True, kw_only=True)
class CurveEstimate:
    """One method's fitted curves.

    Attributes
    ----------
    method : str
        ``"binned"`` or ``"mle"``.
    depth : tuple
        ``(zero_below, one_above, curvature)`` of p_d.
    shape : tuple
        ``(one_below, zero_above)`` of p_sigma.
    log_likelihood : float
        Of all fitted craters under ``p = min(p_d, p_sigma)``.
    """

    method: str
    depth: tuple
    shape: tuple
    log_likelihood: float

    @property
    def depth_coefficients(self):
        """``(c0, c1, c2)`` of p_d."""
        return depth_coefficients(*self.depth)

    @property
    def shape_coefficients(self):
        """``(c0, c1)`` of p_sigma."""
        return shape_coefficients(*self.shape)

    def params(self, threshold=PAPER_THRESHOLD, source="ctem fit") -> CountabilityParams:
        """These curves as :class:`ctem.countability.CountabilityParams`."""
        return CountabilityParams(
            depth_coefficients=self.depth_coefficients, depth_zero_below=self.depth[0],
            depth_one_above=self.depth[1], shape_coefficients=self.shape_coefficients,
            shape_one_below=self.shape[0], shape_zero_above=self.shape[1],
            threshold=threshold, source=source)


@dataclass(frozen=True, kw_only=True)
class CountabilityFit:
    """Everything ``ctem fit`` computes.

    Attributes
    ----------
    params : CountabilityParams
        The fitted parameters with the chosen threshold (what the TOML holds).
    method : str
        The method whose curves went into `params`.
    estimates : dict
        ``method -> CurveEstimate`` for every method of :data:`METHODS`, for comparison.
    depth_bins, shape_bins : BinnedFraction
        The fractions counted (paper Figs. 5b, 6b).
    intervals : dict
        Bootstrap percentile intervals ``name -> (low, high)`` of every coefficient
        and breakpoint of the chosen method (``depth_c0`` ... ``shape_zero_above``).
    band_r_d, band_depth_low, band_depth_high : ndarray
        Pointwise bootstrap band of p_d on a grid over the sampled R_d range.
    band_r_sigma, band_shape_low, band_shape_high : ndarray
        Same for p_sigma.
    num_bootstrap : int
        Bootstrap resamples used (0: no intervals).
    confidence : float
        Level of the intervals.
    threshold_paper, threshold_total : float
        0.5, and the value that makes the number countable equal the number counted.
    r_d_range, r_sigma_range : (float, float)
        The sampled ranges (min, max of the fitted craters).
    num_craters, num_counted : int
        Craters fitted and how many were counted.
    method_differences : dict
        ``method -> max |p - p_chosen|`` over the fitted craters: how far each other
        method's p-scores are from the chosen one's [dimensionless].
    """

    params: CountabilityParams
    method: str
    estimates: dict
    depth_bins: BinnedFraction
    shape_bins: BinnedFraction
    intervals: dict = field(default_factory=dict)
    band_r_d: np.ndarray = None
    band_depth_low: np.ndarray = None
    band_depth_high: np.ndarray = None
    band_r_sigma: np.ndarray = None
    band_shape_low: np.ndarray = None
    band_shape_high: np.ndarray = None
    num_bootstrap: int = 0
    confidence: float = 0.95
    threshold_paper: float = PAPER_THRESHOLD
    threshold_total: float = PAPER_THRESHOLD
    r_d_range: tuple = (0.0, 1.0)
    r_sigma_range: tuple = (-2.0, 0.0)
    num_craters: int = 0
    num_counted: int = 0
    method_differences: dict = field(default_factory=dict)

    @property
    def chosen(self) -> CurveEstimate:
        """The estimate of :attr:`method`."""
        return self.estimates[self.method]


METHODS = ("binned", "marginal", "mle")
"""Fitting methods: joint least squares on R_d x R_sigma cells, the paper's two 1-D
least-squares fits, and the unbinned maximum likelihood."""


def _estimate(r_d, r_sigma, counted, method, *, with_all=True, warm=None):
    """Fit with `method` (and, if `with_all`, every other method too); `warm` is an
    estimate to start the maximum likelihood from instead of the binned fit."""
    db = binned_fraction(r_d, counted, bin_width=DEPTH_BIN_WIDTH)
    sb = binned_fraction(r_sigma, counted, bin_width=SHAPE_BIN_WIDTH)
    out = {}

    def est(name, depth, shape):
        out[name] = CurveEstimate(method=name, depth=depth, shape=shape,
                                  log_likelihood=log_likelihood(r_d, r_sigma, counted, depth, shape))

    if with_all or method == "marginal":
        est("marginal", fit_depth_binned(db), fit_shape_binned(sb))
    if with_all or method == "binned" or (method == "mle" and warm is None):
        est("binned", *fit_binned(r_d, r_sigma, counted))
    if with_all or method == "mle":
        start = warm if warm is not None else out["binned"]
        est("mle", *fit_mle(r_d, r_sigma, counted, start_depth=start.depth, start_shape=start.shape,
                            only_start=warm is not None))
    return db, sb, out


def fit_countability(r_d, r_sigma, counted, *, rng, method="binned", num_bootstrap=200,
                     confidence=0.95, threshold="paper", progress=None):
    """Fit p_d and p_sigma to matched counts and choose the threshold.

    Parameters
    ----------
    r_d, r_sigma : (n,) array_like
        Finite measures of the craters (the caller filters NaN and reports them).
    counted : (n,) bool array_like
        Whether a counter's mark was matched to each crater.
    rng : numpy.random.Generator
        For the bootstrap resampling (keyword-only; the only randomness).
    method : {"binned", "marginal", "mle"}
        Which estimate goes into the parameters (all three are computed and compared).
    num_bootstrap : int
        Bootstrap resamples (0 for none).
    confidence : float
        Level of the percentile intervals, in (0, 1).
    threshold : "paper", "total" or float
        The countability threshold: the paper's 0.5, the value that reproduces the
        counted total (:func:`threshold_for_total`), or a number in (0, 1].
    progress : callable, optional
        Called as ``progress(done, total)`` during the bootstrap.

    Returns
    -------
    CountabilityFit

    Raises
    ------
    UserError
        Too few craters (fewer than 10, or none counted, or all counted), a bad
        method, threshold or confidence.
    """
    r_d = np.asarray(r_d, float)
    r_sigma = np.asarray(r_sigma, float)
    counted = np.asarray(counted, bool)
    if method not in METHODS:
        raise UserError(f"method: must be one of {', '.join(METHODS)} (got {method!r})")
    if not 0.0 < confidence < 1.0:
        raise UserError(f"confidence: must be in (0, 1) (got {confidence})")
    if num_bootstrap < 0:
        raise UserError(f"num_bootstrap: must be >= 0 (got {num_bootstrap})")
    if not (np.all(np.isfinite(r_d)) and np.all(np.isfinite(r_sigma))):
        raise UserError("fit: r_d and r_sigma must be finite (NaN rows must be filtered and reported)")
    n = len(r_d)
    if n < 10:
        raise UserError(f"fit: needs at least 10 matched craters with R_d and R_sigma (got {n})")
    if not counted.any() or counted.all():
        raise UserError(f"fit: needs both counted and uncounted craters (counted {int(counted.sum())} of {n})")

    db, sb, estimates = _estimate(r_d, r_sigma, counted, method)
    chosen = estimates[method]
    p_chosen = np.minimum(depth_curve(r_d, *chosen.depth), shape_curve(r_sigma, *chosen.shape))
    t_total = threshold_for_total(p_chosen, counted)
    if threshold == "paper":
        t = PAPER_THRESHOLD
    elif threshold == "total":
        t = t_total
    else:
        try:
            t = float(threshold)
        except (TypeError, ValueError):
            raise UserError(f"threshold: must be paper, total or a number in (0, 1] (got {threshold!r})") from None
        if not 0.0 < t <= 1.0:
            raise UserError(f"threshold: must be in (0, 1] (got {t})")

    r_d_range = (float(r_d.min()), float(r_d.max()))
    r_sigma_range = (float(r_sigma.min()), float(r_sigma.max()))
    grid_d = np.linspace(*r_d_range, 101)
    grid_s = np.linspace(*r_sigma_range, 101)
    intervals, bands = {}, {}
    if num_bootstrap:
        names = ("depth_c0", "depth_c1", "depth_c2", "depth_zero_below", "depth_one_above",
                 "shape_c0", "shape_c1", "shape_one_below", "shape_zero_above")
        samples = np.empty((num_bootstrap, len(names)))
        curves_d = np.empty((num_bootstrap, len(grid_d)))
        curves_s = np.empty((num_bootstrap, len(grid_s)))
        for i in range(num_bootstrap):
            idx = rng.integers(0, n, n)
            est = _estimate(r_d[idx], r_sigma[idx], counted[idx], method, with_all=False,
                            warm=chosen if method == "mle" else None)[2][method]
            samples[i] = [*est.depth_coefficients, est.depth[0], est.depth[1],
                          *est.shape_coefficients, est.shape[0], est.shape[1]]
            curves_d[i] = depth_curve(grid_d, *est.depth)
            curves_s[i] = shape_curve(grid_s, *est.shape)
            if progress is not None:
                progress(i + 1, num_bootstrap)
        q = (100 * (1 - confidence) / 2, 100 * (1 + confidence) / 2)
        for j, name in enumerate(names):
            lo, hi = np.percentile(samples[:, j], q)
            intervals[name] = (float(lo), float(hi))
        bands = {
            "band_depth_low": np.percentile(curves_d, q[0], axis=0),
            "band_depth_high": np.percentile(curves_d, q[1], axis=0),
            "band_shape_low": np.percentile(curves_s, q[0], axis=0),
            "band_shape_high": np.percentile(curves_s, q[1], axis=0),
        }
    p_all = {k: np.minimum(depth_curve(r_d, *e.depth), shape_curve(r_sigma, *e.shape))
             for k, e in estimates.items()}
    source = f"ctem fit, method {method}, {n} craters ({int(counted.sum())} counted)"
    return CountabilityFit(
        params=chosen.params(threshold=t, source=source), method=method, estimates=estimates,
        depth_bins=db, shape_bins=sb, intervals=intervals, band_r_d=grid_d, band_r_sigma=grid_s,
        num_bootstrap=int(num_bootstrap), confidence=confidence, threshold_paper=PAPER_THRESHOLD,
        threshold_total=t_total, r_d_range=r_d_range, r_sigma_range=r_sigma_range, num_craters=n,
        num_counted=int(counted.sum()),
        method_differences={k: float(np.max(np.abs(p - p_all[method]))) for k, p in p_all.items()},
        **bands)


def fit_inputs(matches):
    """Select the rows of a matches table that the fit uses, and account for the rest.

    Used: rows of a tracked crater (``crater_id`` present) that is not erased, is in
    the counted population (``in_range``, when the column exists) and has finite
    ``r_d`` and ``r_sigma``. Every other row is counted by reason, never dropped
    silently.

    Parameters
    ----------
    matches : pandas.DataFrame
        A matches table (interfaces.md columns; the extra ``erased``, ``in_range``
        and ``status`` columns are used when present).

    Returns
    -------
    r_d, r_sigma : ndarray
    counted : bool ndarray
    ignored : dict
        ``reason -> number of rows``: ``false_positive``, ``erased``,
        ``below_smallest_counted``, ``unmeasured`` (NaN R_d or R_sigma).

    Examples
    --------
    >>> import pandas as pd
    >>> m = pd.DataFrame({"crater_id": pd.array([1, 2, pd.NA], dtype="Int64"),
    ...     "r_d": [0.5, float("nan"), float("nan")], "r_sigma": [-1.0, -1.0, float("nan")],
    ...     "counted": [True, False, False]})
    >>> _, _, c, ignored = fit_inputs(m)
    >>> c.tolist(), ignored["false_positive"], ignored["unmeasured"]
    ([True], 1, 1)
    """
    crater = matches["crater_id"].notna().to_numpy()
    erased = matches["erased"].astype(bool).to_numpy() if "erased" in matches else np.zeros(len(matches), bool)
    in_range = matches["in_range"].astype(bool).to_numpy() if "in_range" in matches else np.ones(len(matches), bool)
    r_d = matches["r_d"].to_numpy(float)
    r_sigma = matches["r_sigma"].to_numpy(float)
    finite = np.isfinite(r_d) & np.isfinite(r_sigma)
    ignored = {
        "false_positive": int((~crater).sum()),
        "erased": int((crater & erased).sum()),
        "below_smallest_counted": int((crater & ~erased & ~in_range).sum()),
        "unmeasured": int((crater & ~erased & in_range & ~finite).sum()),
    }
    use = crater & ~erased & in_range & finite
    counted = matches["counted"].astype(bool).to_numpy()
    return r_d[use], r_sigma[use], counted[use], ignored


def curve_error(params: CountabilityParams, reference: CountabilityParams, r_d_range, r_sigma_range,
                num=201):
    """Largest differences between two parameter sets' curves over given ranges.

    Returns
    -------
    depth_error, shape_error : float
        ``max |p_d - p_d_ref|`` over `r_d_range` and ``max |p_sigma - p_sigma_ref|`` over
        `r_sigma_range` [dimensionless].

    Examples
    --------
    >>> from ctem.countability import PAPER
    >>> curve_error(PAPER, PAPER, (0, 1), (-2, 0))
    (0.0, 0.0)
    """
    x = np.linspace(*r_d_range, num)
    s = np.linspace(*r_sigma_range, num)
    return (float(np.max(np.abs(p_depth(x, params) - p_depth(x, reference)))),
            float(np.max(np.abs(p_shape(s, params) - p_shape(s, reference)))))


__all__ = [
    "DEPTH_BIN_WIDTH", "SHAPE_BIN_WIDTH", "PAPER_THRESHOLD", "BinnedFraction", "binned_fraction",
    "depth_coefficients", "shape_coefficients", "depth_curve", "shape_curve", "fit_depth_binned",
    "fit_shape_binned", "cell_fraction", "fit_binned", "METHODS", "log_likelihood", "fit_mle", "threshold_for_total", "CurveEstimate",
    "CountabilityFit", "fit_countability", "fit_inputs", "curve_error", "p_score",
]
