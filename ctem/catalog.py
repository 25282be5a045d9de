"""Table schemas shared by the engine, the counting plugin and the calibration.

This module owns the column names, units and meaning of every crater table that
crosses a package boundary (``../shared/interfaces.md``): the engine's truth table,
a counter's marks (counts) and the matches. It holds no physics. Formed (true)
attributes are kept apart from observed (measured) ones (the style guide's rule on true and observed values).

Each schema is a tuple of :class:`Column` (name, dtype, unit, description); the
``*_COLUMNS`` tuples of names give the required order of the CSV columns.
"""

from dataclasses import dataclass


@dataclass(frozen=True, kw_only=True)
class Column:
    """One column of a shared table: name, NumPy dtype string, unit and meaning."""

    name: str
    dtype: str
    unit: str
    description: str


#: Formed attributes of a crater, fixed when it forms.
TRUTH_FORMED = (
    Column(name="crater_id", dtype="int64", unit="", description="unique crater identity (1, 2, ...)"),
    Column(name="x_m", dtype="float64", unit="m", description="centre x (column direction), 0 <= x < side"),
    Column(name="y_m", dtype="float64", unit="m", description="centre y (row direction), 0 <= y < side"),
    Column(name="diameter_m", dtype="float64", unit="m", description="final rim-to-rim diameter"),
    Column(name="transient_diameter_m", dtype="float64", unit="m", description="transient crater diameter"),
    Column(name="impactor_diameter_m", dtype="float64", unit="m", description="impactor diameter"),
    Column(name="impact_velocity_m_s", dtype="float64", unit="m/s", description="impact speed"),
    Column(name="impact_angle_deg", dtype="float64", unit="deg", description="impact angle from the horizontal (90 = vertical)"),
    Column(name="formed_index", dtype="int64", unit="", description="order of formation, 0-based"),
)

#: Observed (measured) state of a crater at the final tally.
TRUTH_OBSERVED = (
    Column(name="r_d", dtype="float64", unit="", description="depth ratio R_d [dimensionless] (paper Eq. 11)"),
    Column(name="r_sigma", dtype="float64", unit="", description="shape deviation R_sigma = log10(sigma/depth) [dimensionless] (paper Eq. 13)"),
    Column(name="p_d", dtype="float64", unit="", description="depth-ratio probability p_d(R_d) [dimensionless] (paper Eq. 12)"),
    Column(name="p_sigma", dtype="float64", unit="", description="shape-deviation probability p_sigma(R_sigma) [dimensionless] (paper Eq. 14)"),
    Column(name="p_score", dtype="float64", unit="", description="p = min(p_d, p_sigma) [dimensionless]"),
    Column(name="countable", dtype="bool", unit="", description="p_score >= threshold at the final tally"),
    Column(name="erased", dtype="bool", unit="", description="tags removed by cookie cutting or an earlier tally"),
)

TRUTH = TRUTH_FORMED + TRUTH_OBSERVED

#: A counter's marks (written by the napari plugin, read by ``ctem match``).
COUNTS = (
    Column(name="mark_id", dtype="int64", unit="", description="identity of the mark within its counts file"),
    Column(name="surface_id", dtype="str", unit="", description="surface_id of the counted package"),
    Column(name="x_m", dtype="float64", unit="m", description="mark centre x (column direction)"),
    Column(name="y_m", dtype="float64", unit="m", description="mark centre y (row direction)"),
    Column(name="diameter_m", dtype="float64", unit="m", description="marked rim-to-rim diameter"),
    Column(name="counter", dtype="str", unit="", description="name of the person or program that counted"),
    Column(name="created_utc", dtype="str", unit="", description="ISO 8601 UTC time the mark was made"),
)

#: Optional counts columns the plugin also writes.
COUNTS_OPTIONAL = (
    Column(name="confidence", dtype="float64", unit="", description="counter's confidence, 0-1 [dimensionless]; empty if not given"),
    Column(name="modified_utc", dtype="str", unit="", description="ISO 8601 UTC time of the last change"),
    Column(name="crater_class", dtype="str", unit="", description="the counter's class of the crater "
           "(CRATER_CLASSES), empty if not given"),
)

#: Classes a counter may give a mark (the ``crater_class`` column of the counts): a fresh
#: crater with a sharp rim; a degraded one, rim subdued; a ghost, only a ring or a shadow
#: left; a secondary (from another crater's ejecta). The classes of lunar crater
#: catalogues and of CraterTools and Moon Mappers counts (e.g. Robbins 2019, JGR Planets
#: 124, 871: degradation states; Robbins et al. 2014, Icarus 234, 109). ``ctem match``
#: ignores them unless asked (``--classes``).
CRATER_CLASSES = ("fresh", "degraded", "ghost", "secondary")
#: Column of the counts CSV that holds the class.
CLASS_COLUMN = "crater_class"

#: One row per tracked crater and one per unmatched mark (``ctem match``).
MATCHES = (
    Column(name="surface_id", dtype="str", unit="", description="surface the row belongs to"),
    Column(name="crater_id", dtype="Int64", unit="", description="matched crater; empty for a false positive"),
    Column(name="mark_id", dtype="Int64", unit="", description="matched mark; empty when the crater was not counted"),
    Column(name="diameter_m", dtype="float64", unit="m", description="true final diameter"),
    Column(name="mark_diameter_m", dtype="float64", unit="m", description="marked diameter"),
    Column(name="offset_m", dtype="float64", unit="m", description="periodic distance between mark and crater centres"),
    Column(name="r_d", dtype="float64", unit="", description="crater's R_d at the final tally"),
    Column(name="r_sigma", dtype="float64", unit="", description="crater's R_sigma at the final tally"),
    Column(name="p_score", dtype="float64", unit="", description="crater's p-score at the final tally"),
    Column(name="counted", dtype="bool", unit="", description="a mark was matched to this crater"),
)


def names(schema):
    """Return the column names of a schema, in order.

    Examples
    --------
    >>> names(COUNTS)[:3]
    ('mark_id', 'surface_id', 'x_m')
    """
    return tuple(c.name for c in schema)


TRUTH_COLUMNS = names(TRUTH)
TRUTH_FORMED_COLUMNS = names(TRUTH_FORMED)
COUNTS_COLUMNS = names(COUNTS)
MATCHES_COLUMNS = names(MATCHES)

__all__ = [
    "Column", "CRATER_CLASSES", "CLASS_COLUMN", "TRUTH_FORMED", "TRUTH_OBSERVED", "TRUTH", "COUNTS", "COUNTS_OPTIONAL", "MATCHES",
    "names", "TRUTH_COLUMNS", "TRUTH_FORMED_COLUMNS", "COUNTS_COLUMNS", "MATCHES_COLUMNS",
]
