"""``[impactors]``: the random impact population of a run (:class:`ImpactorsConfig`).

Re-exported by :mod:`ctem.config`, the public module; import it from there. Its methods
that read the production and speed files import :mod:`ctem.io` and
:mod:`ctem.production` inside the method: this module sits with :mod:`ctem.config`,
left of both in the package's import layering (``ctem/__init__.py``), so that ``import
ctem.config`` does not load numba or pandas.
"""

from __future__ import annotations

import typing
from dataclasses import dataclass

from ctem.config_sections import Section
from ctem.errors import UserError
from ctem.schema import param

#: Impactor populations of ``[impactors] population``.
POPULATIONS = ("power-law", "gault-steps", "tabulated")
#: Velocity models of ``[impactors] velocity``.
VELOCITY_MODELS = ("fixed", "lunar-mba", "file")
#: Angle models of ``[impactors] angle``.
ANGLE_MODELS = ("isotropic", "vertical", "fixed")
#: Treatments of craters below the resolution (``[impactors] subresolution``).
SUBRESOLUTION_MODES = ("skip", "diffuse")
#: Rules for the smallest impactor (``[impactors] min_diameter_rule``).
MIN_DIAMETER_RULES = ("given", "one-pixel-crater")
#: rms speed of the shipped lunar main-belt impact speeds (datasets, 18.3 km/s); the default
#: stated speed at which craters given by diameter are inverted to impactors.
LUNAR_RMS_VELOCITY_M_S = 18300.0
#: Basin scalings of ``[impactors] basin_variant`` (:func:`ctem.scaling.basin_final_diameter_m`):
#: MRF15 Eqs. 12-14 as printed, or as the original code evaluates them.
BASIN_VARIANTS = ("paper", "as-coded")


