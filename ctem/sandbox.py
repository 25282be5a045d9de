"""Scenario presets: the Gault (1970)-style sandbox surfaces of MRF15 Table 1, and Sinus Medii.

Owns the derivation of the sandbox geometry from MRF15 Table 1, the preset configs
(:func:`sandbox_config`, :func:`sinus_medii_config`) and the paper's Table 1 numbers.
Owns no physics: the runs are made by :mod:`ctem.run`.

Geometry from Table 1 (MRF15 Sec. 2.4)
--------------------------------------
The paper gives the grids (2000^2, 500^2, 100^2), the crater densities (10^4 per m^2 on
Terra Alta, 10^5 per m^2 on Mare Nostrum, twice 10^4 on the saturated Terra Alta), the
size classes (0.50, 1.01, 2.05, 4.15, 8.40, 17 cm, and 35 cm on Terra Alta; each class
``k`` times as numerous as the next larger) and, per surface, the smallest counted
crater ``D_min`` and the number of craters produced at or above it, ``N``. It gives no
box width. With ``f(D_min)`` the fraction of the population at or above ``D_min``,

    A = N / (density * f(D_min)),      pixel_size = sqrt(A) / grid.

:func:`implied_geometry` computes this live for each Table 1 row: Terra Alta 2000^2
covers about 64 m^2 (4.0 mm/px), Mare Nostrum 2000^2 about 60 m^2 (3.9 mm/px), Mare
Nostrum 500^2 0.40 m^2 (1.27 mm/px) and 100^2 0.012 m^2 (1.10 mm/px); the smallest
counted crater is then 9-21 px. The presets use the rounded pixel sizes of
:data:`PAPER_PIXEL_SIZE_M`. Other (terrain, grid) pairs interpolate the pixel size
log-log in the grid size between the paper's grids (constant beyond them).

Choices the paper does not fix (stated in every run's config.toml): the target is
Holsapple's dry "sand" at Earth gravity (Gault's sandbox was a laboratory target); the
craters are given by diameter, so each class's impactor is found by inverting the scaling
at a stated vertical impact speed (the default 18.3 km/s); the number of craters is
Poisson with mean ``density * A`` and each crater's class is an independent draw;
``countability.mode = "measure"`` (surfaces for human calibration).
"""

from __future__ import annotations

import math

import numpy as np

from ctem.config import (CountabilityConfig, ImpactorsConfig, OutputConfig, RunSection, SimulationConfig,
                         SurfaceConfig, TallyConfig, TargetConfig)
from ctem.errors import UserError
from ctem.portable import decimal_round
from ctem.production import PowerLawSFD, gault_step_population
from ctem.run.impacts import smallest_impactor_m

#: Sandbox terrain names (Gault 1970; MRF15 Sec. 2.4).
TERRAINS = ("terra-alta", "mare-exemplum", "mare-nostrum")
#: Crater density of each terrain [1/m^2]: MRF15 Sec. 2.4 for Terra Alta (1e4) and Mare
#: Nostrum (1e5); Mare Exemplum is not simulated in the paper, 1e5 is our choice.
DEFAULT_DENSITY_PER_M2 = {"terra-alta": 1e4, "mare-exemplum": 1e5, "mare-nostrum": 1e5}
#: Earth's standard gravity [m/s^2] (BIPM): Gault's sandbox was a laboratory target.
EARTH_GRAVITY_M_S2 = 9.80665

#: MRF15 Table 1: (name, terrain, grid, smallest counted [m], produced, counted, density [1/m^2]).
PAPER_TABLE1 = (
    ("Terra Alta (6:1)", "terra-alta", 2000, 0.0840, 496, 172, 1e4),
    ("Terra Alta (6:1), saturated", "terra-alta", 2000, 0.0840, 969, 184, 2e4),
    ("Mare Nostrum (16:1)", "mare-nostrum", 2000, 0.0415, 1468, 281, 1e5),
    ("Mare Nostrum (16:1)", "mare-nostrum", 500, 0.0205, 157, 74, 1e5),
    ("Mare Nostrum (16:1)", "mare-nostrum", 100, 0.0101, 75, 28, 1e5),
)

#: Pixel sizes chosen for the paper's surfaces [m], (terrain, grid) -> px: the implied
#: values of :func:`implied_geometry` rounded (tests hold them within 5 %).
PAPER_PIXEL_SIZE_M = {
    ("terra-alta", 2000): 4.0e-3,
    ("mare-nostrum", 2000): 3.9e-3,
    ("mare-nostrum", 500): 1.25e-3,
    ("mare-nostrum", 100): 1.1e-3,
}


