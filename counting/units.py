"""Lengths and areas written for a counter: SI prefixes and three significant figures.

Owns the text of every size the plugin shows (messages, cursor readout, guide, size
readout, table, panel), so that a 12 mm crater on a 1.25 mm/px sandbox reads
``12.0 mm`` and not ``0.0 m``. No display code, no file formats: files keep plain
metres (interfaces.md).
"""

from __future__ import annotations

import math

#: SI prefixes offered for lengths, largest first: (factor to metres, unit symbol).
LENGTH_UNITS = ((1e3, "km"), (1.0, "m"), (1e-3, "mm"), (1e-6, "µm"))

#: Area units: (smallest area shown in it [m^2], factor to m^2, symbol), largest first.
AREA_UNITS = ((1e5, 1e6, "km²"), (1e-2, 1.0, "m²"), (0.0, 1e-6, "mm²"))

#: Significant figures of a shown size.
SIGNIFICANT_FIGURES = 3


def _unit_for(magnitude_m):
    for factor, symbol in LENGTH_UNITS:
        if magnitude_m >= factor:
            return factor, symbol
    return LENGTH_UNITS[-1]


def _sig_text(value, sig):
    """`value` with `sig` significant figures, trailing zeros kept (``12.0``, ``0.500``)."""
    if value == 0:
        return "0"
    digits = sig - 1 - int(math.floor(math.log10(abs(value))))
    rounded = round(value, digits)
    # Rounding may carry into a new decade (999.6 -> 1000): recount the digits.
    if rounded != 0 and int(math.floor(math.log10(abs(rounded)))) != sig - 1 - digits:
        digits -= 1
        rounded = round(value, digits)
    return f"{rounded:.{max(digits, 0)}f}"


def format_length(value_m, *, sig=SIGNIFICANT_FIGURES) -> str:
    """A length [m] with an SI prefix (km, m, mm, µm) and `sig` significant figures.

    The prefix is the largest whose unit the value reaches after rounding, so the number
    lies in [1, 1000).

    Examples
    --------
    >>> format_length(0.0125), format_length(3.0), format_length(1234.5), format_length(0.9996)
    ('12.5 mm', '3.00 m', '1.23 km', '1.00 m')
    """
    value_m = float(value_m)
    if not math.isfinite(value_m):
        return f"{value_m} m"
    if value_m == 0.0:
        return "0 m"
    magnitude = abs(value_m)
    factor, symbol = _unit_for(magnitude)
    text = _sig_text(value_m / factor, sig)
    if abs(float(text)) >= 1000.0 and factor < LENGTH_UNITS[0][0]:
        # 999.7 mm rounds to 1000 mm: show it in the next unit up.
        bigger = LENGTH_UNITS[[f for f, _ in LENGTH_UNITS].index(factor) - 1]
        factor, symbol = bigger
        text = _sig_text(value_m / factor, sig)
    return f"{text} {symbol}"


def format_area(value_m2, *, sig=SIGNIFICANT_FIGURES) -> str:
    """An area [m^2] in km² (from 0.1 km²), m² (from 0.01 m²) or mm², `sig` significant figures.

    Examples
    --------
    >>> format_area(1.6384e6), format_area(0.36), format_area(2.5e-3)
    ('1.64 km²', '0.360 m²', '2500 mm²')
    """
    value_m2 = float(value_m2)
    if not math.isfinite(value_m2) or value_m2 <= 0.0:
        return f"{value_m2:g} m²"
    for threshold_m2, factor_m2, symbol in AREA_UNITS:
        if value_m2 >= threshold_m2:
            break
    return f"{_sig_text(value_m2 / factor_m2, sig)} {symbol}"


__all__ = ["LENGTH_UNITS", "AREA_UNITS", "SIGNIFICANT_FIGURES", "format_length", "format_area"]
