"""The configs of the lunar highlands study (MRF15 Sec. 3), each setting with its source.

Three kinds of run (``ctem study {regional,global,ebelt}``):

* ``regional`` (MRF15 Sec. 3.1): 2000^2 px at 2.24 km/px (about 2e7 km^2, the highlands
  outside the maria and SPA); only craters below 628 km (the largest crater of that
  catalog; "we deliberately restricted our cratering model to produce only craters less
  than this maximum size": ``[impactors] max_crater_diameter_m = 628e3``); levels 3.5e-6 to
  6e-6 per km^2 (Fig. 13: 4, 4.5, 5, 5.5e-6).
* ``global`` (Sec. 3.2): 2000^2 px at 3 km/px (3.6e7 km^2), levels 5e-7 to 6e-6; a run
  ends when its second basin larger than 1200 km forms (the first is SPA, allowed): the
  engine's stop rule, ``[run] stop_crater_diameter_m = 1.2e6``, ``stop_crater_count = 2``.
* ``ebelt`` (Sec. 3.3): the regional runs "similar to those of Sec. 3.1" with the speeds
  shifted by a constant to a median of 21 km/s (``[impactors] velocity_median_m_s = 21000``;
  the paper does not say how it changed them), for the Nectaris densities N(20) and N(64); their
  basin constraint (no basin above 1200 km) is a global one and comes from the fast path
  (:mod:`ctem.study.fastpath`) at the global geometry.

Common to all (MRF15 Secs. 2.1, 2.5, 3): the Marchi et al. (2014) main-belt SFD shipped
in ``datasets/`` (tabulated, 0.41-913 km; the bombardment set by N_pf(D_i > 10 km) per
km^2, so its normalisation cancels), the lunar main-belt speeds (RMS 18.3 km/s), angles
from Eq. 18 (``isotropic``), impactor density 2500 kg/m^3, the ``lunar-hard-rock`` target
(K1 0.22, mu 0.55), the paper's countability (Eqs. 15-16) in ``remove`` mode, basin
scaling above D_i = 35 km with TP1/TP2 drawn 50/50 (``[impactors] basin_variant``: the
engine's default, Eqs. 12-14 as printed, unless the study is given ``basin_variant =
"as-coded"``).

``grid_size`` other than 2000 keeps the paper's area and scales the pixel size (a
reduced ensemble); the impacts drawn for a seed are then the same (same side, same
chunks), so reduced and full runs of one seed are paired.
"""

from __future__ import annotations

import dataclasses
from pathlib import Path

import numpy as np

from ctem import datasets
from ctem.config import BASIN_VARIANTS, SimulationConfig, parse_config
from ctem.errors import UserError
from ctem.io import atomic_write_text
from ctem.production import EBELT_MEDIAN_VELOCITY_M_S, M2_PER_KM2

#: The three study kinds.
KINDS = ("regional", "global", "ebelt")
#: Grid of the paper's runs [px] (MRF15 Secs. 3.1, 3.2).
PAPER_GRID_SIZE = 2000
#: Largest crater of the regional runs [m] (MRF15 Sec. 3.1: the highlands catalog has "no
#: craters larger than 628 km"; its largest is 628.68 km).
REGIONAL_MAX_CRATER_M = 628e3
#: Megabasin threshold [m] (MRF15 Sec. 3.2: Imbrium's size, 1200 km).
MEGABASIN_DIAMETER_M = 1200e3
#: Basins larger than MEGABASIN_DIAMETER_M allowed per run: global 1 (SPA), E-belt 0
#: (MRF15 Secs. 3.2, 3.3).
ALLOWED_MEGABASINS = {"global": 1, "ebelt": 0}


@dataclasses.dataclass(frozen=True)
class StudyKind:
    """The paper's geometry and levels of one study kind (sources in the module docstring)."""

    name: str
    pixel_size_m: float
    """Pixel of the paper's 2000^2 grid [m]."""
    levels_per_km2: tuple[float, ...]
    """The paper's levels of N_pf(D_i > 10 km) [km^-2]."""
    max_crater_m: float | None
    """Craters above this final diameter are not formed [m] (None: no limit)."""
    ebelt_speeds: bool
    section: str

    @property
    def stop_megabasins(self) -> int | None:
        """A run ends right after this many basins above :data:`MEGABASIN_DIAMETER_M` (the one
        that breaks "at most :data:`ALLOWED_MEGABASINS`"): global runs only; None otherwise (the
        E-belt's basin constraint is the fast path's, at the global geometry)."""
        if self.max_crater_m is None and self.name in ALLOWED_MEGABASINS:
            return ALLOWED_MEGABASINS[self.name] + 1
        return None

    @property
    def area_m2(self) -> float:
        """Area of the paper's domain [m^2]."""
        return (PAPER_GRID_SIZE * self.pixel_size_m) ** 2


STUDY_KINDS = {
    "regional": StudyKind("regional", 2240.0, (3.5e-6, 4e-6, 4.5e-6, 5e-6, 5.5e-6, 6e-6),
                          REGIONAL_MAX_CRATER_M, False, "MRF15 Sec. 3.1"),
    "global": StudyKind("global", 3000.0, (5e-7, 1e-6, 2e-6, 3e-6, 4e-6, 5e-6, 6e-6), None, False,
                        "MRF15 Sec. 3.2"),
    "ebelt": StudyKind("ebelt", 2240.0, (1e-6, 1.5e-6, 1.75e-6, 2e-6, 2.25e-6, 2.5e-6, 2.75e-6, 3e-6),
                       REGIONAL_MAX_CRATER_M, True, "MRF15 Sec. 3.3 (regional-type runs)"),
}
#: Geometry of the E-belt basin constraint (a global one, MRF15 Sec. 3.3).
EBELT_BASIN_GEOMETRY = "global"


