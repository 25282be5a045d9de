"""The countability model: p_d(R_d), p_sigma(R_sigma), the p-score and its threshold.

This module owns the calibrated probability curves of Minton et al. (2015, Section 2.4)
and the countability parameter file of ``../shared/interfaces.md`` that ``ctem fit``
writes and ``ctem run --countability`` reads. It does not measure craters (that is
:mod:`ctem.tally`).

The paper's curves (Eqs. 15 and 16; its Eq. numbering in the tex source labels them
``e:pd`` and ``e:psig``):

* ``p_d(R_d) = c0 + c1 R_d + c2 R_d^2`` between the breakpoints, 0 below ``zero_below``
  and 1 above ``one_above``;
* ``p_sigma(R_sigma) = c0 + c1 R_sigma``, 1 below ``one_below``, 0 above ``zero_above``;
* ``p = min(p_d, p_sigma)``; a crater is countable when ``p >= threshold``.

The paper prints the middle range of Eq. 16 as ``-1.5 < R_sigma < 0.05``, which
contradicts its own outer ranges (``<= -0.93`` and ``>= -0.073``). The line
``-0.0856 - 1.167 R_sigma`` reaches 1 at ``R_sigma = -0.93` and 0 at ``-0.073``, so
those are the breakpoints used (interfaces.md). Every curve is finally clipped to
[0, 1], as the original code did (ctem-as-coded 2.8), so that the curve stays a
probability whatever coefficients a fit produces.
"""

from __future__ import annotations

import math
import typing
from dataclasses import asdict, dataclass, field

import numpy as np

from ctem.errors import UserError
from ctem.io import atomic_write_text
from ctem.schema import check_value, read_toml, suggest


@dataclass(frozen=True, kw_only=True)
class CountabilityParams:
    """Parameters of the countability model (the countability TOML file).

    Attributes
    ----------
    depth_coefficients : tuple of 3 float
        ``(c0, c1, c2)`` of ``p_d = c0 + c1 R_d + c2 R_d^2`` [dimensionless].
    depth_zero_below : float
        ``p_d = 0`` for ``R_d`` at or below this [dimensionless].
    depth_one_above : float
        ``p_d = 1`` for ``R_d`` at or above this [dimensionless].
    shape_coefficients : tuple of 2 float
        ``(c0, c1)`` of ``p_sigma = c0 + c1 R_sigma`` [dimensionless].
    shape_one_below : float
        ``p_sigma = 1`` for ``R_sigma`` at or below this [dimensionless].
    shape_zero_above : float
        ``p_sigma = 0`` for ``R_sigma`` at or above this [dimensionless].
    threshold : float
        A crater is countable when ``p >= threshold`` [dimensionless], in (0, 1].
    source : str
        Where the numbers come from (kept as a comment in the file).
    """

    depth_coefficients: tuple[float, float, float] = (-0.024, 0.209, 0.993)
    depth_zero_below: float = 0.082
    depth_one_above: float = 0.92
    shape_coefficients: tuple[float, float] = (-0.0856, -1.167)
    shape_one_below: float = -0.93
    shape_zero_above: float = -0.073
    threshold: float = 0.5
    source: str = field(default="Minton et al. (2015) Icarus, Eqs. 15-16 (calibrated by a human counter)")

    def __post_init__(self):
        object.__setattr__(self, "depth_coefficients", tuple(float(c) for c in self.depth_coefficients))
        object.__setattr__(self, "shape_coefficients", tuple(float(c) for c in self.shape_coefficients))
        if len(self.depth_coefficients) != 3:
            raise UserError(f"depth_ratio.coefficients: must have 3 numbers (got {len(self.depth_coefficients)})")
        if len(self.shape_coefficients) != 2:
            raise UserError(f"shape_deviation.coefficients: must have 2 numbers (got {len(self.shape_coefficients)})")
        for name in ("depth_zero_below", "depth_one_above", "shape_one_below", "shape_zero_above", "threshold"):
            if not math.isfinite(getattr(self, name)):
                raise UserError(f"{_FILE_NAMES[name]}: must be a finite number (got {getattr(self, name)!r})")
        if not all(math.isfinite(c) for c in self.depth_coefficients + self.shape_coefficients):
            raise UserError("coefficients: must be finite numbers")
        if not self.depth_zero_below < self.depth_one_above:
            raise UserError(
                f"depth_ratio.zero_below: must be < one_above ({self.depth_one_above}) (got {self.depth_zero_below})"
            )
        if not self.shape_one_below < self.shape_zero_above:
            raise UserError(
                f"shape_deviation.one_below: must be < zero_above ({self.shape_zero_above}) (got {self.shape_one_below})"
            )
        if not 0.0 < self.threshold <= 1.0:
            raise UserError(f"score.threshold: must be in (0, 1] (got {self.threshold})")

    def to_toml(self) -> str:
        """Return the parameters as the countability TOML text of interfaces.md."""
        def num(x):
            return repr(float(x))

        lines = [
            f"# Countability parameters. Source: {self.source}",
            "# p_d(R_d) = c0 + c1*R_d + c2*R_d^2, 0 below zero_below, 1 above one_above",
            "[depth_ratio]",
            f"coefficients = [{', '.join(num(c) for c in self.depth_coefficients)}]",
            f"zero_below = {num(self.depth_zero_below)}",
            f"one_above = {num(self.depth_one_above)}",
            "",
            "# p_sigma(R_sigma) = c0 + c1*R_sigma, 1 below one_below, 0 above zero_above",
            "[shape_deviation]",
            f"coefficients = [{', '.join(num(c) for c in self.shape_coefficients)}]",
            f"one_below = {num(self.shape_one_below)}",
            f"zero_above = {num(self.shape_zero_above)}",
            "",
            "# p = min(p_d, p_sigma); countable when p >= threshold",
            "[score]",
            f"threshold = {num(self.threshold)}",
            "",
        ]
        return "\n".join(lines)

    def to_dict(self) -> dict:
        """Return a plain dict of the fields (for JSON reports)."""
        return asdict(self)


