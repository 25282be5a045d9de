"""Reading and writing the files that cross package boundaries (interfaces.md).

* :mod:`ctem.io.files`: the one atomic writer, figures, output-path checks, run directories'
  truth files and completion marker;
* :mod:`ctem.io.surface`: ``surface.json`` (:class:`SurfaceMeta`) and ``dem.tif``;
* :mod:`ctem.io.tables`: the truth (``truth.csv`` or ``truth.parquet``), counts and number
  tables.

Every reader validates what it reads and raises a one-line
:class:`ctem.errors.UserError` naming the file and the field; nothing is dropped silently.
Owns no physics.
"""

from ctem.catalog import COUNTS, COUNTS_OPTIONAL
from ctem.io.files import (TRUTH_FILES, atomic_write_bytes, atomic_write_text, atomic_writer, check_output_dir,
                           check_output_file, current_umask, looks_like_run_directory, prepare_output_folder, require_complete_run,
                           save_figure, write_error)
from ctem.io.surface import (SurfaceMeta, read_dem, read_surface_json, validate_surface_meta, write_dem,
                             write_surface_json)
from ctem.io.tables import (TRUTH_CHUNK_ROWS, TRUTH_CSV_MAX_ROWS, cell_text, check_confidence, read_counts,
                            read_csv_table, read_number_columns, read_truth, truth_file, write_counts,
                            write_truth)

__all__ = [
    "atomic_write_bytes", "atomic_write_text", "atomic_writer", "current_umask", "write_error", "save_figure",
    "check_output_file", "check_output_dir", "prepare_output_folder", "require_complete_run", "looks_like_run_directory", "TRUTH_FILES",
    "SurfaceMeta", "write_dem", "read_dem", "write_surface_json", "read_surface_json", "validate_surface_meta",
    "read_csv_table", "check_confidence", "read_number_columns", "cell_text", "read_counts", "write_counts",
    "read_truth", "write_truth", "truth_file", "TRUTH_CSV_MAX_ROWS", "TRUTH_CHUNK_ROWS", "COUNTS",
    "COUNTS_OPTIONAL",
]
