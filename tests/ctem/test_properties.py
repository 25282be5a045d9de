"""Property-based tests (hypothesis) of every reader of user files (issue 13).

The property: whatever the input, a reader either returns a value that keeps its
documented invariants or raises :class:`ctem.errors.UserError` with one line that
names the file; never another exception. Inputs are generated around the real schemas
(known sections, keys and columns mixed with unknown ones, numbers mixed with text,
booleans, infinities, NaN, empty cells, bad bytes) so that both outcomes occur.
"""

import math
import tomllib

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from calibration.pipeline import read_matches_files
from ctem import io
from ctem.catalog import COUNTS_COLUMNS, MATCHES_COLUMNS, TRUTH_COLUMNS
from ctem.config import SimulationConfig, parse_config, to_toml
from ctem.countability import _SCHEMA, load_countability, parse_countability
from ctem.errors import UserError

FAST = settings(max_examples=120, deadline=None, suppress_health_check=[HealthCheck.function_scoped_fixture])

# --------------------------------------------------------------------- values
_numbers = st.one_of(st.integers(-10**6, 10**6), st.floats(allow_nan=True, allow_infinity=True),
                     st.floats(0.0, 100.0), st.integers(1, 64))
_scalars = st.one_of(_numbers, st.booleans(), st.text(max_size=8), st.sampled_from(["", ".", "remove", "TP1"]))
_values = st.recursive(_scalars, lambda inner: st.one_of(st.lists(inner, max_size=4),
                                                         st.dictionaries(st.text(max_size=6), inner, max_size=3)),
                       max_leaves=4)


def _section_keys(cls):
    return [f for f in cls.__dataclass_fields__ if not f.startswith("_")]


def _tables():
    """TOML-like config data: real sections and keys, sometimes unknown ones."""
    names = list(SimulationConfig.SECTIONS)

    def table(name):
        cls = SimulationConfig.SECTIONS[name]
        cls = cls[0] if isinstance(cls, tuple) else cls
        keys = st.one_of(st.sampled_from(_section_keys(cls)), st.text(min_size=1, max_size=10))
        body = st.dictionaries(keys, _values, max_size=4)
        return st.lists(body, max_size=3) if name == "craters" else body

    known = st.fixed_dictionaries({}, optional={n: table(n) for n in names})
    return st.one_of(known, st.dictionaries(st.text(max_size=8), _values, max_size=2))


def _one_line(exc: UserError, *, names=None):
    text = str(exc)
    assert text and "\n" not in text
    if names is not None:
        assert str(names) in text


# --------------------------------------------------------------------- config
@FAST
@given(data=_tables())
def test_the_config_parser_accepts_or_refuses_in_one_line_and_round_trips(data):
    try:
        cfg = parse_config(data)
    except UserError as exc:
        _one_line(exc)
        return
    # accepted: the resolved config writes and reads back to the same config
    assert parse_config(tomllib.loads(to_toml(cfg.to_dict()))) == cfg
    for c in cfg.craters:
        assert 0.0 <= c.x_m < cfg.surface.side_m and 0.0 <= c.y_m < cfg.surface.side_m
    assert cfg.surface.pixel_size_m >= 1e-4


# ---------------------------------------------------------------- countability
def _countability():
    keys = {s: sorted(k) for s, k in _SCHEMA.items()}
    section = st.sampled_from(sorted(keys))
    nums = st.one_of(_numbers, st.booleans(), st.text(max_size=4),
                     st.lists(st.one_of(_numbers, st.booleans(), st.text(max_size=3)), max_size=4))
    body = st.builds(lambda s, extra: (s, extra), section,
                     st.dictionaries(st.one_of(st.sampled_from(sum(keys.values(), [])), st.text(max_size=5)),
                                     nums, max_size=3))
    return st.lists(body, max_size=3).map(dict)


@FAST
@given(data=_countability())
def test_the_countability_parser_accepts_or_refuses_in_one_line(data):
    try:
        params = parse_countability(data, where="c.toml")
    except UserError as exc:
        _one_line(exc, names="c.toml")
        return
    assert params.depth_zero_below < params.depth_one_above
    assert 0.0 < params.threshold <= 1.0
    assert all(math.isfinite(c) for c in params.depth_coefficients + params.shape_coefficients)
    assert parse_countability(tomllib.loads(params.to_toml()), where="c.toml") == params  # round trip


@FAST
@given(raw=st.one_of(st.binary(max_size=60),
                     st.text(max_size=60).map(lambda t: t.encode("utf-8")),
                     st.sampled_from([b"[score]\nthreshold = 0.3\n", b'[depth_ratio]\ncoefficients = "123"\n',
                                      b"[score]\nthreshold = true\n", b"\xff\xfe[score]"])))