@dataclass(frozen=True, kw_only=True)
class ImpactorsConfig(Section):
    """``[impactors]``: the random impact population of a run.

    Sizes come from one of three populations:

    * ``power-law``: cumulative ``N(>D) ~ D^-slope`` between ``min_diameter_m`` and
      ``max_diameter_m`` (of impactors or of craters, see ``size_of``);
    * ``gault-steps``: discrete classes ``class_diameters_m`` (largest first), each
      class ``class_ratio`` (Gault's ``k``) times as numerous as the next larger one
      (Gault 1970; MRF15 Sec. 2.4);
    * ``tabulated``: a production file of two columns, impactor diameter [m] and the
      cumulative number larger than it per m^2 (per unit time, times ``exposure``);
      the default file is the shipped 2015-era lunar production.

    How many: ``num_impacts``, or ``density_per_m2`` (impacts per m^2 at or above the
    smallest size), or ``npf_per_m2`` (N_pf, impactors larger than 10 km per m^2, MRF15
    Sec. 3), or for ``tabulated`` the ``exposure`` multiplying the table. The actual count
    is a Poisson draw around the mean (except ``num_impacts``).
    Craters given by diameter (``size_of = "crater"``, ``gault-steps`` and
    ``[[craters]]`` with ``diameter_m``) get their impactor by inverting the scaling at
    ``velocity_m_s`` and a vertical impact, stated in the run's config.toml.
    """

    _section: typing.ClassVar[str] = "impactors"
    population: str = param("power-law", doc="size population", choices=POPULATIONS)
    size_of: str = param("impactor", doc="the diameters of the population are of 'impactor's or "
                         "final 'crater's", choices=("impactor", "crater"))
    slope: float = param(3.25, doc="power-law cumulative exponent p of N(>D) ~ D^-p (MRF15 Sinus "
                         "Medii: 3.25)", gt=0.0, le=10.0)
    min_diameter_m: float | None = param(None, doc="smallest diameter of the power law / table",
                                         unit="m", gt=0.0)
    max_diameter_m: float | None = param(None, doc="largest diameter of the power law / table",
                                         unit="m", gt=0.0)
    class_diameters_m: tuple[float, ...] = param((), doc="gault-steps: class diameters, largest "
                                                 "first", unit="m", gt=0.0)
    class_ratio: float = param(6.0, doc="gault-steps: each class is this many times as numerous "
                               "as the next larger one (Gault's k)", ge=1.0, le=1000.0)
    file: str | None = param(None, doc="tabulated: production file (impactor diameter m, N(>D) "
                             "per m^2 [per unit time])", path=True)
    exposure: float = param(1.0, doc="tabulated: multiplier of the table's N(>D) (e.g. years)",
                            gt=0.0)
    num_impacts: int | None = param(None, doc="number of random impacts (the paper's 2000^2 Sinus Medii "
                                    "test has 1.24e9)", ge=0, le=10**12)
    density_per_m2: float | None = param(None, doc="random impacts per m^2 at or above the "
                                         "smallest size", unit="1/m^2", ge=0.0)
    npf_per_m2: float | None = param(None, doc="N_pf: impactors larger than 10 km per m^2 (MRF15 Sec. 3; "
                                     "sets the count through the population's shape)", unit="1/m^2", ge=0.0)
    velocity: str = param("lunar-mba", doc="impact speeds: 'fixed' (velocity_m_s), 'lunar-mba' "
                          "(shipped distribution) or 'file'", choices=VELOCITY_MODELS)
    velocity_m_s: float = param(LUNAR_RMS_VELOCITY_M_S, doc="fixed impact speed, and the stated "
                                "speed of the inversion of craters given by diameter", unit="m/s",
                                gt=0.0, le=1e6)
    velocity_file: str | None = param(None, doc="speed distribution: columns v (m/s), weight, "
                                      "cumulative fraction", path=True)
    angle: str = param("isotropic", doc="impact angles: 'isotropic' (sin^2 law, most likely 45), "
                       "'vertical' or 'fixed'", choices=ANGLE_MODELS)
    angle_deg: float = param(45.0, doc="fixed impact angle from the horizontal", unit="deg",
                             gt=0.0, le=90.0)
    min_crater_px: float = param(1.0, doc="craters below this diameter whose ejecta also stays "
                                 "below min_ejecta_px leave no resolvable mark (CTEM v1.1: 1)",
                                 unit="px", ge=0.0, le=100.0)
    min_ejecta_px: float = param(1.5, doc="ejecta reach below which it has no effect (CTEM v1.1 "
                                 "SMALLESTEJECTA: 1.5)", unit="px", ge=0.0, le=100.0)
    subresolution: str = param("skip", doc="craters that leave no resolvable mark: 'skip' them, "
                               "or 'diffuse' them as background diffusion at each tally",
                               choices=SUBRESOLUTION_MODES)
    min_diameter_rule: str | None = param(None, doc="'given': min_diameter_m (the default); "
                                          "'one-pixel-crater': the smallest impactor that makes a 1 px crater "
                                          "at the population's highest speed, vertical, in the weaker target "
                                          "layer (the original code's cutoff, ctem.run.layers)",
                                          choices=MIN_DIAMETER_RULES)
    track_min_diameter_m: float | None = param(None, doc="craters smaller than this (in the layer that makes "
                                               "them largest) are formed but not tracked: no id, tags or "
                                               "truth.csv row, counted in run.json (num_untracked); default: "
                                               "track every crater", unit="m", gt=0.0)
    max_crater_diameter_m: float | None = param(None, doc="random impacts whose final crater is larger than "
                                                "this (in the layer that makes it largest) are not formed: no "
                                                "crater, no truth.csv row, counted in run.json "
                                                "(num_over_max_crater); MRF15 Sec. 3.1's regional runs: 628e3; "
                                                "default: no limit", unit="m", gt=0.0)
    basin_variant: str | None = param(None, doc="basin scaling of impactors above 35 km (MRF15 Eqs. 12-14), "
                                      "random and [[craters]] alike: 'paper' as printed (the default), "
                                      "'as-coded' as the original code evaluates them, about 1.4 times larger "
                                      "basins (ctem.scaling.basin_final_diameter_m)", choices=BASIN_VARIANTS)
    velocity_median_m_s: float | None = param(None, doc="shift the speed distribution ('lunar-mba' or 'file') "
                                              "by a constant, its shape kept, so that its median is this "
                                              "(ctem.production.VelocityDistribution.with_median; MRF15 Sec. "
                                              "3.3's E-belt: 21000); default: the distribution as given",
                                              unit="m/s", gt=0.0, le=1e6)

    def validate(self):
        given = [k for k in ("num_impacts", "density_per_m2", "npf_per_m2") if getattr(self, k) is not None]
        if len(given) > 1:
            raise UserError(f"impactors: give one of num_impacts, density_per_m2, npf_per_m2 (got {', '.join(given)})")
        if self.npf_per_m2 is not None and self.crater_sizes:
            raise UserError("impactors.npf_per_m2: needs a population of impactor sizes (size_of = 'impactor')")
        if self.min_diameter_rule == "one-pixel-crater":
            if self.crater_sizes:
                raise UserError("impactors.min_diameter_rule: 'one-pixel-crater' needs a population of impactor "
                                "sizes (size_of = 'impactor', not gault-steps)")
            if self.min_diameter_m is not None:
                raise UserError("impactors.min_diameter_m: give either min_diameter_m or min_diameter_rule = "
                                "'one-pixel-crater', not both")
        if self.population == "power-law":
            if self.max_diameter_m is None or (self.min_diameter_m is None and not self.min_from_rule):
                raise UserError("impactors.min_diameter_m: power-law needs min_diameter_m (or min_diameter_rule = "
                                "'one-pixel-crater') and max_diameter_m")
        if self.min_diameter_m is not None and self.max_diameter_m is not None \
                and not self.max_diameter_m > self.min_diameter_m:
            raise UserError(f"impactors.max_diameter_m: must be > min_diameter_m "
                            f"({self.min_diameter_m}) (got {self.max_diameter_m})")
        if self.population == "gault-steps":
            d = self.class_diameters_m
            if not d:
                raise UserError("impactors.class_diameters_m: gault-steps needs at least one class")
            if any(not d[i] > d[i + 1] for i in range(len(d) - 1)):
                raise UserError("impactors.class_diameters_m: must be strictly decreasing (largest first)")
        elif self.class_diameters_m:
            raise UserError("impactors.class_diameters_m: only for population = 'gault-steps'")
        if self.population != "tabulated" and self.file is not None:
            raise UserError("impactors.file: only for population = 'tabulated'")
        if self.velocity == "file" and self.velocity_file is None:
            raise UserError("impactors.velocity_file: required with velocity = 'file'")
        if self.velocity_median_m_s is not None and (self.velocity == "fixed" or self.crater_sizes):
            raise UserError("impactors.velocity_median_m_s: needs a speed distribution (velocity = 'lunar-mba' or "
                            "'file') and a population of impactor sizes (size_of = 'impactor', not gault-steps)")
        self._check_tables()

    def _check_tables(self):
        """Read the production and speed files now, so that a bad file is refused at load time
        (one line naming the key and the file) rather than in the middle of a run."""
        # function-local: ctem.io and ctem.production sit right of the config in the import layering
        # and load pandas and numba (module docstring); `import ctem.config` must stay light
        from ctem import io, production  # noqa: PLC0415

        if self.file is not None:
            arr = io.read_number_columns(self.file, names=("diameter_m", "cumulative_number_per_m2"),
                                         what="impactors.file")
            _table_check("impactors.file", self.file, lambda: production.TabulatedSFD(
                diameters_m=arr[:, 0], cumulative_number=arr[:, 1]))
        if self.velocity_file is not None:
            arr = io.read_number_columns(self.velocity_file, names=("velocity_m_s", "weight"),
                                         what="impactors.velocity_file")
            _table_check("impactors.velocity_file", self.velocity_file, lambda: production.VelocityDistribution(
                velocity_m_s=arr[:, 0], weight=arr[:, 1]))
        if self.velocity_median_m_s is not None:  # the shifted speeds must stay > 0
            try:
                if self.velocity == "file":
                    production.VelocityDistribution(velocity_m_s=arr[:, 0], weight=arr[:, 1]).with_median(
                        self.velocity_median_m_s)
                else:
                    production.VelocityDistribution.from_table(median_m_s=self.velocity_median_m_s)
            except UserError as exc:
                raise UserError(f"impactors.velocity_median_m_s: {self.velocity_median_m_s:g} m/s shifts the "
                                f"speeds below 0 ({exc})") from None

    @property
    def basin_scaling(self) -> str:
        """The ``basin_variant`` of :func:`ctem.scaling.scale_impactors` (``"paper"`` unless given)."""
        return self.basin_variant or "paper"

    @property
    def min_from_rule(self) -> bool:
        """True when the smallest impactor comes from ``min_diameter_rule = 'one-pixel-crater'``."""
        return self.min_diameter_rule == "one-pixel-crater"

    @property
    def crater_sizes(self) -> bool:
        """True when the population's diameters are final crater diameters."""
        return self.population == "gault-steps" or self.size_of == "crater"


def _table_check(key: str, path, build):
    """Call `build` (which checks a table read from `path`); name `key` and `path` in its error."""
    try:
        build()
    except UserError as exc:
        raise UserError(f"{key}: {path}: {exc}") from None


__all__ = ["ImpactorsConfig", "POPULATIONS", "VELOCITY_MODELS", "ANGLE_MODELS", "SUBRESOLUTION_MODES",
           "MIN_DIAMETER_RULES", "LUNAR_RMS_VELOCITY_M_S", "BASIN_VARIANTS"]
