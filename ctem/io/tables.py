"""Tables that cross package boundaries: the truth (CSV or Parquet), counts, number tables.

Every reader validates what it reads and raises a one-line :class:`ctem.errors.UserError`
naming the file, the column and the row; nothing is dropped silently.
"""

from __future__ import annotations

import io as _io
from pathlib import Path

import numpy as np
import pandas as pd

from ctem.catalog import COUNTS_COLUMNS, TRUTH_COLUMNS
from ctem.errors import UserError
from ctem.io import files
from ctem.io.files import TRUTH_FILES, atomic_write_text, require_complete_run
from ctem.schema import read_text


def read_csv_table(path, what: str):
    """Read a CSV file into a DataFrame, with one-line errors naming `what` and the file.

    Refused: a missing file or a folder, an unreadable file, bytes that are not UTF-8
    (the files of interfaces.md are UTF-8 text), an empty file, a malformed CSV.
    """
    path = Path(path)
    text = read_text(path, what=what)
    if "\x00" in text:
        raise UserError(f"{what}: {path} holds NUL bytes; is it a CSV?")
    try:
        return pd.read_csv(_io.StringIO(text), keep_default_na=True)
    except pd.errors.EmptyDataError:
        raise UserError(f"{what}: {path} is empty") from None
    except (pd.errors.ParserError, ValueError, OverflowError) as exc:
        first = (str(exc).splitlines() or [exc.__class__.__name__])[0]
        raise UserError(f"{what}: {path} is not a valid CSV ({first})") from None


def _require_columns(table, required, path, what):
    missing = [c for c in required if c not in table.columns]
    if missing:
        raise UserError(f"{what}: {path} lacks column(s) {', '.join(missing)}")


def _require_numeric(table, cols, path, what, *, positive=()):
    for col in cols:
        vals = pd.to_numeric(table[col], errors="coerce")
        bad = vals.isna() & table[col].notna() | ~np.isfinite(vals.fillna(0.0))
        if table[col].isna().any():
            row = int(np.flatnonzero(table[col].isna().to_numpy())[0])
            raise UserError(f"{what}: {path} column {col} is empty or NaN at data row {row + 1}")
        if bad.any():
            row = int(np.flatnonzero(bad.to_numpy())[0])
            raise UserError(f"{what}: {path} column {col} must be a finite number (row {row + 1}: {cell_text(table[col].iloc[row])})")
        if col in positive and (vals <= 0).any():
            row = int(np.flatnonzero((vals <= 0).to_numpy())[0])
            raise UserError(f"{what}: {path} column {col} must be > 0 (row {row + 1}: {vals.iloc[row]})")
        table[col] = vals.astype(float)


def read_counts(path):
    """Read a counts CSV (interfaces.md "Counts") into a DataFrame.

    Required columns: ``mark_id, surface_id, x_m, y_m, diameter_m, counter, created_utc``;
    optional ``confidence``, ``modified_utc``; extra columns are kept.

    Raises
    ------
    UserError
        Missing column, NaN or non-numeric coordinate, non-positive diameter,
        duplicate ``mark_id`` within one counter.
    """
    table = read_csv_table(path, "counts")
    _require_columns(table, COUNTS_COLUMNS, path, "counts")
    _require_numeric(table, ["x_m", "y_m", "diameter_m"], path, "counts", positive=("diameter_m",))
    check_confidence(table, path)
    for col in ("surface_id", "counter"):
        table[col] = table[col].astype(str)
    dup = table.duplicated(subset=["counter", "surface_id", "mark_id"])
    if dup.any():
        row = int(np.flatnonzero(dup.to_numpy())[0])
        raise UserError(f"counts: {path} has a duplicate mark_id {table['mark_id'].iloc[row]!r} (row {row + 1})")
    return table


def cell_text(value) -> str:
    """A table cell as an error message shows it: text quoted, numbers plainly (``1.5``,
    not ``np.float64(1.5)``)."""
    return repr(value) if isinstance(value, str) else str(value)


def check_confidence(table, path) -> None:
    """Refuse a counts ``confidence`` (when the column exists) that is not a number in
    [0, 1]; an empty cell is allowed (no confidence given). Converts the column to float."""
    if "confidence" not in table.columns:
        return
    vals = pd.to_numeric(table["confidence"], errors="coerce")
    bad = (vals.isna() & table["confidence"].notna()) | ~((vals >= 0) & (vals <= 1) | vals.isna())
    if bad.any():
        row = int(np.flatnonzero(bad.to_numpy())[0])
        raise UserError(f"counts: {path} column confidence must be a number in [0, 1] "
                        f"(row {row + 1}: {cell_text(table['confidence'].iloc[row])})")
    table["confidence"] = vals.astype(float)


def write_counts(path, table) -> None:
    """Write a counts table atomically, required columns first, in interfaces.md order."""
    cols = list(COUNTS_COLUMNS)
    missing = [c for c in cols if c not in table.columns]
    if missing:
        raise UserError(f"counts: table lacks column(s) {', '.join(missing)}")
    extra = [c for c in table.columns if c not in cols]
    ordered = table[cols + extra]
    atomic_write_text(path, ordered.to_csv(index=False, float_format="%.6f"))