def test_countability_files_of_any_bytes_load_or_give_one_line(tmp_path, raw):
    path = tmp_path / "c.toml"
    path.write_bytes(raw)
    try:
        load_countability(path)
    except UserError as exc:
        _one_line(exc, names=path)


# ------------------------------------------------------------------- CSV files
_cells = st.one_of(st.sampled_from(["", "nan", "inf", "-inf", "1e400", "true", "False", "0", "1", "0.5", "1.5",
                                    "-3", "abc", '"q,uo"', "s", "ann", "7"]),
                   st.floats(-1e6, 1e6).map(repr), st.integers(-5, 5).map(str), st.text(max_size=4))


def _csv(columns):
    """CSV text whose header mixes the given columns with unknown ones, rows of odd cells."""
    header = st.lists(st.one_of(st.sampled_from(list(columns)), st.text(min_size=1, max_size=4)),
                      min_size=len(columns) - 2, max_size=len(columns) + 2)
    full = st.just(list(columns))

    def body(cols):
        row = st.lists(_cells, min_size=len(cols), max_size=len(cols)).map(lambda cells: ",".join(
            c.replace("\n", " ").replace("\r", " ") for c in cells))
        return st.lists(row, min_size=0, max_size=5).map(lambda rows: "\n".join([",".join(cols), *rows]) + "\n")

    text = st.one_of(header, full, full).flatmap(body)
    return st.one_of(text.map(lambda t: t.encode("utf-8")), st.binary(max_size=40),
                     text.map(lambda t: t.encode("utf-8") + b"\xff"))


def _read_or_one_line(path, raw, reader):
    """Write `raw` to `path` and read it: the table, or None after a one-line refusal."""
    path.write_bytes(raw)
    try:
        return reader(path)
    except UserError as exc:
        _one_line(exc, names=path)
        return None


@FAST
@given(raw=_csv(COUNTS_COLUMNS + ("confidence",)))
def test_the_counts_reader_accepts_or_refuses_in_one_line(tmp_path, raw):
    table = _read_or_one_line(tmp_path / "counts.csv", raw, io.read_counts)
    if table is not None:
        d = table["diameter_m"].to_numpy(float)
        assert np.all(np.isfinite(d) & (d > 0))
        assert np.all(np.isfinite(table[["x_m", "y_m"]].to_numpy(float)))
        c = table["confidence"].to_numpy(float) if "confidence" in table else np.zeros(0)
        assert np.all(np.isnan(c) | ((c >= 0) & (c <= 1)))


@FAST
@given(raw=_csv(MATCHES_COLUMNS))
def test_the_matches_reader_accepts_or_refuses_in_one_line(tmp_path, raw):
    table = _read_or_one_line(tmp_path / "m.csv", raw, lambda p: read_matches_files([p]))
    if table is not None:
        assert table["counted"].dtype == bool
        assert not np.isinf(table["r_d"].to_numpy(float)).any()
        assert not (table["r_sigma"].to_numpy(float) == np.inf).any()


@FAST
@given(raw=_csv(TRUTH_COLUMNS))
def test_the_truth_reader_accepts_or_refuses_in_one_line(tmp_path, raw):
    table = _read_or_one_line(tmp_path / "truth.csv", raw, io.read_truth)
    if table is not None:
        assert table["countable"].dtype == bool and table["erased"].dtype == bool
        assert np.all(table["diameter_m"].to_numpy(float) > 0)


@pytest.mark.parametrize("columns", [COUNTS_COLUMNS, MATCHES_COLUMNS, TRUTH_COLUMNS])
def test_a_good_row_of_each_table_parses(tmp_path, columns):
    """The other side of the properties: a full header with a good row is accepted."""
    good = {"mark_id": "1", "surface_id": "s", "x_m": "1.0", "y_m": "2.0", "diameter_m": "3.0", "counter": "ann",
            "created_utc": "t", "crater_id": "1", "mark_diameter_m": "3.0", "offset_m": "0.1", "r_d": "0.5",
            "r_sigma": "-1.0", "p_score": "0.4", "counted": "true", "transient_diameter_m": "2.0",
            "impactor_diameter_m": "0.1", "impact_velocity_m_s": "1000", "impact_angle_deg": "45",
            "formed_index": "0", "p_d": "0.5", "p_sigma": "0.5", "countable": "false", "erased": "false"}
    path = tmp_path / "t.csv"
    path.write_text(",".join(columns) + "\n" + ",".join(good[c] for c in columns) + "\n")
    reader = {COUNTS_COLUMNS: io.read_counts, TRUTH_COLUMNS: io.read_truth,
              MATCHES_COLUMNS: lambda p: read_matches_files([p])}[columns]
    assert len(reader(path)) == 1
