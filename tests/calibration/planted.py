"""Planted-truth helpers for the calibration tests: synthetic truth tables and runs.

No engine is needed: truth tables with chosen R_d, R_sigma, positions and diameters are
written with :func:`ctem.io.write_truth` into a run directory with a ``surface.json``.
"""

import numpy as np
import pandas as pd

from calibration.curves import CurveEstimate
from ctem.io import write_surface_json, write_truth


def truth_table(num, rng, *, side_m=1000.0, d_range_m=(5.0, 20.0), r_d_range=(0.0, 1.1),
                r_sigma_range=(-2.0, 0.3)):
    """A truth table of `num` craters with uniform positions, diameters, R_d and R_sigma."""
    return pd.DataFrame({
        "crater_id": np.arange(1, num + 1), "x_m": rng.uniform(0, side_m, num),
        "y_m": rng.uniform(0, side_m, num), "diameter_m": rng.uniform(*d_range_m, num),
        "transient_diameter_m": 1.0, "impactor_diameter_m": 0.1, "impact_velocity_m_s": 1000.0,
        "impact_angle_deg": 45.0, "formed_index": np.arange(num),
        "r_d": rng.uniform(*r_d_range, num), "r_sigma": rng.uniform(*r_sigma_range, num),
        "p_d": np.nan, "p_sigma": np.nan, "p_score": np.nan, "countable": False, "erased": False,
    })


def write_run(run_dir, truth, *, surface_id, pixel_size_m=1.0, n=1000):
    """Write `truth` and a surface.json into `run_dir`; return the surface metadata."""
    run_dir.mkdir(parents=True, exist_ok=True)
    meta = {"pixel_size_m": pixel_size_m, "shape": [n, n], "periodic": True, "surface_id": surface_id}
    write_surface_json(run_dir / "surface.json", meta)
    write_truth(run_dir / "truth.csv", truth)
    return meta


def curves(depth, shape, threshold=0.5):
    """CountabilityParams of the fitted family from (z, o, k) and (a, b)."""
    return CurveEstimate(method="planted", depth=depth, shape=shape, log_likelihood=0.0).params(threshold)