#: A run with more craters than this writes ``truth.parquet`` unless asked for CSV
#: (``[output] truth_format``): the CSV of 6 million craters is 580 MB of text and takes
#: minutes to write; the Parquet file is a third of it, written at disk speed.
TRUTH_CSV_MAX_ROWS = 200_000
#: Rows per chunk when a truth table is streamed to its file.
TRUTH_CHUNK_ROWS = 100_000
#: Rows per Parquet row group (and chunk): a row group has a fixed cost, and 6 million rows
#: in groups of 100 000 took three times as long as in one group (9.1 s against 3.0 s
#: here); a million rows is about 130 MB of Arrow buffers at a time.
TRUTH_PARQUET_ROWS = 1_000_000


def truth_file(run_dir) -> Path:
    """The truth file of a run directory: ``truth.csv`` or ``truth.parquet``.

    Raises
    ------
    UserError
        If it holds neither (or both, which no writer makes).
    """
    run_dir = Path(run_dir)
    found = [run_dir / name for name in TRUTH_FILES if (run_dir / name).is_file()]
    if len(found) != 1:
        raise UserError(f"truth: {run_dir} holds " + ("no truth.csv or truth.parquet" if not found
                                                      else "both truth.csv and truth.parquet"))
    return found[0]


def read_truth(path):
    """Read a run's truth table (interfaces.md ``truth.csv``, or ``truth.parquet``) into a
    DataFrame.

    `path` may be the file or the run directory. A truth in an engine run directory (its
    folder holds ``config.toml``) is read only from a complete run
    (:func:`require_complete_run`).
    """
    path = Path(path)
    if (path if path.is_dir() else path.parent).joinpath("config.toml").is_file():
        require_complete_run(path if path.is_dir() else path.parent)
    if path.is_dir():
        path = truth_file(path)
    if path.suffix == ".parquet":
        if not path.is_file():
            raise UserError(f"truth: {path} does not exist")
        try:
            table = pd.read_parquet(path)
        except Exception as exc:  # pyarrow raises several types for a damaged file
            raise UserError(f"truth: {path} is not a readable Parquet file ({exc.__class__.__name__})") from None
    else:
        table = read_csv_table(path, "truth")
    _require_columns(table, TRUTH_COLUMNS, path, "truth")
    _require_numeric(table, ["x_m", "y_m", "diameter_m"], path, "truth", positive=("diameter_m",))
    for col in ("countable", "erased"):
        if table[col].dtype != bool:
            table[col] = table[col].astype(str).str.lower().isin(["true", "1"])
    return table


def read_number_columns(path, *, names, what: str) -> np.ndarray:
    """Read a whitespace-separated table of numbers (``#`` comments) with at least
    ``len(names)`` columns; return a float ``(rows, columns)`` array.

    `names` name the columns in the error messages (``("diameter_m", "N per m^2")``).
    Same parsing as ``numpy.loadtxt(path, ndmin=2)``.

    Raises
    ------
    UserError
        One line naming `what` and the file: missing, not UTF-8, not numbers, too few
        columns or rows, a non-finite value.
    """
    path = Path(path)
    text = read_text(path, what=what)
    try:
        arr = np.loadtxt(_io.StringIO(text), ndmin=2, dtype=float)
    except ValueError as exc:
        first = (str(exc).splitlines() or ["not numbers"])[0]
        raise UserError(f"{what}: {path} must hold columns of numbers ({first})") from None
    if arr.shape[0] < 2 or arr.shape[1] < len(names):
        raise UserError(f"{what}: {path} needs at least 2 rows of {len(names)} columns "
                        f"({', '.join(names)}) (got {arr.shape[0]} x {arr.shape[1]})")
    bad = ~np.isfinite(arr)
    if bad.any():
        row, col = map(int, np.argwhere(bad)[0])
        raise UserError(f"{what}: {path} row {row + 1} column {col + 1} must be a finite number (got {arr[row, col]})")
    return arr


def write_truth(path, table) -> None:
    """Write a truth table atomically, interfaces.md columns first; ``.parquet`` paths as
    Parquet (full float64 values), others as CSV (9 significant digits).

    Both are streamed in chunks (:data:`TRUTH_CHUNK_ROWS` rows of CSV, row groups of
    :data:`TRUTH_PARQUET_ROWS`), so the memory does not
    grow with the number of craters, and both give byte-identical files for the same run
    (with the same pyarrow for Parquet).
    """
    cols = list(TRUTH_COLUMNS)
    missing = [c for c in cols if c not in table.columns]
    if missing:
        raise UserError(f"truth: table lacks column(s) {', '.join(missing)}")
    ordered = table[cols + [c for c in table.columns if c not in cols]]
    path = Path(path)
    with files.atomic_writer(path) as fh:
        if path.suffix == ".parquet":
            _write_parquet_chunks(fh, ordered)
        else:
            for start in range(0, max(len(ordered), 1), TRUTH_CHUNK_ROWS):
                part = ordered.iloc[start:start + TRUTH_CHUNK_ROWS]
                fh.write(part.to_csv(index=False, header=start == 0, float_format="%.9g").encode("utf-8"))


def _write_parquet_chunks(fh, table) -> None:
    import pyarrow as pa  # only where a Parquet truth is written
    import pyarrow.parquet as pq

    schema = pa.Schema.from_pandas(table.iloc[:0], preserve_index=False)
    # no dictionary encoding: float columns of distinct values gain nothing from it and it
    # cost a third of the writing time (4.2 s against 3.0 s for 6 million rows)
    step = TRUTH_PARQUET_ROWS
    with pq.ParquetWriter(fh, schema, compression="zstd", use_dictionary=False) as writer:
        for start in range(0, max(len(table), 1), step):
            part = table.iloc[start:start + step]
            writer.write_table(pa.Table.from_pandas(part, schema=schema, preserve_index=False))
