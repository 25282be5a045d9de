"""The shipped reference data: checksums, and facts the paper and provenance state."""

import numpy as np
import pytest

from ctem import datasets


def test_every_file_matches_its_manifest_checksum():
    result = datasets.verify()
    assert len(result) == 9
    assert all(result.values()), [k for k, ok in result.items() if not ok]


def test_manifest_entries_are_complete_and_loaders_exist():
    for name, entry in datasets.manifest().items():
        for key in ("reference", "source", "sha256", "columns", "licence", "loader"):
            assert entry.get(key), (name, key)
        assert callable(getattr(datasets, entry["loader"]))


def test_lola_catalog_has_5185_craters_of_20_km_and_larger():
    t = datasets.lola_catalog()
    assert len(t) == 5185
    assert t["diameter_m"].min() >= 20e3 - 1e-6
    assert t["longitude_deg"].between(-180, 180).all() and t["latitude_deg"].between(-90, 90).all()


def test_highlands_bin_counts_stated_by_the_paper():
    d = datasets.highlands_diameters()["diameter_m"].to_numpy()
    assert len(d) == 3685
    assert np.count_nonzero((d >= 90.5e3) & (d < 128e3)) == 198
    assert np.count_nonzero(d >= 90.5e3) == 296


def test_velocity_table_rms_is_18_3_km_s():
    t = datasets.impactor_velocities()
    v, w = t["velocity_m_s"].to_numpy(), t["weight"].to_numpy()
    rms = np.sqrt(np.sum(w * v**2) / np.sum(w))
    assert rms == pytest.approx(18.3e3, abs=0.1e3)
    assert t["cumulative_fraction"].is_monotonic_increasing
    assert t["cumulative_fraction"].iloc[-1] == pytest.approx(1.0, abs=1e-3)


def test_production_and_sfd_tables_are_in_si_and_decreasing():
    p = datasets.lunar_production()
    assert p["impactor_diameter_m"].iloc[0] == pytest.approx(1.0e-3, rel=0.01)
    assert p["impactor_diameter_m"].iloc[-1] == pytest.approx(544e3, rel=0.01)
    assert (np.diff(p["cumulative_number_per_m2_yr"]) <= 0).all()
    m = datasets.marchi2014_sfd()
    assert m["asteroid_diameter_m"].iloc[0] == pytest.approx(412.55, rel=1e-3)
    assert (np.diff(m["cumulative_number"]) <= 0).all()


def test_other_tables_shapes():
    assert datasets.lola_binned().shape == (15, 3)
    assert datasets.sinus_medii_binned().shape == (14, 3)
    assert datasets.strom_highlands().shape == (17, 4)
    b = datasets.lunar_basins()
    assert len(b) == 73 and b["diameter_m"].max() == pytest.approx(2050e3)
