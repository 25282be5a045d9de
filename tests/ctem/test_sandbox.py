"""Sandbox geometry from MRF15 Table 1, and the presets reproducing its produced counts."""

import math

import numpy as np
import pytest

from ctem import sandbox
from ctem.run import num_random_impacts


# MRF15 Sec. 2.4 / Table 1, typed from the paper: the class sizes [cm], largest first (each
# class k times as numerous as the next larger), and per row the number of classes at or above
# the smallest counted crater: (terrain, grid, density [1/m^2], produced N, classes counted).
PAPER_CLASSES_CM = {"terra-alta": (35, 17, 8.40, 4.15, 2.05, 1.01, 0.50),
                    "mare-nostrum": (17, 8.40, 4.15, 2.05, 1.01, 0.50)}
PAPER_K = {"terra-alta": 6, "mare-nostrum": 16}
PAPER_ROWS = [("terra-alta", 2000, 1e4, 496, 3), ("terra-alta", 2000, 2e4, 969, 3),
              ("mare-nostrum", 2000, 1e5, 1468, 3), ("mare-nostrum", 500, 1e5, 157, 4),
              ("mare-nostrum", 100, 1e5, 75, 5)]


def _hand_fraction(terrain, counted_classes):
    """Fraction of the step population in the top `counted_classes` classes: sum k^j / sum k^j."""
    k, n = PAPER_K[terrain], len(PAPER_CLASSES_CM[terrain])
    return sum(k**j for j in range(counted_classes)) / sum(k**j for j in range(n))


def test_population_classes_are_the_papers():
    for terrain, sizes_cm in PAPER_CLASSES_CM.items():
        pop = sandbox.population(terrain)
        assert pop.k == PAPER_K[terrain]
        # the paper prints 3 significant digits (2 for 17 and 35 cm)
        np.testing.assert_allclose(np.sort(pop.diameters_m) * 100, sorted(sizes_cm), rtol=0.006)


@pytest.mark.parametrize("row", range(len(PAPER_ROWS)))
def test_implied_geometry_equals_the_hand_derivation_from_table1(row):
    # A = N / (density f(D_min)), pixel = sqrt(A) / grid (module docstring), f from the class
    # ratio alone; only the rounding of 0.1 % in the printed sizes separates the two.
    terrain, grid, density, produced, counted_classes = PAPER_ROWS[row]
    area_m2 = produced / (density * _hand_fraction(terrain, counted_classes))
    got = sandbox.implied_geometry()[row]
    assert (got["terrain"], got["grid"], got["produced"]) == (terrain, grid, produced)
    assert got["area_m2"] == pytest.approx(area_m2, rel=1e-12)
    assert got["pixel_size_m"] == pytest.approx(math.sqrt(area_m2) / grid, rel=1e-12)


@pytest.mark.parametrize("row", [0, 2, 3, 4])
def test_preset_pixel_size_is_the_table1_geometry_within_its_poisson_error(row):
    # N is one Poisson draw, so the pixel size it implies (~ sqrt(N)) has a relative standard
    # deviation 1 / (2 sqrt(N)); the preset's rounded value must lie within 2 of them
    # (Terra Alta 4.5 %, Mare Nostrum 2000^2 2.6 %, 500^2 8 %, 100^2 11.5 %).
    terrain, grid, density, produced, counted_classes = PAPER_ROWS[row]
    px_m = math.sqrt(produced / (density * _hand_fraction(terrain, counted_classes))) / grid
    cfg = sandbox.sandbox_config(terrain, grid, crater_density_per_m2=density, seed=7)
    assert cfg.surface.grid_size == grid
    assert cfg.surface.pixel_size_m == pytest.approx(px_m, rel=1.0 / math.sqrt(produced))
    assert cfg.impactors.density_per_m2 == density
    # the drawn total is Poisson around density * area (5 standard deviations)
    mean = density * (grid * cfg.surface.pixel_size_m) ** 2
    assert abs(num_random_impacts(cfg) - mean) < 5 * math.sqrt(mean)


def test_saturated_terra_alta_count_follows_from_the_unsaturated_geometry():
    # Not circular: the geometry of the first Terra Alta run (496 craters >= 8.4 cm at 1e4/m^2)
    # predicts the second run on the same box at twice the density; the paper's 969 must agree
    # within the Poisson scatter of both counts (3 standard deviations of the difference).
    terrain, grid, density, produced, counted_classes = PAPER_ROWS[0]
    _, _, density_sat, produced_sat, _ = PAPER_ROWS[1]
    cfg = sandbox.sandbox_config(terrain, grid, crater_density_per_m2=density_sat)
    predicted = density_sat * cfg.surface.side_m**2 * _hand_fraction(terrain, counted_classes)
    scale = density_sat / density
    assert abs(predicted - produced_sat) < 3 * math.sqrt(produced_sat + scale**2 * produced)
    assert cfg.surface.pixel_size_m == sandbox.sandbox_config(terrain, grid).surface.pixel_size_m


def test_presets_are_measure_mode_and_pixel_size_is_interpolated():
    cfg = sandbox.sandbox_config("mare-exemplum", 1000)
    assert cfg.countability.mode == "measure"
    px = cfg.surface.pixel_size_m
    assert sandbox.PAPER_PIXEL_SIZE_M[("mare-nostrum", 500)] < px < sandbox.PAPER_PIXEL_SIZE_M[("mare-nostrum", 2000)]


def test_shipped_presets_equal_the_generated_configs_and_load():
    from pathlib import Path

    from ctem.config import load_config, to_toml

    root = Path(__file__).resolve().parents[2]
    presets = sandbox.preset_configs()
    assert len(presets) == 6
    for stem, cfg in presets.items():
        path = root / "ctem" / "presets" / f"{stem}.toml"
        assert load_config(path) == cfg, stem
        assert to_toml(cfg.to_dict()) in path.read_text()
        assert (root / "examples" / f"{stem}.toml").read_bytes() == path.read_bytes()