def population(terrain: str):
    """The Gault step population of a terrain (:func:`ctem.production.gault_step_population`)."""
    if terrain not in TERRAINS:
        raise UserError(f"sandbox: terrain must be one of {', '.join(TERRAINS)} (got {terrain!r})")
    return gault_step_population(terrain)


def implied_geometry():
    """Box area and pixel size implied by each MRF15 Table 1 row (module docstring).

    Returns
    -------
    list of dict
        Per row: ``name, terrain, grid, smallest_counted_m, produced, counted,
        density_per_m2, fraction_at_least`` [dimensionless], ``area_m2``,
        ``pixel_size_m``, ``smallest_counted_px``.

    Examples
    --------
    >>> rows = implied_geometry()
    >>> round(rows[0]["area_m2"], 1), round(rows[0]["pixel_size_m"] * 1e3, 2)
    (64.6, 4.02)
    """
    out = []
    for name, terrain, grid, d_min_m, produced, counted, density in PAPER_TABLE1:
        pop = population(terrain)
        # 0.1% below the printed size: the printed sizes are the class sizes, rounded
        frac = float(pop.cumulative_fraction_at_least(0.999 * d_min_m))
        area = produced / (density * frac)
        px = math.sqrt(area) / grid
        out.append({"name": name, "terrain": terrain, "grid": grid, "smallest_counted_m": d_min_m,
                    "produced": produced, "counted": counted, "density_per_m2": density,
                    "fraction_at_least": frac, "area_m2": area, "pixel_size_m": px,
                    "smallest_counted_px": d_min_m / px})
    return out


def sandbox_pixel_size_m(terrain: str, grid: int) -> float:
    """Pixel size [m] of a sandbox surface: the paper's where it exists, else interpolated.

    Examples
    --------
    >>> sandbox_pixel_size_m("mare-nostrum", 500)
    0.00125
    >>> round(sandbox_pixel_size_m("terra-alta", 100) * 1e3, 2)
    1.1
    """
    if (terrain, grid) in PAPER_PIXEL_SIZE_M:
        return PAPER_PIXEL_SIZE_M[(terrain, grid)]
    big = PAPER_PIXEL_SIZE_M[("terra-alta", 2000)] if terrain == "terra-alta" \
        else PAPER_PIXEL_SIZE_M[("mare-nostrum", 2000)]
    grids = np.log([100.0, 500.0, 2000.0])
    px = np.log([PAPER_PIXEL_SIZE_M[("mare-nostrum", 100)], PAPER_PIXEL_SIZE_M[("mare-nostrum", 500)],
                 big])
    # rounded to 12 digits so that every CPU gives the same literal (ctem.portable)
    return decimal_round(float(np.exp(np.interp(math.log(grid), grids, px))))


def sandbox_config(terrain: str, grid: int, *, seed: int = 1, crater_density_per_m2=None,
                   pixel_size_m=None, velocity_m_s=None) -> SimulationConfig:
    """The run config of a Gault-style sandbox surface (module docstring).

    Parameters
    ----------
    terrain : {"terra-alta", "mare-exemplum", "mare-nostrum"}
    grid : int
        Pixels per side.
    seed : int
    crater_density_per_m2 : float, optional
        Craters per m^2 (default :data:`DEFAULT_DENSITY_PER_M2`; 2e4 gives the saturated
        Terra Alta).
    pixel_size_m : float, optional
        Override of :func:`sandbox_pixel_size_m`.
    velocity_m_s : float, optional
        Stated impact speed of the inversion to impactors.

    Examples
    --------
    >>> cfg = sandbox_config("mare-nostrum", 100)
    >>> cfg.surface.pixel_size_m, cfg.impactors.class_ratio, cfg.countability.mode
    (0.0011, 16.0, 'measure')
    """
    pop = population(terrain)
    if not (isinstance(grid, (int, np.integer)) and 8 <= grid <= 20000):
        raise UserError(f"grid: must be an integer in [8, 20000] (got {grid!r})")
    density = DEFAULT_DENSITY_PER_M2[terrain] if crater_density_per_m2 is None \
        else float(crater_density_per_m2)
    if not (math.isfinite(density) and density >= 0):
        raise UserError(f"crater_density_per_m2: must be >= 0 (got {crater_density_per_m2!r})")
    px = sandbox_pixel_size_m(terrain, int(grid)) if pixel_size_m is None else float(pixel_size_m)
    imp = {"population": "gault-steps", "class_diameters_m": list(pop.diameters_m[::-1]),
           "class_ratio": pop.k, "density_per_m2": density, "velocity": "fixed", "angle": "vertical"}
    if velocity_m_s is not None:
        imp["velocity_m_s"] = float(velocity_m_s)
    return SimulationConfig(
        surface=SurfaceConfig(grid_size=int(grid), pixel_size_m=px),
        target=TargetConfig(preset="sand", gravity_m_s2=EARTH_GRAVITY_M_S2),
        impactors=ImpactorsConfig.from_dict(imp),
        countability=CountabilityConfig(mode="measure"),
        tally=TallyConfig(cadence=10**9, adaptive=False),
        run=RunSection(seed=int(seed)),
    )