#: (file section, key) -> CountabilityParams field: the one map between the file and the class.
_FIELDS = {
    ("depth_ratio", "coefficients"): "depth_coefficients",
    ("depth_ratio", "zero_below"): "depth_zero_below",
    ("depth_ratio", "one_above"): "depth_one_above",
    ("shape_deviation", "coefficients"): "shape_coefficients",
    ("shape_deviation", "one_below"): "shape_one_below",
    ("shape_deviation", "zero_above"): "shape_zero_above",
    ("score", "threshold"): "threshold",
}
#: field -> "section.key", for error messages
_FILE_NAMES = {name: f"{section}.{key}" for (section, key), name in _FIELDS.items()}
#: section -> its allowed keys
_SCHEMA = {section: {k for (s, k) in _FIELDS if s == section} for (section, _) in _FIELDS}

#: The paper's parameters (Eqs. 15-16, threshold 0.5): the engine's default.
PAPER = CountabilityParams()


def parse_countability(data: dict, *, where: str = "countability file") -> CountabilityParams:
    """Build :class:`CountabilityParams` from the parsed TOML of a countability file.

    Missing sections or keys keep the paper's values; unknown ones are errors.

    Raises
    ------
    UserError
        On an unknown section or key, a non-numeric value or an inconsistent breakpoint.
    """
    for section, body in data.items():
        if section not in _SCHEMA:
            raise UserError(f"{where}: unknown section [{section}]{suggest(section, _SCHEMA)}")
        if not isinstance(body, dict):
            raise UserError(f"{where}: [{section}] must be a table")
        for key in body:
            if key not in _SCHEMA[section]:
                raise UserError(f"{where}: unknown key {section}.{key}{suggest(key, _SCHEMA[section])}")
    hints = typing.get_type_hints(CountabilityParams)
    kwargs = {"source": where}
    try:
        for (section, key), field_name in _FIELDS.items():
            if key in data.get(section, {}):  # strict: "123" is no array of numbers, true no number
                kwargs[field_name] = check_value(f"{section}.{key}", data[section][key], hints[field_name])
        return CountabilityParams(**kwargs)
    except UserError as exc:
        raise UserError(f"{where}: {exc}") from None


def load_countability(path) -> CountabilityParams:
    """Read a countability TOML file (the format of interfaces.md).

    Raises
    ------
    UserError
        If the file is missing, is not TOML, or holds bad values.
    """
    return parse_countability(read_toml(path, what="countability file"), where=str(path))


def write_countability(path, params: CountabilityParams) -> None:
    """Write `params` to `path` atomically as countability TOML."""

    atomic_write_text(path, params.to_toml())


def p_depth(r_d, params: CountabilityParams = PAPER):
    """Depth-ratio probability p_d(R_d) (paper Eq. 15), clipped to [0, 1].

    Parameters
    ----------
    r_d : float or array_like
        Depth ratio R_d [dimensionless]. NaN gives NaN.

    Examples
    --------
    >>> float(p_depth(0.05)), float(p_depth(1.0))
    (0.0, 1.0)
    >>> round(float(p_depth(0.5)), 4)
    0.3287
    """
    r = np.asarray(r_d, dtype=float)
    c0, c1, c2 = params.depth_coefficients
    p = np.clip(c0 + c1 * r + c2 * r * r, 0.0, 1.0)
    p = np.where(r <= params.depth_zero_below, 0.0, p)
    p = np.where(r >= params.depth_one_above, 1.0, p)
    return np.where(np.isnan(r), np.nan, p)


def p_shape(r_sigma, params: CountabilityParams = PAPER):
    """Shape-deviation probability p_sigma(R_sigma) (paper Eq. 16), clipped to [0, 1].

    Parameters
    ----------
    r_sigma : float or array_like
        Shape deviation R_sigma = log10(sigma / depth) [dimensionless]; -inf (sigma = 0)
        gives 1, NaN gives NaN.

    Examples
    --------
    >>> float(p_shape(-2.0)), float(p_shape(0.0))
    (1.0, 0.0)
    >>> round(float(p_shape(-0.5)), 4)
    0.4979
    """
    r = np.asarray(r_sigma, dtype=float)
    c0, c1 = params.shape_coefficients
    with np.errstate(invalid="ignore"):
        p = np.clip(c0 + c1 * r, 0.0, 1.0)
    p = np.where(r <= params.shape_one_below, 1.0, p)
    p = np.where(r >= params.shape_zero_above, 0.0, p)
    return np.where(np.isnan(r), np.nan, p)


def p_score(r_d, r_sigma, params: CountabilityParams = PAPER):
    """The p-score ``min(p_d, p_sigma)`` [dimensionless] (paper Section 2.4).

    Examples
    --------
    >>> float(p_score(1.0, -2.0)), float(p_score(0.5, -2.0))
    (1.0, 0.32875)
    """
    return np.minimum(p_depth(r_d, params), p_shape(r_sigma, params))


def is_countable(r_d, r_sigma, params: CountabilityParams = PAPER):
    """True where ``p_score >= params.threshold`` (NaN scores are not countable)."""
    p = p_score(r_d, r_sigma, params)
    with np.errstate(invalid="ignore"):
        return np.asarray(p >= params.threshold)


__all__ = [
    "CountabilityParams", "PAPER", "parse_countability", "load_countability", "write_countability",
    "p_depth", "p_shape", "p_score", "is_countable",
]
