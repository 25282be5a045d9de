"""Loaders of the shipped reference data in ``datasets/``, as pandas tables in SI units.

Each loader reads one file listed in ``datasets/manifest.toml`` (which gives its
original reference, public source, checksum, columns and licence) and returns a
DataFrame whose column names carry their units. Diameters in km in the files become
metres here. The folder is found next to the package (a source checkout or an
editable install); the environment variable ``CTEM_DATASETS`` overrides it.
"""

from __future__ import annotations

import hashlib
import os
import tomllib
from functools import lru_cache
from pathlib import Path

import numpy as np
import pandas as pd

from ctem.errors import UserError

KM_M = 1000.0  # metres per kilometre

#: Area of the Moon's surface used by the CTEM global runs and the LOLA catalog [m^2]
#: (3.8e7 km^2, ../shared/data/PROVENANCE.md).
MOON_AREA_M2 = 3.8e7 * KM_M**2


def data_dir() -> Path:
    """The folder of the shipped data files."""
    env = os.environ.get("CTEM_DATASETS")
    if env:
        return Path(env)
    here = Path(__file__).resolve().parent
    for cand in (here.parent / "datasets", here / "data"):
        if (cand / "manifest.toml").is_file():
            return cand
    raise UserError("datasets: folder not found next to the ctem package; set CTEM_DATASETS")


@lru_cache(maxsize=1)
def manifest() -> dict[str, dict]:
    """The manifest entries keyed by file name."""
    data = tomllib.loads((data_dir() / "manifest.toml").read_text())
    return {entry["name"]: entry for entry in data["file"]}


def path(name: str) -> Path:
    """Path of a shipped file, by its name in the manifest."""
    if name not in manifest():
        raise UserError(f"datasets: unknown file {name!r}; known: {', '.join(manifest())}")
    return data_dir() / name


def sha256(name: str) -> str:
    """SHA-256 of a shipped file (hex)."""
    return hashlib.sha256(path(name).read_bytes()).hexdigest()


def verify() -> dict[str, bool]:
    """Check every file against its manifest checksum; returns name -> ok."""
    return {name: sha256(name) == entry["sha256"] for name, entry in manifest().items()}


def lola_catalog():
    """The LOLA large lunar crater catalog (Head et al. 2010; Kadish et al. 2011).

    Returns
    -------
    DataFrame with columns ``longitude_deg`` (E, -180..180), ``latitude_deg``,
    ``diameter_m``; 5185 craters with D >= 20 km over the whole Moon
    (:data:`MOON_AREA_M2`).
    """
    t = pd.read_csv(path("LolaLargeLunarCraterCatalog.csv"))
    return pd.DataFrame({"longitude_deg": t["Lon"], "latitude_deg": t["Lat"],
                         "diameter_m": t["Diam_km"] * KM_M})


def highlands_diameters():
    """Crater diameters of the lunar highlands outside the maria and SPA (the paper's
    regional data set, about 2e7 km^2). DataFrame with ``diameter_m``."""
    t = pd.read_csv(path("NonMareNonSpa-Highlands.csv"))
    return pd.DataFrame({"diameter_m": t.iloc[:, 0].to_numpy(float) * KM_M})


def _table(name, columns, **kw):
    arr = np.loadtxt(path(name), **kw)
    return pd.DataFrame(arr, columns=columns)


def lola_binned():
    """Binned R-plot of the LOLA catalog: ``bin_low_m``, ``r``, ``n``."""
    return _table("LOLASethCraterCatalogv8gt20-binned.dat", ["bin_low_m", "r", "n"])


def impactor_velocities():
    """Impact speeds of main-belt asteroids on the Moon (Minton & Malhotra 2010; Yue et al. 2013).

    Returns
    -------
    DataFrame with ``velocity_m_s``, ``weight`` (histogram weight) and
    ``cumulative_fraction``; the weighted RMS speed is 18.3 km/s.
    """
    return _table("lunar-MBA-impactor-velocities.dat", ["velocity_m_s", "weight", "cumulative_fraction"])


def lunar_production():
    """The lunar impactor production population of the 2015-era CTEM runs.

    DataFrame with ``impactor_diameter_m`` and ``cumulative_number_per_m2_yr``
    (impactors larger than D per m^2 per year).
    """
    return _table("MintonLunarProduction.dat", ["impactor_diameter_m", "cumulative_number_per_m2_yr"])


def marchi2014_sfd():
    """Main-belt asteroid SFD of Marchi et al. (2014): ``asteroid_diameter_m``,
    ``cumulative_number`` (whole belt)."""
    t = _table("Marchi2014_SFD.txt", ["asteroid_diameter_km", "cumulative_number"])
    t.insert(0, "asteroid_diameter_m", t.pop("asteroid_diameter_km") * KM_M)
    return t


def sinus_medii_binned():
    """Gault (1970) Sinus Medii counts, binned: ``diameter_m``, ``r``, ``n`` (digitised)."""
    return _table("SinusMedii-data-binned.dat", ["diameter_m", "r", "n"])


def strom_highlands():
    """Strom et al. (2005) frontside highlands R-plot: ``bin_low_m``, ``r``,
    ``n_cumulative`` (scaled to 3.8e7 km^2), ``r_sigma`` (1-sigma of R)."""
    return _table("Strom-frontside-highlands.csv", ["bin_low_m", "r", "n_cumulative", "r_sigma"])


def lunar_basins():
    """Lunar basins with ages: ``diameter_m``, ``impact_velocity_m_s``,
    ``impact_angle_deg``, ``x_offset_m``, ``y_offset_m`` (the file's header says km but
    the values are metres), ``age_yr``."""
    t = _table("basins.in", ["diameter_m", "impact_velocity_m_s", "impact_angle_deg", "x_offset_m",
                             "y_offset_m", "age_ga"], comments="#")
    t["age_yr"] = t.pop("age_ga") * 1e9
    return t


__all__ = [
    "KM_M", "MOON_AREA_M2", "data_dir", "manifest", "path", "sha256", "verify", "lola_catalog",
    "highlands_diameters", "lola_binned", "impactor_velocities", "lunar_production", "marchi2014_sfd",
    "sinus_medii_binned", "strom_highlands", "lunar_basins",
]
