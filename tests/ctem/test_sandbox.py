"""Sandbox geometry from MRF15 Table 1, and the presets reproducing its produced counts."""

import numpy as np
import pytest

from ctem import sandbox
from ctem.run import num_random_impacts


def test_implied_geometry_matches_the_chosen_pixel_sizes():
    for row in sandbox.implied_geometry():
        chosen = sandbox.PAPER_PIXEL_SIZE_M[(row["terrain"], row["grid"])]
        assert chosen == pytest.approx(row["pixel_size_m"], rel=0.05)
        assert 9 <= row["smallest_counted_px"] <= 22


def test_terra_alta_area_by_hand():
    # k = 6, seven classes; craters >= 8.4 cm are the top three: (1 + 6 + 36) / sum 6^i
    frac = 43 / sum(6**i for i in range(7))
    assert sandbox.implied_geometry()[0]["area_m2"] == pytest.approx(496 / (1e4 * frac), rel=1e-9)


@pytest.mark.parametrize("row", range(len(sandbox.PAPER_TABLE1)))
def test_presets_reproduce_table1_produced_counts(row):
    name, terrain, grid, d_min, produced, _, density = sandbox.PAPER_TABLE1[row]
    cfg = sandbox.sandbox_config(terrain, grid, crater_density_per_m2=density, seed=7)
    area = cfg.surface.side_m**2
    frac = float(sandbox.population(terrain).cumulative_fraction_at_least(0.999 * d_min))
    expected = density * area * frac
    assert abs(expected - produced) < 3 * np.sqrt(produced), name
    # and the drawn total is Poisson around density * area
    n = num_random_impacts(cfg)
    assert abs(n - density * area) < 5 * np.sqrt(density * area)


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
