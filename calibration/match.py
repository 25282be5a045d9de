"""Matching a counter's marks to the craters the engine formed.

Owns: the one-to-one assignment of marks to tracked craters under the tolerances of
Minton et al. (2015, Section 2.4), per surface and per counter; the Table-1-like
summary of each (surface, counter); the agreement between counters. It owns no
countability physics (that is :mod:`calibration.curves`) and reads no files itself
beyond what :func:`load_surface` delegates to :mod:`ctem.io`.

Conventions
-----------
* Tolerances are fractions of the **true** crater diameter, as in the paper: a mark
  may match a crater when its centre lies within ``position_tolerance * D_true``
  (minimum-image distance on the periodic grid) and its diameter ``D_mark`` obeys
  ``D_true / diameter_factor <= D_mark <= diameter_factor * D_true``. The paper's
  values are 0.3 and sqrt(2) (the width of an R-plot bin). They are dimensionless,
  so they do not depend on resolution: pixel tolerances suit quantities that depend
  on resolution, such as detection curves, not these relative ones.
* Both bounds are inclusive (a mark exactly at a tolerance matches).
* **Assignment and tie-break rule.** Among all one-to-one assignments that respect
  both tolerances, the one with the **most matched pairs** is chosen; among those,
  the one with the smallest summed cost
  ``offset / (tol * D_true) + |ln(D_mark / D_true)| / ln(factor) + 2 * erased``,
  i.e. closer and better-sized pairs win, and a crater whose tags were erased is
  taken only when no live crater is available. This is solved exactly with
  :func:`scipy.optimize.linear_sum_assignment` (not greedily) on each connected
  group of candidate pairs; remaining exact ties go to the lower crater row.
* A mark matched to an *erased* crater (its tags were removed by cookie cutting or
  an earlier tally, so the engine no longer tracks it as a crater) is reported
  apart (``status = "erased_match"``): it is neither a false positive nor evidence
  about countability, and the fit ignores it.
* Rows of the matches table: one per tracked crater and one per unmatched mark
  (interfaces.md "Matches"), per counter. Extra columns after the contract's:
  ``counter``, ``erased``, ``status`` (``matched``, ``missed``, ``erased_match``,
  ``erased``, ``false_positive``), ``in_range`` (the crater is at or above the
  smallest counted diameter of that surface and counter, Table 1's population),
  ``mark_x_m``, ``mark_y_m``.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from ctem.catalog import CLASS_COLUMN, CRATER_CLASSES, MATCHES_COLUMNS
from ctem.errors import UserError
from ctem.io import SurfaceMeta, read_surface_json, read_truth
from ctem.surface import minimum_image_m

#: The paper's tolerances (Minton et al. 2015, Section 2.4).
PAPER_POSITION_TOLERANCE = 0.3
"""Centre offset allowed, as a fraction of the true diameter [dimensionless]."""
PAPER_DIAMETER_FACTOR = math.sqrt(2.0)
"""Allowed ratio between reported and true diameter, either way [dimensionless]."""

#: Extra columns of the matches table, after interfaces.md's.
EXTRA_COLUMNS = ("counter", "erased", "status", "in_range", "mark_x_m", "mark_y_m")


@dataclass(frozen=True, kw_only=True)
class Surface:
    """What matching needs to know about one engine run: its truth and its surface.

    Attributes
    ----------
    truth : pandas.DataFrame
        The run's ``truth.csv`` (interfaces.md columns).
    meta : ctem.io.SurfaceMeta
        The run's ``surface.json`` (id, pixel size, shape, periodicity, smallest counted
        size); its geometry is read through the properties below.
    """

    truth: object
    meta: SurfaceMeta

    @property
    def surface_id(self) -> str:
        """The ``surface_id`` of ``surface.json`` (counts refer to it)."""
        return self.meta.surface_id

    @property
    def pixel_size_m(self) -> float:
        return self.meta.pixel_size_m

    @property
    def shape(self) -> tuple:
        """``(n_rows, n_cols)`` of the grid."""
        return self.meta.shape

    @property
    def periodic(self) -> bool:
        return self.meta.periodic

    @property
    def smallest_counted_diameter_m(self):
        return self.meta.smallest_counted_diameter_m

    @property
    def side_m(self) -> tuple[float, float]:
        """Domain size ``(x_side_m, y_side_m)`` [m]: columns and rows times the pixel size."""
        return self.meta.side_m


def load_surface(run_dir) -> Surface:
    """Read an engine run directory (``truth.csv`` + ``surface.json``) for matching.

    Parameters
    ----------
    run_dir : path
        A complete run directory written by ``ctem run`` or ``ctem sandbox``.

    Raises
    ------
    UserError
        If either file is missing or invalid, or the run is incomplete (the message names it).
    """
    run_dir = Path(run_dir)
    if not run_dir.is_dir():
        raise UserError(f"run_dir: {run_dir} is not a run directory")
    meta = read_surface_json(run_dir / "surface.json")
    return Surface(truth=read_truth(run_dir), meta=meta)


def periodic_offset_m(x1_m, y1_m, x2_m, y2_m, side_m, *, periodic=True):
    """Minimum-image distance between points on a doubly periodic domain [m].

    Parameters
    ----------
    x1_m, y1_m, x2_m, y2_m : float or array_like
        Positions [m]; broadcast against each other.
    side_m : (float, float)
        Domain size along x and y [m].
    periodic : bool
        If False, the plain Euclidean distance.

    Returns
    -------
    offset_m : ndarray
        Distance [m].

    Examples
    --------
    >>> float(periodic_offset_m(0.5, 0.0, 99.5, 0.0, (100.0, 100.0)))
    1.0
    """
    dx = np.asarray(x1_m, float) - np.asarray(x2_m, float)
    dy = np.asarray(y1_m, float) - np.asarray(y2_m, float)
    if periodic:
        dx, dy = minimum_image_m(dx, side_m[0]), minimum_image_m(dy, side_m[1])
    return np.hypot(dx, dy)


def check_tolerances(position_tolerance: float, diameter_factor: float) -> None:
    """Raise :class:`UserError` unless ``0 < position_tolerance <= 2`` and ``1 < diameter_factor <= 4``."""
    if not (math.isfinite(position_tolerance) and 0.0 < position_tolerance <= 2.0):
        raise UserError(f"position_tolerance: must be in (0, 2] (got {position_tolerance})")
    if not (math.isfinite(diameter_factor) and 1.0 < diameter_factor <= 4.0):
        raise UserError(f"diameter_factor: must be in (1, 4] (got {diameter_factor})")


def assign_marks(
    crater_xy_m, crater_diameter_m, mark_xy_m, mark_diameter_m, side_m, *,
    crater_erased=None, position_tolerance=PAPER_POSITION_TOLERANCE,
    diameter_factor=PAPER_DIAMETER_FACTOR, periodic=True,
):
    """Optimal one-to-one assignment of marks to craters under both tolerances.

    Parameters
    ----------
    crater_xy_m : (n, 2) array_like
        True crater centres ``(x_m, y_m)`` [m].
    crater_diameter_m : (n,) array_like
        True final diameters [m].
    mark_xy_m : (m, 2) array_like
        Mark centres [m].
    mark_diameter_m : (m,) array_like
        Marked diameters [m].
    side_m : (float, float)
        Domain size along x and y [m] (for the periodic distance).
    crater_erased : (n,) bool array_like, optional
        Craters whose tags were erased; used only as a last resort (module Notes).
    position_tolerance : float
        Allowed centre offset as a fraction of the true diameter [dimensionless].
    diameter_factor : float
        Allowed diameter ratio either way [dimensionless], > 1.
    periodic : bool
        Use minimum-image distances.

    Returns
    -------
    mark_of_crater : (n,) int64 ndarray
        Index of the mark matched to each crater, -1 if none.
    offset_m : (n,) float64 ndarray
        Centre offset of each matched pair [m]; NaN where unmatched.

    Notes
    -----
    The assignment maximises the number of pairs first, then minimises the summed
    cost of the module Notes: feasible pairs get cost ``c - K`` with
    ``K = 4 (min(n, m) + 1) + 1`` and ``0 <= c <= 4``, so any assignment with one more
    pair has a lower total. Candidate pairs are found with a periodic k-d tree
    (``scipy.spatial.cKDTree`` with ``boxsize``) within ``tol * factor * D_mark``,
    which bounds ``tol * D_true``; each connected group is solved exactly with
    ``linear_sum_assignment``.

    Examples
    --------
    >>> m, off = assign_marks([[10.0, 10.0]], [4.0], [[10.5, 10.0]], [4.2], (100.0, 100.0))
    >>> int(m[0]), float(off[0])
    (0, 0.5)
    """
    from scipy.optimize import linear_sum_assignment
    from scipy.sparse import coo_matrix
    from scipy.sparse.csgraph import connected_components
    from scipy.spatial import cKDTree

    check_tolerances(position_tolerance, diameter_factor)
    cxy = np.asarray(crater_xy_m, float).reshape(-1, 2)
    cd = np.asarray(crater_diameter_m, float).reshape(-1)
    mxy = np.asarray(mark_xy_m, float).reshape(-1, 2)
    md = np.asarray(mark_diameter_m, float).reshape(-1)
    n, m = len(cd), len(md)
    erased = np.zeros(n, bool) if crater_erased is None else np.asarray(crater_erased, bool)
    mark_of_crater = np.full(n, -1, np.int64)
    offset_out = np.full(n, np.nan)
    if n == 0 or m == 0:
        return mark_of_crater, offset_out

    # Candidate pairs: offset <= tol * D_true <= tol * factor * D_mark.
    if periodic:
        box = np.array(side_m, float)
        tree = cKDTree(np.mod(cxy, box), boxsize=box)
        query_xy = np.mod(mxy, box)
    else:
        tree = cKDTree(cxy)
        query_xy = mxy
    reach = position_tolerance * diameter_factor * md * (1 + 1e-9)
    rows, cols = [], []
    for j, neighbours in enumerate(tree.query_ball_point(query_xy, reach)):
        rows.extend(neighbours)
        cols.extend([j] * len(neighbours))
    if not rows:
        return mark_of_crater, offset_out
    ci = np.asarray(rows, np.int64)
    mj = np.asarray(cols, np.int64)
    off = periodic_offset_m(cxy[ci, 0], cxy[ci, 1], mxy[mj, 0], mxy[mj, 1], side_m, periodic=periodic)
    ratio = md[mj] / cd[ci]
    # A relative slack of 1e-12 keeps pairs exactly at a tolerance (inclusive bounds).
    ok = (off <= position_tolerance * cd[ci] * (1 + 1e-12)) & \
         (ratio <= diameter_factor * (1 + 1e-12)) & (ratio >= (1 - 1e-12) / diameter_factor)
    ci, mj, off, ratio = ci[ok], mj[ok], off[ok], ratio[ok]
    if len(ci) == 0:
        return mark_of_crater, offset_out
    cost = (np.minimum(off / (position_tolerance * cd[ci]), 1.0)
            + np.minimum(np.abs(np.log(ratio)) / math.log(diameter_factor), 1.0)
            + 2.0 * erased[ci])

    # Connected groups of the bipartite candidate graph: nodes 0..n-1 craters, n.. marks.
    graph = coo_matrix((np.ones(len(ci)), (ci, n + mj)), shape=(n + m, n + m))
    _, label = connected_components(graph, directed=False)
    group = label[ci]
    order = np.argsort(group, kind="stable")
    splits = np.flatnonzero(np.diff(group[order])) + 1
    for idx in np.split(order, splits):
        uc, c_local = np.unique(ci[idx], return_inverse=True)
        um, m_local = np.unique(mj[idx], return_inverse=True)
        big = 4.0 * (min(len(uc), len(um)) + 1) + 1.0
        mat = np.zeros((len(uc), len(um)))
        mat[c_local, m_local] = cost[idx] - big
        r, c = linear_sum_assignment(mat)
        take = mat[r, c] < 0.0
        mark_of_crater[uc[r[take]]] = um[c[take]]
    matched = mark_of_crater >= 0
    offset_out[matched] = periodic_offset_m(
        cxy[matched, 0], cxy[matched, 1], mxy[mark_of_crater[matched], 0],
        mxy[mark_of_crater[matched], 1], side_m, periodic=periodic)
    return mark_of_crater, offset_out


def check_counts_plausible(counts, surface: Surface, *, where: str = "counts") -> None:
    """Refuse marks whose units are evidently wrong for `surface`.

    Raises :class:`UserError` when every diameter is below one pixel (the usual sign
    of kilometres or of a wrong pixel size), when any diameter exceeds the domain
    side, or when positions lie more than one domain side outside ``[0, side)``
    (pixels mistaken for metres). Positions inside that band are wrapped.
    """
    d = counts["diameter_m"].to_numpy(float)
    side = max(surface.side_m)
    if len(d) and np.all(d < surface.pixel_size_m):
        raise UserError(
            f"{where}: diameter_m of surface {surface.surface_id} are all below one pixel "
            f"({surface.pixel_size_m:g} m; largest {d.max():g}); they look like km or a wrong unit, "
            "diameters must be in metres")
    if len(d) and d.max() > side:
        raise UserError(
            f"{where}: diameter_m must be <= the domain side {side:g} m of surface "
            f"{surface.surface_id} (got {d.max():g}); are the values in the right unit?")
    for col, s in (("x_m", surface.side_m[0]), ("y_m", surface.side_m[1])):
        v = counts[col].to_numpy(float)
        if len(v) and (v.min() < -s or v.max() >= 2 * s):
            raise UserError(
                f"{where}: {col} must lie within [0, {s:g}) m on surface {surface.surface_id} "
                f"(got {v.min():g} to {v.max():g}); are the values pixels or km?")


def match_surface(
    surface: Surface, counts, *, position_tolerance=PAPER_POSITION_TOLERANCE,
    diameter_factor=PAPER_DIAMETER_FACTOR, min_diameter_m=None,
):
    """Match the marks of each counter on one surface against its truth.

    Parameters
    ----------
    surface : Surface
        Truth and geometry (see :func:`load_surface`).
    counts : pandas.DataFrame
        Counts rows of this surface (interfaces.md "Counts"); several counters allowed.
    position_tolerance, diameter_factor : float
        Tolerances (module Notes).
    min_diameter_m : float, optional
        Lower diameter bound of the population that was counted (Table 1's "smallest
        counted crater"). Default: ``smallest_counted_diameter_m`` of ``surface.json``
        if present, otherwise the smallest true diameter this counter matched.

    Returns
    -------
    matches : pandas.DataFrame
        interfaces.md "Matches" columns followed by :data:`EXTRA_COLUMNS`.
    """
    import pandas as pd

    truth = surface.truth
    check_counts_plausible(counts, surface)
    cxy = truth[["x_m", "y_m"]].to_numpy(float)
    cd = truth["diameter_m"].to_numpy(float)
    erased = truth["erased"].to_numpy(bool)
    frames = []
    counters = sorted(counts["counter"].astype(str).unique()) if len(counts) else []
    for counter in counters:
        marks = counts[counts["counter"].astype(str) == counter].reset_index(drop=True)
        mxy = marks[["x_m", "y_m"]].to_numpy(float)
        md = marks["diameter_m"].to_numpy(float)
        mark_of_crater, offset_m = assign_marks(
            cxy, cd, mxy, md, surface.side_m, crater_erased=erased,
            position_tolerance=position_tolerance, diameter_factor=diameter_factor,
            periodic=surface.periodic)
        counted = mark_of_crater >= 0
        if min_diameter_m is not None:
            dmin = float(min_diameter_m)
        elif surface.smallest_counted_diameter_m is not None:
            dmin = float(surface.smallest_counted_diameter_m)
        elif (counted & ~erased).any():
            dmin = float(cd[counted & ~erased].min())
        else:
            dmin = math.inf
        safe = np.where(counted, mark_of_crater, 0)
        status = np.where(counted, np.where(erased, "erased_match", "matched"),
                          np.where(erased, "erased", "missed"))
        crater_rows = pd.DataFrame({
            "surface_id": surface.surface_id,
            "crater_id": pd.array(truth["crater_id"].to_numpy(np.int64), dtype="Int64"),
            "mark_id": pd.array(np.where(counted, marks["mark_id"].to_numpy()[safe] if len(marks) else 0, 0),
                                dtype="Int64"),
            "diameter_m": cd,
            "mark_diameter_m": np.where(counted, md[safe] if len(md) else np.nan, np.nan),
            "offset_m": offset_m,
            "r_d": truth["r_d"].to_numpy(float),
            "r_sigma": truth["r_sigma"].to_numpy(float),
            "p_score": truth["p_score"].to_numpy(float),
            "counted": counted & ~erased,
            "counter": counter,
            "erased": erased,
            "status": status,
            "in_range": cd >= dmin * (1 - 1e-12),
            "mark_x_m": np.where(counted, mxy[safe, 0] if len(md) else np.nan, np.nan),
            "mark_y_m": np.where(counted, mxy[safe, 1] if len(md) else np.nan, np.nan),
        })
        crater_rows.loc[~counted, "mark_id"] = pd.NA
        used = np.zeros(len(marks), bool)
        used[mark_of_crater[counted]] = True
        fp = marks[~used]
        fp_rows = pd.DataFrame({
            "surface_id": surface.surface_id,
            "crater_id": pd.array([pd.NA] * len(fp), dtype="Int64"),
            "mark_id": pd.array(fp["mark_id"].to_numpy(np.int64), dtype="Int64"),
            "diameter_m": np.nan,
            "mark_diameter_m": fp["diameter_m"].to_numpy(float),
            "offset_m": np.nan, "r_d": np.nan, "r_sigma": np.nan, "p_score": np.nan,
            "counted": False, "counter": counter, "erased": False,
            "status": "false_positive", "in_range": fp["diameter_m"].to_numpy(float) >= dmin / diameter_factor,
            "mark_x_m": fp["x_m"].to_numpy(float), "mark_y_m": fp["y_m"].to_numpy(float),
        })
        frames.append(crater_rows)
        if len(fp_rows):
            frames.append(fp_rows)
    if not frames:
        return empty_matches()
    out = pd.concat(frames, ignore_index=True)
    return out[list(MATCHES_COLUMNS) + list(EXTRA_COLUMNS)]


def empty_matches():
    """An empty matches table with every column."""
    import pandas as pd

    return pd.DataFrame({c: [] for c in list(MATCHES_COLUMNS) + list(EXTRA_COLUMNS)})


def select_classes(counts, classes):
    """The marks of `counts` whose ``crater_class`` is one of `classes`.

    `classes` names classes of :data:`ctem.catalog.CRATER_CLASSES` and ``"none"`` for
    marks without a class; ``None`` keeps every mark (the class is then ignored, as
    matching does by default).

    Examples
    --------
    >>> import pandas as pd
    >>> c = pd.DataFrame({"mark_id": [1, 2, 3], "crater_class": ["fresh", None, "ghost"]})
    >>> select_classes(c, ["fresh", "none"])["mark_id"].tolist()
    [1, 2]
    """
    if classes is None:
        return counts
    allowed = set(CRATER_CLASSES) | {"none"}
    classes = [str(c).strip().lower() for c in classes]
    bad = [c for c in classes if c not in allowed]
    if bad or not classes:
        raise UserError(f"classes: must be some of {', '.join(sorted(allowed))} (got {', '.join(bad) or 'none given'})")
    if CLASS_COLUMN not in counts.columns:
        given = np.full(len(counts), "none", dtype=object)
    else:
        given = counts[CLASS_COLUMN].fillna("").astype(str).str.strip().str.lower().replace("", "none").to_numpy()
    return counts[np.isin(given, classes)].reset_index(drop=True)


def match_all(surfaces, counts, *, position_tolerance=PAPER_POSITION_TOLERANCE,
              diameter_factor=PAPER_DIAMETER_FACTOR, min_diameter_m=None):
    """Match marks on several surfaces and from several counters at once.

    Parameters
    ----------
    surfaces : sequence of Surface
        One per run; their ``surface_id`` must be distinct.
    counts : pandas.DataFrame
        All marks (the concatenated counts files).

    Returns
    -------
    matches : pandas.DataFrame
        As :func:`match_surface`, surfaces in the given order.

    Raises
    ------
    UserError
        Duplicate surface ids, or marks whose ``surface_id`` is none of the surfaces'
        (counts of another surface mixed in): their ids and number are named.
    """
    import pandas as pd

    check_tolerances(position_tolerance, diameter_factor)
    ids = [s.surface_id for s in surfaces]
    if len(set(ids)) != len(ids):
        raise UserError(f"surfaces: surface_id values must be distinct (got {ids})")
    unknown = counts.loc[~counts["surface_id"].astype(str).isin(ids), "surface_id"].astype(str)
    if len(unknown):
        names = sorted(unknown.unique())
        raise UserError(
            f"counts: {len(unknown)} mark(s) have surface_id {', '.join(names)} that matches no "
            f"run given (known: {', '.join(ids)}); give the matching run or remove those rows")
    frames = [match_surface(s, counts[counts["surface_id"].astype(str) == s.surface_id],
                            position_tolerance=position_tolerance, diameter_factor=diameter_factor,
                            min_diameter_m=min_diameter_m)
              for s in surfaces]
    frames = [f for f in frames if len(f)]
    return pd.concat(frames, ignore_index=True) if frames else empty_matches()


def summary_table(matches, surfaces=()):
    """Per (surface, counter): the paper's Table 1 and the false positives.

    Columns: ``surface_id, counter, grid_size_px, smallest_counted_diameter_m,
    num_produced`` (craters not erased with D at or above the smallest counted one),
    ``num_counted``, ``num_false_positives``, ``num_erased_matches`` (marks on erased
    craters, reported apart), ``num_marks``, ``completeness``, ``false_positive_fraction``.

    Examples
    --------
    >>> import pandas as pd
    >>> m = pd.DataFrame({"surface_id": ["s"] * 3, "counter": ["a"] * 3,
    ...     "crater_id": pd.array([1, 2, pd.NA], dtype="Int64"),
    ...     "diameter_m": [2.0, 3.0, float("nan")], "counted": [True, False, False],
    ...     "status": ["matched", "missed", "false_positive"], "erased": [False] * 3,
    ...     "in_range": [True, True, True]})
    >>> row = summary_table(m).iloc[0]
    >>> int(row.num_produced), int(row.num_counted), int(row.num_false_positives)
    (2, 1, 1)
    """
    import pandas as pd

    grid = {s.surface_id: s.shape[0] for s in surfaces}
    rows = []
    for (sid, counter), g in matches.groupby(["surface_id", "counter"], sort=False):
        live = (g["status"].isin(["matched", "missed"])) & g["in_range"].astype(bool)
        matched = g["status"] == "matched"
        dmin = g.loc[matched, "diameter_m"].min() if matched.any() else math.nan
        if live.any():
            dmin = g.loc[live, "diameter_m"].min()
        num_fp = int((g["status"] == "false_positive").sum())
        num_erm = int((g["status"] == "erased_match").sum())
        num_counted = int((g["status"] == "matched").sum())
        num_marks = num_counted + num_fp + num_erm
        rows.append({
            "surface_id": sid, "counter": counter, "grid_size_px": grid.get(sid, np.nan),
            "smallest_counted_diameter_m": dmin, "num_produced": int(live.sum()),
            "num_counted": int((live & matched).sum()), "num_false_positives": num_fp,
            "num_erased_matches": num_erm, "num_marks": num_marks,
            "completeness": (live & matched).sum() / live.sum() if live.any() else math.nan,
            "false_positive_fraction": num_fp / num_marks if num_marks else math.nan,
        })
    return pd.DataFrame(rows)


def counter_agreement(matches, surfaces=()):
    """Agreement between every pair of counters on each surface (Robbins et al. 2014 style).

    For two counters A and B on one surface, over the craters in both counters'
    populations (``in_range``, not erased): ``num_a``, ``num_b`` (craters each
    counted), ``num_both``, ``jaccard`` (``num_both / |A or B|``), ``cohen_kappa`` (of
    counted vs not counted), and for craters both counted the scatter of their
    diameters, ``diameter_log_scatter`` (standard deviation of ``ln(D_A / D_B)``),
    and ``median_position_offset`` between their centres as a fraction of the true
    diameter. Robbins et al. (2014) report the spread between experts' diameters
    and numbers of craters in the same way.

    References
    ----------
    .. [1] Robbins, S. J., et al. (2014). The variability of crater identification
       among expert and community crater analysts. Icarus, 234, 109-131.
       doi:10.1016/j.icarus.2014.02.022
    """
    import pandas as pd

    sides = {s.surface_id: s.side_m for s in surfaces}
    rows = []
    live = matches[matches["crater_id"].notna() & ~matches["erased"].astype(bool)]
    for sid, g in live.groupby("surface_id", sort=False):
        counters = sorted(g["counter"].unique())
        for i, a in enumerate(counters):
            for b in counters[i + 1:]:
                ga = g[g["counter"] == a].set_index("crater_id")
                gb = g[g["counter"] == b].set_index("crater_id")
                common = ga.index.intersection(gb.index)
                ga, gb = ga.loc[common], gb.loc[common]
                pop = ga["in_range"].astype(bool).to_numpy() & gb["in_range"].astype(bool).to_numpy()
                ca = ga["counted"].to_numpy(bool)[pop]
                cb = gb["counted"].to_numpy(bool)[pop]
                both = ca & cb
                n = len(ca)
                po = (ca == cb).mean() if n else math.nan
                pe = (ca.mean() * cb.mean() + (1 - ca.mean()) * (1 - cb.mean())) if n else math.nan
                kappa = (po - pe) / (1 - pe) if n and pe < 1 else math.nan
                union = (ca | cb).sum()
                da = ga["mark_diameter_m"].to_numpy(float)[pop][both]
                db = gb["mark_diameter_m"].to_numpy(float)[pop][both]
                dt = ga["diameter_m"].to_numpy(float)[pop][both]
                sel = (lambda frame, col: frame[col].to_numpy(float)[pop][both])
                if sid in sides:
                    off = periodic_offset_m(sel(ga, "mark_x_m"), sel(ga, "mark_y_m"), sel(gb, "mark_x_m"),
                                            sel(gb, "mark_y_m"), sides[sid]) / dt
                else:  # no geometry given: plain distance (wrong only across the border)
                    off = np.hypot(sel(ga, "mark_x_m") - sel(gb, "mark_x_m"),
                                   sel(ga, "mark_y_m") - sel(gb, "mark_y_m")) / dt
                rows.append({
                    "surface_id": sid, "counter_a": a, "counter_b": b, "num_craters": n,
                    "num_a": int(ca.sum()), "num_b": int(cb.sum()), "num_both": int(both.sum()),
                    "jaccard": both.sum() / union if union else math.nan,
                    "cohen_kappa": kappa,
                    "diameter_log_scatter": float(np.std(np.log(da / db))) if both.sum() > 1 else math.nan,
                    "median_position_offset": float(np.median(off)) if len(off) else math.nan,
                })
    return pd.DataFrame(rows)


__all__ = [
    "PAPER_POSITION_TOLERANCE", "PAPER_DIAMETER_FACTOR", "EXTRA_COLUMNS", "Surface",
    "load_surface", "select_classes", "periodic_offset_m", "check_tolerances", "assign_marks",
    "check_counts_plausible", "match_surface", "match_all", "summary_table",
    "counter_agreement", "empty_matches",
]