def study_kind(name: str) -> StudyKind:
    """The :class:`StudyKind` named `name` (UserError naming ``kind`` otherwise)."""
    if name not in STUDY_KINDS:
        raise UserError(f"kind: must be one of {', '.join(KINDS)} (got {name!r})")
    return STUDY_KINDS[name]


def pixel_size_for_grid_m(kind: StudyKind, grid_size: int) -> float:
    """Pixel [m] of a `grid_size`^2 grid with the paper's area (``2000 px * paper pixel / n``)."""
    if not (isinstance(grid_size, (int, np.integer)) and 8 <= grid_size <= 20000):
        raise UserError(f"grid_size: must be an integer in [8, 20000] (got {grid_size!r})")
    return PAPER_GRID_SIZE * kind.pixel_size_m / int(grid_size)


#: File name of the study's derived input (written by :func:`write_inputs`).
SFD_FILE = "main_belt_sfd_m.txt"


def write_inputs(folder) -> dict:
    """Write the derived input table into `folder`; return its path by name (``sfd``).

    ``main_belt_sfd_m.txt``: the Marchi et al. (2014) table of ``datasets/`` in the engine's
    production-file units (diameter in m; N(>D) for the whole belt, a shape only: N_pf sets
    the number). Written atomically, byte-identical on every call. (The E-belt speeds are
    the config key ``[impactors] velocity_median_m_s``, not a file.)
    """
    folder = Path(folder)
    folder.mkdir(parents=True, exist_ok=True)
    sfd = datasets.marchi2014_sfd()
    lines = ["# Marchi et al. (2014) main-belt SFD (datasets/Marchi2014_SFD.txt) in metres",
             "# diameter_m  cumulative_number (whole belt; a shape: N_pf sets the number)"]
    lines += [f"{float(d)!r} {float(n)!r}" for d, n in zip(sfd["asteroid_diameter_m"].to_numpy(float),
                                              sfd["cumulative_number"].to_numpy(float))]
    atomic_write_text(folder / SFD_FILE, "\n".join(lines) + "\n")
    return {"sfd": folder / SFD_FILE}


def study_config_dict(kind: StudyKind, level_per_km2: float, *, inputs: dict, grid_size: int = PAPER_GRID_SIZE,
                      seed: int = 1, basin_variant: str | None = None) -> dict:
    """The TOML-ready config dict of one run (a :func:`ctem.config.parse_config` input).

    `inputs` are the paths of :func:`write_inputs`. The kind's rules are engine keys (module
    docstring): the crater cap ``[impactors] max_crater_diameter_m``, the E-belt speeds
    ``velocity_median_m_s``, the global runs' stop ``[run] stop_crater_diameter_m`` /
    ``stop_crater_count``; `basin_variant` (None: the engine's default, ``"paper"``) is
    ``[impactors] basin_variant``.
    """
    if not (np.isfinite(level_per_km2) and level_per_km2 > 0):
        raise UserError(f"level_per_km2: must be > 0 (got {level_per_km2!r})")
    if basin_variant is not None and basin_variant not in BASIN_VARIANTS:
        raise UserError(f"basin_variant: must be one of {', '.join(BASIN_VARIANTS)} (got {basin_variant!r})")
    impactors = {"population": "tabulated", "file": str(inputs["sfd"]),
                 "npf_per_m2": float(level_per_km2) / M2_PER_KM2, "angle": "isotropic", "velocity": "lunar-mba"}
    if kind.ebelt_speeds:
        impactors["velocity_median_m_s"] = EBELT_MEDIAN_VELOCITY_M_S
    if kind.max_crater_m is not None:
        impactors["max_crater_diameter_m"] = kind.max_crater_m
    if basin_variant is not None:
        impactors["basin_variant"] = basin_variant
    run = {"seed": int(seed), "progress": False}
    if kind.stop_megabasins is not None:
        run.update(stop_crater_diameter_m=MEGABASIN_DIAMETER_M, stop_crater_count=kind.stop_megabasins)
    return {
        "surface": {"grid_size": int(grid_size), "pixel_size_m": pixel_size_for_grid_m(kind, grid_size)},
        "target": {"preset": "lunar-hard-rock", "impactor_density_kg_m3": 2500.0},
        "impactors": impactors,
        "countability": {"mode": "remove"},
        # the adaptive cadence aims at a number of kills per px^2 (CTEM TALLYTARGET); a reduced
        # grid of the same area keeps the paper grid's kills per tally, so its tallies fall
        # at about the same impacts (the default 1e-4 on 2000^2 px is unchanged)
        "tally": {"target_kills_per_px2": 1e-4 * (PAPER_GRID_SIZE / int(grid_size)) ** 2},
        "output": {"rplots": False},
        "run": run,
    }


def study_config(kind: StudyKind, level_per_km2: float, *, inputs: dict, grid_size: int = PAPER_GRID_SIZE,
                 seed: int = 1, basin_variant: str | None = None) -> SimulationConfig:
    """The :class:`ctem.config.SimulationConfig` of one run (see :func:`study_config_dict`)."""
    return parse_config(study_config_dict(kind, level_per_km2, inputs=inputs, grid_size=grid_size, seed=seed,
                                          basin_variant=basin_variant))


__all__ = ["KINDS", "STUDY_KINDS", "StudyKind", "study_kind", "PAPER_GRID_SIZE", "REGIONAL_MAX_CRATER_M",
           "MEGABASIN_DIAMETER_M", "ALLOWED_MEGABASINS", "EBELT_BASIN_GEOMETRY",
           "pixel_size_for_grid_m", "write_inputs", "study_config_dict", "study_config", "SFD_FILE"]