#: Sinus Medii test (MRF15 Sec. 2.4 end, Fig. 8): grid of the stored input (MintonGroup/CTEM
#: trunk/idl/ctem.in@8630aab, ``gridsize 1000``), the paper's grid, pixel size [m], impactor slope.
SINUS_MEDII_GRID = 1000
SINUS_MEDII_PAPER_GRID = 2000
SINUS_MEDII_PIXEL_SIZE_M = 3.6
SINUS_MEDII_SLOPE = 3.25
#: Exposure of the test (our choice): impactors larger than 1 m per km^2. The paper gives none,
#: and the stored input's production file is not stored with it. The real mare has had far more:
#: Neukum et al. (2001)'s chronology gives N(>1 km craters) = 0.008-0.017 per km^2 at the mare's
#: 3.63-3.79 Gyr, and the test's own law (N ~ D_i^-3.25, 60 m impactors for a 1 km crater in the
#: bedrock) carries that to some 5000-11000 impactors above 1 m per km^2. What the test needs is
#: the equilibrium plateau, so the exposure is one at which its own criterion holds on the
#: default 1000^2 grid (``ctem.validate``: the last two quarters of the run agree within their
#: scatter; docs/validation.md): 420, 1.5 times the first choice (seed 1: quarters 0.041 /
#: 0.057 / 0.0611 / 0.0611, R flat while the tracked craters double; exposures between the two
#: were not tried). The first choice, 280, left the 1000^2 and 2000^2 runs 3 % short of the
#: plateau in their last quarter (0.0584 -> 0.0602 on 2000^2), a creep that the larger scatter
#: of 512^2 hides. In the regolith 420 makes about 75 craters larger than 60 m
#: per km^2, 9 times Gault's equilibrium density there (R 0.057: N(>60 m) = R / (2 D^2) = 8 per
#: km^2); from the two-layer cutoff (0.030 m) it is 3.6e7 impacts per km^2, 1.9e9 on the paper's
#: 2000^2.
SINUS_MEDII_IMPACTORS_OVER_1M_PER_KM2 = 420.0
#: Craters below this final diameter [m] (2 px, in the layer that makes them largest) are formed
#: but not tracked: the test counts from 11 m, and a 2000^2 run forms some 8e8 craters.
SINUS_MEDII_TRACK_MIN_DIAMETER_M = 7.2
#: Tallies over a run (a fixed cadence: our choice).
SINUS_MEDII_NUM_TALLIES = 200
#: Tallies between two checkpoints: a checkpoint at every tenth of the run, so that an
#: interrupted test (an hour or more on the paper's grid) continues with ``--resume``
#: and loses at most a tenth (our choice; a checkpoint of the 1000^2 state is some
#: 160-250 MB and takes under a second to write).
SINUS_MEDII_TALLIES_PER_CHECKPOINT = 20


