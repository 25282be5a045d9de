"""Contracts between the parts: import boundaries, CLI shape, schemas with units."""

import subprocess
import sys

import pytest

from ctem import catalog


def test_import_ctem_and_calibration_do_not_import_qt_or_napari():
    code = (
        "import sys, ctem, ctem.cli, ctem.io, ctem.config, ctem.countability, calibration\n"
        "bad = [m for m in ('napari', 'qtpy', 'magicgui', 'PyQt6', 'PyQt5', 'PySide6') if m in sys.modules]\n"
        "print(','.join(bad))\n"
    )
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True)
    assert out.stdout.strip() == ""


def test_ctem_imports_neither_counting_nor_calibration():
    code = (
        "import sys, ctem, ctem.io, ctem.config, ctem.countability, ctem.catalog, ctem.datasets\n"
        "print(','.join(m for m in ('counting', 'calibration') if m in sys.modules))\n"
    )
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True)
    assert out.stdout.strip() == ""


@pytest.mark.parametrize("schema", [catalog.TRUTH, catalog.COUNTS, catalog.MATCHES, catalog.COUNTS_OPTIONAL])
def test_every_shared_column_declares_dtype_unit_and_description(schema):
    for col in schema:
        assert col.dtype and col.description
        if col.name.endswith("_m"):
            assert col.unit == "m", col.name
        if col.name.endswith("_m_s"):
            assert col.unit == "m/s", col.name
        if col.name.endswith("_deg"):
            assert col.unit == "deg", col.name


def test_interfaces_columns_in_the_contract_order():
    assert catalog.TRUTH_COLUMNS == (
        "crater_id", "x_m", "y_m", "diameter_m", "transient_diameter_m", "impactor_diameter_m",
        "impact_velocity_m_s", "impact_angle_deg", "formed_index",
        "r_d", "r_sigma", "p_d", "p_sigma", "p_score", "countable", "erased")
    assert catalog.COUNTS_COLUMNS == (
        "mark_id", "surface_id", "x_m", "y_m", "diameter_m", "counter", "created_utc")
    assert catalog.MATCHES_COLUMNS == (
        "surface_id", "crater_id", "mark_id", "diameter_m", "mark_diameter_m", "offset_m",
        "r_d", "r_sigma", "p_score", "counted")
