"""R-plots and cumulative size-frequency distributions of crater lists.

Owns the binning convention of the Crater Analysis Techniques Working Group (1979)
as fixed by ``../shared/interfaces.md``: bins ``[b1, b2)`` with edges
``1 km * 2^(k/2)`` for integer ``k`` (so also below 1 km), and

    R = D_mean^3 * N / (A * (b2 - b1))                                    [dimensionless]

with ``N`` the craters in the bin, ``A`` the counting area [m^2] and ``D_mean`` the
geometric mean diameter of the craters in the bin (or ``sqrt(b1 * b2)`` with
``bin_centre=True``, as craterstats and the CTEM binned files do; MRF15 Eq. 21
alternative). The cumulative SFD is ``N(>=D) / A`` [1/m^2]. Owns no physics and
draws nothing at import (matplotlib is imported inside the plotting function).

References
----------
Crater Analysis Techniques Working Group (1979). Standard techniques for presentation
and analysis of crater size-frequency data. Icarus 37, 467-474.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pandas as pd

from ctem.errors import UserError
from ctem.io import cell_text, read_csv_table, save_figure

#: The bins are pinned to this diameter [m] (interfaces.md: edges 1 km * 2^(k/2)).
BIN_ANCHOR_M = 1000.0
#: Columns of an R-plot table (``ctem rplot --csv``), in order.
RPLOT_COLUMNS = ("bin_low_m", "bin_high_m", "diameter_mean_m", "n", "n_cumulative", "r")


def bin_index(diameter_m) -> np.ndarray:
    """Index ``k`` of the R-plot bin ``[1 km 2^(k/2), 1 km 2^((k+1)/2))`` of each diameter.

    Exact at the edges: a diameter equal to an edge belongs to the bin it opens.

    Examples
    --------
    >>> bin_index([1000.0, 1414.3, 999.0]).tolist()
    [0, 1, -1]
    """
    d = np.asarray(diameter_m, dtype=float)
    k = np.floor(2.0 * np.log2(d / BIN_ANCHOR_M)).astype(np.int64)
    # floating-point guard at the edges: move k so that edge(k) <= d < edge(k+1)
    k = np.where(d < bin_edge_m(k), k - 1, k)
    k = np.where(d >= bin_edge_m(k + 1), k + 1, k)
    return k


def bin_edge_m(k) -> np.ndarray:
    """Lower edge ``1 km * 2^(k/2)`` of bin ``k`` [m].

    Examples
    --------
    >>> float(bin_edge_m(2))
    2000.0
    """
    return BIN_ANCHOR_M * np.power(2.0, np.asarray(k, dtype=float) / 2.0)


def _check(diameter_m, area_m2):
    d = np.asarray(diameter_m, dtype=float).ravel()
    if not (isinstance(area_m2, (int, float, np.floating)) and np.isfinite(area_m2) and area_m2 > 0):
        raise UserError(f"area_m2: must be > 0 (got {area_m2!r})")
    bad = ~(np.isfinite(d) & (d > 0))
    if bad.any():
        raise UserError(f"diameter_m: must be finite and > 0 (got {d[bad][0]!r})")
    return d


#: Craters binned at a time by :func:`rplot_table`: its temporaries do not grow with the list.
RPLOT_CHUNK = 1 << 18


def rplot_table(diameter_m, area_m2: float, *, bin_centre: bool = False, where=None):
    """R-plot table of a crater list (interfaces.md "R-plot convention").

    Parameters
    ----------
    diameter_m : array_like
        Final crater diameters [m], all > 0.
    area_m2 : float
        Counting area [m^2].
    bin_centre : bool
        Use ``sqrt(b1*b2)`` as the bin diameter instead of the craters' geometric mean.
    where : bool array_like, optional
        Only the craters where it is True (for example the countable ones of a truth
        table), without a copy of the list.

    Returns
    -------
    pandas.DataFrame
        One row per non-empty bin, columns :data:`RPLOT_COLUMNS`: ``bin_low_m``,
        ``bin_high_m`` [m], ``diameter_mean_m`` [m], ``n``, ``n_cumulative`` (craters
        at or above ``bin_low_m``), ``r`` [dimensionless].

    Notes
    -----
    The craters are binned :data:`RPLOT_CHUNK` at a time; the sums of ``ln D`` per bin
    are taken in the list's order (``np.add.at``), as one ``np.bincount`` over the whole
    list takes them, so the table has the same bits for any chunk size.

    Examples
    --------
    One crater of 1.2 km on 1 km^2: ``R = 1200^3 / (1e6 * (1414.2 - 1000))``.

    >>> t = rplot_table([1200.0], 1e6)
    >>> round(float(t["r"][0]), 4)
    4.1718
    """
    d = _check(diameter_m, area_m2)
    sel = None if where is None else np.asarray(where, dtype=bool).ravel()
    if sel is not None and sel.shape != d.shape:
        raise ValueError(f"where: must have one entry per crater ({d.size}), got {sel.size}")
    if d.size == 0 or (sel is not None and not sel.any()):
        return pd.DataFrame({c: np.array([], dtype=float if c not in ("n", "n_cumulative") else int)
                             for c in RPLOT_COLUMNS})
    # the bin range from the extreme diameters (bin_index is monotonic), then counts and
    # sums of ln D by bin, chunk by chunk (no sort: a 6-million-crater run's table in a
    # fraction of a second, in a few MB)
    k0 = int(bin_index(np.min(d, where=sel, initial=np.inf) if sel is not None else d.min()))
    size = int(bin_index(np.max(d, where=sel, initial=0.0) if sel is not None else d.max())) - k0 + 1
    counts = np.zeros(size, dtype=np.int64)
    log_sum = np.zeros(size)
    for a in range(0, d.size, RPLOT_CHUNK):
        part = d[a:a + RPLOT_CHUNK] if sel is None else d[a:a + RPLOT_CHUNK][sel[a:a + RPLOT_CHUNK]]
        offset = bin_index(part) - k0
        counts += np.bincount(offset, minlength=size)
        if not bin_centre:
            np.add.at(log_sum, offset, np.log(part))
    full = np.flatnonzero(counts)
    ks = full + k0
    n = counts[full]
    low = bin_edge_m(ks)
    high = bin_edge_m(ks + 1)
    if bin_centre:
        mean = np.sqrt(low * high)
    else:
        mean = np.exp(log_sum[full] / n)
    n_cum = np.cumsum(n[::-1])[::-1]
    r = mean**3 * n / (area_m2 * (high - low))
    return pd.DataFrame({"bin_low_m": low, "bin_high_m": high, "diameter_mean_m": mean,
                         "n": n, "n_cumulative": n_cum, "r": r})


def cumulative_sfd(diameter_m, area_m2: float):
    """Cumulative size-frequency distribution ``N(>=D)/A``.

    Returns
    -------
    diameter_m : ndarray
        Diameters sorted from largest to smallest [m].
    density_per_m2 : ndarray
        Craters per m^2 at or above each diameter [1/m^2].

    Examples
    --------
    >>> d, n = cumulative_sfd([1.0, 3.0, 2.0], 2.0)
    >>> n.tolist()
    [0.5, 1.0, 1.5]
    """
    d = np.sort(_check(diameter_m, area_m2))[::-1]
    return d, np.arange(1, d.size + 1) / area_m2


def read_crater_list(path) -> np.ndarray:
    """Diameters [m] of a crater CSV with a ``diameter_m`` or a ``Diam_km`` column.

    Raises
    ------
    UserError
        Missing file, no diameter column, or a non-positive / non-numeric diameter.
    """
    path = Path(path)
    table = read_csv_table(path, "catalog")
    if "diameter_m" in table.columns:
        col, factor = "diameter_m", 1.0
    elif "Diam_km" in table.columns:
        col, factor = "Diam_km", 1000.0
    else:
        raise UserError(f"catalog: {path} needs a diameter_m or Diam_km column "
                        f"(has {', '.join(map(str, table.columns))})")
    values = pd.to_numeric(table[col], errors="coerce").to_numpy(float)
    bad = ~(np.isfinite(values) & (values > 0))
    if bad.any():
        row = int(np.flatnonzero(bad)[0])
        raise UserError(f"catalog: {path} column {col} must be a number > 0 (row {row + 1}: "
                        f"{cell_text(table[col].iloc[row])})")
    return values * factor


def plot_rplot(series, path, *, title: str = "", reference=None, bin_centre: bool = False):
    """Save a two-panel PNG: the R-plot (left) and the cumulative SFD (right).

    Parameters
    ----------
    series : dict
        ``label -> (diameter_m, area_m2)``, one curve per crater list (for example
        produced, tracked and countable craters), or ``label -> (table, area_m2)`` with
        the list's :func:`rplot_table` already made (a DataFrame: it is drawn as it is).
    path : str or Path
        PNG to write.
    title : str
        Figure title.
    reference : dict, optional
        ``label -> DataFrame`` of binned reference data with ``diameter_m`` and ``r``
        (and optionally ``n``), drawn as black circles (e.g.
        :func:`ctem.datasets.sinus_medii_binned`); its cumulative SFD is drawn when
        ``n`` and ``area_m2`` (an attribute in ``DataFrame.attrs``) are given.
    bin_centre : bool
        As in :func:`rplot_table`.
    """
    import matplotlib  # heavy, and only where a figure is drawn

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt  # after the backend is chosen

    colours = ["tab:red", "tab:blue", "tab:green", "tab:orange", "tab:purple"]
    fig, (ax_r, ax_c) = plt.subplots(1, 2, figsize=(11, 4.5))
    for i, (label, (diameter_m, area_m2)) in enumerate(series.items()):
        c = colours[i % len(colours)]
        t = diameter_m if isinstance(diameter_m, pd.DataFrame) else rplot_table(diameter_m, area_m2,
                                                                                   bin_centre=bin_centre)
        if len(t):
            # both panels from the binned table: a figure of 6 million craters costs as
            # much as one of a hundred
            err = t["r"] / np.sqrt(t["n"])
            ax_r.errorbar(t["diameter_mean_m"], t["r"], yerr=err, marker="o", ms=4, color=c,
                          label=f"{label} ({int(t['n'].sum())})", capsize=2)
            ax_c.plot(t["bin_low_m"], t["n_cumulative"] / area_m2, marker=".", color=c, label=label)
    for label, table in (reference or {}).items():
        ax_r.plot(table["diameter_m"], table["r"], "ko", mfc="none", label=label)
        area = table.attrs.get("area_m2")
        if area and "n" in table:
            order = np.argsort(table["diameter_m"].to_numpy())[::-1]
            ax_c.plot(table["diameter_m"].to_numpy()[order],
                      np.cumsum(table["n"].to_numpy()[order]) / area, "ko", mfc="none", label=label)
    for ax in (ax_r, ax_c):
        ax.set_xscale("log")
        ax.set_yscale("log")
        ax.set_xlabel("crater diameter D [m]")
        ax.grid(True, which="both", alpha=0.3)
        ax.legend(fontsize=8, loc="lower left")  # a fixed place: "best" searches every point
    ax_r.set_ylabel("R = D^3 dN / (A dD)")
    ax_c.set_ylabel("N(>=D) per m^2 (at the bin edges)")
    ax_r.set_title("R-plot (CATWG 1979)")
    ax_c.set_title("cumulative SFD")
    if title:
        fig.suptitle(title)
    save_figure(fig, path, dpi=110)


__all__ = ["BIN_ANCHOR_M", "RPLOT_COLUMNS", "RPLOT_CHUNK", "bin_index", "bin_edge_m", "rplot_table",
           "cumulative_sfd", "read_crater_list", "plot_rplot"]