def sinus_medii_config(*, grid: int = SINUS_MEDII_GRID, pixel_size_m: float = SINUS_MEDII_PIXEL_SIZE_M,
                       num_impacts: int | None = None, seed: int = 1, layered: bool = True,
                       impactors_over_1m_per_km2: float = SINUS_MEDII_IMPACTORS_OVER_1M_PER_KM2) -> SimulationConfig:
    """The Sinus Medii equilibrium test: ``N(>D_i) ~ D_i^-3.25`` impactors on the stored input's target.

    MRF15 Sec. 2.4 (2000^2 px at 3.6 m/px, ``N(>D_i) ~ D_i^-3.25``, "a dry soil model for
    the regolith": mu 0.41, K1 0.24, Ybar 0.18 MPa) and the Sinus Medii input stored with
    the original code (MintonGroup/CTEM trunk/idl/ctem.in@8630aab, "compatible with
    v. 1.1": 1000^2 at 3.6 m/px; a strengthless regolith of 1500 kg/m^3 over a bedrock of
    Ybar 0.18 MPa and 2250 kg/m^3, both mu 0.41, K1 0.24; lunar main-belt speeds, isotropic
    angles).

    With `layered` (default) the target is the stored input's two layers
    (:mod:`ctem.run.layers`: a crater forms in the regolith unless its excavation reaches
    below the ejecta cover, which starts at 0); without, the paper's one reading, a single
    "dry-soil" layer (1500 kg/m^3, Ybar 0.18 MPa). Either way the impactors start at the
    original cutoff (``min_diameter_rule = "one-pixel-crater"``: 0.030 m on two layers,
    0.068 m on dry soil) and end at side/200. The input's production file
    (``impfile MintonLunarProduction.dat``) is not used: the paper states the power law.
    Craters below :data:`SINUS_MEDII_TRACK_MIN_DIAMETER_M` are formed but not tracked; the
    tallies run at a fixed cadence, :data:`SINUS_MEDII_NUM_TALLIES` over the run, and a
    checkpoint is written every :data:`SINUS_MEDII_TALLIES_PER_CHECKPOINT` tallies. The
    default `num_impacts` gives `impactors_over_1m_per_km2` (default
    :data:`SINUS_MEDII_IMPACTORS_OVER_1M_PER_KM2`) over the grid's area: the same exposure
    on either target and any `grid`, at the same pixel size.
    """

    side_m = grid * pixel_size_m
    target = TargetConfig(preset="sinus-medii-bedrock", regolith_preset="sinus-medii-regolith") if layered \
        else TargetConfig(preset="dry-soil")

    def config(num):
        cadence = max(1, int(num) // SINUS_MEDII_NUM_TALLIES)
        return SimulationConfig(
            surface=SurfaceConfig(grid_size=int(grid), pixel_size_m=float(pixel_size_m)),
            target=target,
            impactors=ImpactorsConfig.from_dict({
                "population": "power-law", "slope": SINUS_MEDII_SLOPE, "min_diameter_rule": "one-pixel-crater",
                "max_diameter_m": side_m / 200.0, "num_impacts": int(num), "velocity": "lunar-mba",
                "angle": "isotropic", "track_min_diameter_m": SINUS_MEDII_TRACK_MIN_DIAMETER_M}),
            countability=CountabilityConfig(mode="remove"),
            tally=TallyConfig(cadence=cadence, adaptive=False),
            output=OutputConfig(checkpoint_every=cadence * SINUS_MEDII_TALLIES_PER_CHECKPOINT),
            run=RunSection(seed=int(seed)),
        )

    if num_impacts is None:
        if side_m / 200.0 <= 1.0:  # the exposure is set by the impactors above 1 m: there must be some
            smallest = int(np.floor(200.0 / float(pixel_size_m))) + 1
            raise UserError(f"grid: must be at least {smallest} at {float(pixel_size_m):g} m/px for the Sinus Medii "
                            f"exposure (impactors up to side/200 = {side_m / 200.0:.3g} m hold none above 1 m); "
                            f"got {int(grid)} (or set the number of impacts)")
        cfg = config(0)
        sfd = PowerLawSFD(exponent=SINUS_MEDII_SLOPE, d_min_m=smallest_impactor_m(cfg, cfg.target.resolve()),
                          d_max_m=side_m / 200.0)
        num_impacts = round(float(impactors_over_1m_per_km2) * side_m * side_m / 1e6
                            / float(sfd.fraction_larger(1.0)))
    return config(num_impacts)


def preset_configs() -> dict:
    """The shipped example configs (``ctem/presets/*.toml``, copied in ``examples/``), by file stem.

    The five MRF15 Table 1 surfaces and the full-size Sinus Medii test; the files are
    these configs written with :func:`ctem.config.to_toml` (a test keeps them equal).
    """
    out = {}
    for name, terrain, grid, _, _, _, density in PAPER_TABLE1:
        stem = f"{terrain}-{grid}" + ("-saturated" if "saturated" in name else "")
        out[stem] = sandbox_config(terrain, grid, crater_density_per_m2=density, seed=1)
    out["sinus-medii"] = sinus_medii_config()
    return out


__all__ = ["preset_configs", "TERRAINS", "DEFAULT_DENSITY_PER_M2", "PAPER_TABLE1", "PAPER_PIXEL_SIZE_M",
           "population", "implied_geometry", "sandbox_pixel_size_m", "sandbox_config",
           "sinus_medii_config", "SINUS_MEDII_GRID", "SINUS_MEDII_PAPER_GRID", "SINUS_MEDII_PIXEL_SIZE_M",
           "SINUS_MEDII_SLOPE", "SINUS_MEDII_IMPACTORS_OVER_1M_PER_KM2", "SINUS_MEDII_TRACK_MIN_DIAMETER_M",
           "SINUS_MEDII_NUM_TALLIES"]
