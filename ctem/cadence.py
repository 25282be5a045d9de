"""When a run tallies: the cadence rules of the original code (ctem-as-coded 1.3).

The v1.1 adaptive cadence (:func:`next_tally_after`), the scaling of a cadence with the
grid's area (:func:`area_scaled_cadence`) and the 2024 coverage rule
(:func:`tally_due_by_coverage`). The tally itself is :mod:`ctem.tally`, which re-exports
these names.
"""

from __future__ import annotations

import numpy as np

from ctem.errors import UserError

#: v1.1 ``TALLYSTART``: craters before the first tally with the adaptive cadence.
TALLY_START = 5000
#: v1.1 ``TALLYTARGET``: removed craters per px^2 per tally aimed at by the adaptive cadence.
TALLY_TARGET_PER_PX2 = 1e-4
#: 2024 ``TALLYCOVERAGE``: crater area formed since the last tally, as a grid fraction.
TALLY_COVERAGE = 0.01


def next_tally_after(cadence: int, num_erased: int, grid_size: int, *,
                     target_per_px2: float = TALLY_TARGET_PER_PX2) -> int:
    """The v1.1 adaptive cadence: craters to form before the next tally (ctem-as-coded 1.3).

    If the last tally removed nothing, the cadence doubles; otherwise it becomes
    ``cadence * target / (num_erased / n^2)`` so that the next tally removes about
    ``target * n^2`` craters. Never below 1. The first cadence is :data:`TALLY_START`.

    Examples
    --------
    >>> next_tally_after(5000, 0, 1000), next_tally_after(5000, 200, 1000)
    (10000, 2500)
    """
    if cadence < 1:
        raise UserError(f"cadence: must be >= 1 (got {cadence!r})")
    if num_erased <= 0:
        return 2 * int(cadence)
    return max(1, int(cadence * target_per_px2 / (num_erased / float(grid_size) ** 2)))


def area_scaled_cadence(cadence: int, grid_size: int, reference_grid_size: int | None) -> int:
    """A cadence given in impacts on a ``reference_grid_size``-px grid, for a ``grid_size`` grid.

    ``max(1, round(cadence * (grid_size / reference_grid_size)^2))``: the same number of
    impacts per unit area between tallies on every grid, so that a larger grid needs no
    more tallies for the same cratering. ``reference_grid_size = None``: `cadence` as given.

    Examples
    --------
    >>> area_scaled_cadence(5000, 2000, 500), area_scaled_cadence(5000, 2000, None)
    (80000, 5000)
    """
    if cadence < 1:
        raise UserError(f"cadence: must be >= 1 (got {cadence!r})")
    if reference_grid_size is None:
        return int(cadence)
    if not reference_grid_size >= 1:
        raise UserError(f"tally.cadence_grid_size: must be >= 1 (got {reference_grid_size!r})")
    return max(1, int(round(cadence * (float(grid_size) / float(reference_grid_size)) ** 2)))


def tally_due_by_coverage(area_since_tally_m2: float, grid_area_m2: float, *,
                          coverage: float = TALLY_COVERAGE) -> bool:
    """The 2024 coverage cadence: True once the craters formed since the last tally cover
    ``coverage`` of the grid (sum of ``pi D^2 / 4`` of the new craters; ctem-as-coded 1.3).

    Examples
    --------
    >>> tally_due_by_coverage(9.0e3, 1.0e6), tally_due_by_coverage(1.0e4, 1.0e6)
    (False, True)
    """
    if not 0.0 < coverage:
        raise UserError(f"countability.tally_coverage: must be > 0 (got {coverage!r})")
    return area_since_tally_m2 >= coverage * grid_area_m2


def crater_area_m2(diameter_m) -> np.ndarray:
    """Area of crater disks ``pi D^2 / 4`` [m^2], for :func:`tally_due_by_coverage`."""
    d = np.asarray(diameter_m, dtype=float)
    return np.pi * d * d / 4.0


__all__ = ["next_tally_after", "area_scaled_cadence", "tally_due_by_coverage", "crater_area_m2", "TALLY_START",
           "TALLY_TARGET_PER_PX2", "TALLY_COVERAGE"]
