"""Every parameter dataclass of a run, and loading them from TOML.

Configs are TOML files (``tomllib``) parsed into frozen, keyword-only dataclasses
whose field names carry their units. Loading is strict:

* an unknown section or key is an error, with a "did you mean" suggestion;
* every number is range-checked and every path is checked;
* every error is one line naming the field (``surface.pixel_size_m``) and the
  allowed range, raised as :class:`ctem.errors.UserError`;
* types are strict (:func:`ctem.schema.check_value`): a string or a boolean is never a
  number, an array needs numbers element by element.

Refused at load rather than warned about (issue 13): a ``[[craters]]`` centre outside
``[0, side)`` (it used to be wrapped silently), a crater given by a basin-sized
diameter (a run inverts those without a thermal profile), a pixel below
:data:`MIN_PIXEL_SIZE_M` (1e-30 m used to skip every impact and exit 0), and production
or speed files that do not read as their tables. A config whose grids cannot fit in
memory is refused by :func:`check_memory`, which the run calls before allocating.

A field is declared with :func:`param`, which records its unit, description and
allowed range in the field metadata; :class:`Section` validates them in
``__post_init__`` and reads/writes plain dicts. The minimal schema of
``../shared/interfaces.md`` is:

``[surface]`` grid_size, pixel_size_m; ``[target]`` preset or explicit parameters;
``[[craters]]`` explicit craters; ``[impactors]`` the random population;
``[countability]`` mode and file; ``[run]`` seed. The engine extends it with
``[ejecta]``, ``[degradation]``, ``[tally]``, ``[output]``, more ``[run]`` keys and
``[provenance]`` (written by ``ctem run`` into the resolved ``config.toml``, so that
file loads again as a config). Every key, unit and range: :func:`describe_all`.
"""

from __future__ import annotations

import dataclasses
import math
import os
import typing
from dataclasses import dataclass, field
from pathlib import Path

from ctem.errors import UserError
from ctem.schema import base_type, check_keys, check_value, param, range_text, suggest
from ctem.schema import read_toml as schema_read_toml

def _as_toml_data(v):
    """A config value as TOML-ready data: sections become dicts, tuples lists."""
    if isinstance(v, Section):
        return v.to_dict()
    if isinstance(v, tuple):
        return [_as_toml_data(x) for x in v]
    return v


def fields_to_dict(obj, *, drop_empty: bool = False) -> dict:
    """The dataclass `obj` as a TOML-ready dict; None values (and, with `drop_empty`,
    empty lists and tables) are left out."""
    out = {}
    for f in dataclasses.fields(obj):
        v = getattr(obj, f.name)
        if v is None:
            continue
        value = _as_toml_data(v)
        if drop_empty and value in ([], {}):
            continue
        out[f.name] = value
    return out


_MISSING = dataclasses.MISSING


def _existing_file(name: str, value: str, base_dir: Path | None) -> str:
    """The resolved path of the file `value` names (relative to `base_dir`), or a UserError."""
    try:
        p = Path(value).expanduser()
        if not p.is_absolute() and base_dir is not None:
            p = base_dir / p
        found = p.is_file()
    except (ValueError, OSError, RuntimeError) as exc:  # NUL byte, unknown ~user, too long
        raise UserError(f"{name}: {value!r} is not a usable path ({exc.__class__.__name__})") from None
    if not found:
        what = "is a folder, not a file" if p.is_dir() else "does not exist"
        raise UserError(f"{name}: file {value!r} {what} (looked at {p})")
    return str(p.resolve())


class Section:
    """Mixin for config dataclasses: validation, ``from_dict`` and ``to_dict``.

    Subclasses are ``@dataclass(frozen=True, kw_only=True)`` with fields declared by
    :func:`param` (or nested :class:`Section` fields, or tuples of them). Their
    ``_section`` class attribute names them in error messages.
    """

    _section: typing.ClassVar[str] = ""

    def __post_init__(self):
        hints = typing.get_type_hints(type(self))
        for f in dataclasses.fields(self):
            if not f.metadata:
                continue
            value = check_value(self._name(f.name), getattr(self, f.name), hints[f.name], f.metadata)
            object.__setattr__(self, f.name, value)
        self.validate()

    def validate(self):
        """Cross-field checks; override in subclasses (raise UserError)."""

    @classmethod
    def _name(cls, key):
        return f"{cls._section}.{key}" if cls._section else key

    @classmethod
    def from_dict(cls, data, *, base_dir: Path | None = None, where: str | None = None):
        """Build the section from a parsed TOML table, rejecting unknown keys."""
        where = where or cls._section
        hints = typing.get_type_hints(cls)
        fields = {f.name: f for f in dataclasses.fields(cls) if f.init}
        check_keys(where, data, fields)
        for name, f in fields.items():
            if f.default is _MISSING and f.default_factory is _MISSING and name not in data:
                raise UserError(f"{where}.{name}: is required ({f.metadata.get('doc', name)})")
        kwargs = {}
        for key, value in data.items():
            tp = hints[key]
            base, _ = base_type(tp)
            origin = typing.get_origin(base)
            if isinstance(base, type) and issubclass(base, Section):
                kwargs[key] = base.from_dict(value, base_dir=base_dir, where=f"{where}.{key}")
            elif origin is tuple and typing.get_args(base) and isinstance(typing.get_args(base)[0], type) \
                    and issubclass(typing.get_args(base)[0], Section):
                item = typing.get_args(base)[0]
                if not isinstance(value, list):
                    raise UserError(f"{where}.{key}: must be an array of tables")
                kwargs[key] = tuple(item.from_dict(v, base_dir=base_dir, where=f"{where}.{key}[{i}]")
                                    for i, v in enumerate(value))
            elif fields[key].metadata.get("path") and isinstance(value, str):
                kwargs[key] = _existing_file(f"{where}.{key}", value, base_dir)
            else:  # checked, tuples included, by check_value in __post_init__
                kwargs[key] = value
        try:
            return cls(**kwargs)
        except UserError as exc:
            msg = str(exc)
            if cls._section and where != cls._section and msg.startswith(cls._section):
                msg = where + msg[len(cls._section):]
            raise UserError(msg) from None

    def to_dict(self) -> dict:
        """Return the section as a TOML-ready dict (None values are left out)."""
        return fields_to_dict(self)

    @classmethod
    def describe(cls) -> list[tuple[str, str, str, str]]:
        """Rows (key, unit, allowed range, description) for documentation."""
        rows = []
        for f in dataclasses.fields(cls):
            if f.metadata:
                rng = range_text(f.metadata)
                if f.metadata.get("choices"):
                    rng = " | ".join(map(str, f.metadata["choices"]))
                rows.append((cls._name(f.name), f.metadata.get("unit", ""), rng, f.metadata["doc"]))
        return rows


# ------------------------------------------------------------------ the sections
#: Smallest accepted pixel [m]: 0.1 mm, a tenth of the Gault (1970) sandbox pixels (1.1 mm
#: at 8 px). Below it every crater of any population falls under a pixel or the scaling
#: laws (laboratory sand impacts and larger) no longer apply; a 1e-30 m pixel used to
#: skip every impact and exit 0 with no crater.
MIN_PIXEL_SIZE_M = 1e-4
@dataclass(frozen=True, kw_only=True)
class SurfaceConfig(Section):
    """``[surface]``: the square periodic grid."""

    _section: typing.ClassVar[str] = "surface"
    grid_size: int = param(1000, doc="pixels per side of the square periodic grid", unit="px", ge=8, le=20000)
    pixel_size_m: float = param(6.0, doc="side of one pixel (refused below MIN_PIXEL_SIZE_M = 1e-4 m)",
                                unit="m", gt=0.0, le=1e6)

    def validate(self):
        if self.pixel_size_m < MIN_PIXEL_SIZE_M:
            raise UserError(f"surface.pixel_size_m: must be >= {MIN_PIXEL_SIZE_M:g} (got {self.pixel_size_m!r}); "
                            "smaller pixels than a sand grain are outside the scaling laws' range")

    @property
    def side_m(self) -> float:
        """Side of the domain [m]."""
        return self.grid_size * self.pixel_size_m


@dataclass(frozen=True, kw_only=True)
class TargetConfig(Section):
    """``[target]``: the target material, a preset of ``ctem targets`` or explicit values.

    Explicit values override the preset's; without a preset all of gravity, density,
    k1, mu and strength must be given.
    """

    _section: typing.ClassVar[str] = "target"
    preset: str | None = param(None, doc="material preset name (see `ctem targets`)")
    gravity_m_s2: float | None = param(None, doc="surface gravity", unit="m/s^2", gt=0.0, le=1000.0)
    density_kg_m3: float | None = param(None, doc="target density", unit="kg/m^3", gt=0.0, le=30000.0)
    k1: float | None = param(None, doc="Holsapple (1993) volume-scaling coefficient K1", gt=0.0, le=100.0)
    mu: float | None = param(None, doc="Holsapple (1993) velocity exponent mu", gt=0.0, lt=1.0)
    strength_pa: float | None = param(None, doc="effective target strength Ybar", unit="Pa", ge=0.0, le=1e10)
    impactor_density_kg_m3: float = param(2500.0, doc="impactor density (the paper: 2500)", unit="kg/m^3",
                                          gt=0.0, le=30000.0)
    regolith_preset: str | None = param(None, doc="material preset of a regolith layer over the target "
                                        "material (the bedrock); a crater forms in the regolith unless its "
                                        "excavation (0.1 transient radius) reaches below the ejecta cover "
                                        "(ctem.run.layers); none: one layer")
    regolith_density_kg_m3: float | None = param(None, doc="regolith density (overrides the regolith "
                                                 "preset)", unit="kg/m^3", gt=0.0, le=30000.0)
    regolith_k1: float | None = param(None, doc="regolith K1 (overrides the regolith preset)", gt=0.0, le=100.0)
    regolith_mu: float | None = param(None, doc="regolith mu (overrides the regolith preset)", gt=0.0, lt=1.0)
    regolith_strength_pa: float | None = param(None, doc="regolith strength Ybar (overrides the regolith "
                                               "preset)", unit="Pa", ge=0.0, le=1e10)
    regolith_thickness_m: float | None = param(None, doc="initial regolith cover, uniform (the ejecta cover "
                                               "of the surface; default 0, as the original code)", unit="m",
                                               ge=0.0, le=1e5)

    #: the regolith's material keys (each overrides the regolith preset's value)
    REGOLITH_KEYS: typing.ClassVar[tuple] = ("regolith_density_kg_m3", "regolith_k1", "regolith_mu",
                                             "regolith_strength_pa")

    @property
    def layered(self) -> bool:
        """True when a regolith layer lies over the target material."""
        return self.regolith_preset is not None or any(getattr(self, k) is not None for k in self.REGOLITH_KEYS)

    def validate(self):
        from ctem import scaling  # noqa: PLC0415 (config sits left of scaling; name check only)

        if self.preset is None:
            missing = [k for k in ("gravity_m_s2", "density_kg_m3", "k1", "mu", "strength_pa")
                       if getattr(self, k) is None]
            if missing:
                raise UserError(f"target: give a preset or all of {', '.join(missing)}")
        elif self.preset not in scaling.TARGETS:
            raise UserError(f"target.preset: must be one of {', '.join(scaling.TARGETS)} "
                            f"(got {self.preset!r}){suggest(self.preset, scaling.TARGETS)}")
        if self.regolith_preset is not None and self.regolith_preset not in scaling.TARGETS:
            raise UserError(f"target.regolith_preset: must be one of {', '.join(scaling.TARGETS)} "
                            f"(got {self.regolith_preset!r}){suggest(self.regolith_preset, scaling.TARGETS)}")
        if self.regolith_preset is None and self.layered:
            missing = [k for k in self.REGOLITH_KEYS if getattr(self, k) is None]
            if missing:
                raise UserError(f"target: give a regolith_preset or all of {', '.join(missing)}")
        if self.regolith_thickness_m is not None and not self.layered:
            raise UserError("target.regolith_thickness_m: needs a regolith layer (give regolith_preset)")

    def resolve(self):
        """The :class:`ctem.scaling.Target` of this section (the preset, then explicit overrides)."""
        from ctem import scaling  # noqa: PLC0415

        keys = ("gravity_m_s2", "density_kg_m3", "k1", "mu", "strength_pa")
        values = {}
        if self.preset is not None:
            base = scaling.get_target(self.preset)
            values = {k: getattr(base, k) for k in keys}
        values.update({k: getattr(self, k) for k in keys if getattr(self, k) is not None})
        name = self.preset if self.preset and all(getattr(self, k) is None for k in keys) else "custom"
        return scaling.Target(name=name, **values)


@dataclass(frozen=True, kw_only=True)
class CraterSpec(Section):
    """One ``[[craters]]`` entry: an explicit crater, formed before the random ones.

    Give either ``diameter_m`` (a final diameter) or ``impactor_diameter_m`` with
    ``impact_velocity_m_s`` (and optionally ``impact_angle_deg``).
    """

    _section: typing.ClassVar[str] = "craters"
    x_m: float = param(doc="centre x (column direction)", unit="m")
    y_m: float = param(doc="centre y (row direction)", unit="m")
    diameter_m: float | None = param(None, doc="final rim-to-rim diameter", unit="m", gt=0.0)
    impactor_diameter_m: float | None = param(None, doc="impactor diameter", unit="m", gt=0.0)
    impact_velocity_m_s: float | None = param(None, doc="impact speed", unit="m/s", gt=0.0, le=1e6)
    impact_angle_deg: float = param(90.0, doc="impact angle from the horizontal", unit="deg", gt=0.0, le=90.0)

    def validate(self):
        by_d = self.diameter_m is not None
        by_imp = self.impactor_diameter_m is not None
        if by_d == by_imp:
            raise UserError("craters: give either diameter_m or impactor_diameter_m (exactly one)")
        if by_imp and self.impact_velocity_m_s is None:
            raise UserError("craters.impact_velocity_m_s: required with impactor_diameter_m")


@dataclass(frozen=True, kw_only=True)
class CountabilityConfig(Section):
    """``[countability]``: how tallies treat uncountable craters, and the curves used."""

    _section: typing.ClassVar[str] = "countability"
    mode: str = param("remove", doc="'remove': tallies erase uncountable craters; 'measure': only cookie "
                      "cutting erases", choices=("remove", "measure"))
    file: str | None = param(None, doc="countability TOML file (default: the paper's Eqs. 15-16)", path=True)

    def params(self):
        """The :class:`ctem.countability.CountabilityParams` to use."""
        from ctem.countability import PAPER, load_countability

        return PAPER if self.file is None else load_countability(self.file)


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
    num_impacts: int | None = param(None, doc="number of random impacts", ge=0, le=10**9)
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
        self._check_tables()

    def _check_tables(self):
        """Read the production and speed files now, so that a bad file is refused at load time
        (one line naming the key and the file) rather than in the middle of a run."""
        from ctem import io, production  # noqa: PLC0415 (file contents; config sits left of both)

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


@dataclass(frozen=True, kw_only=True)
class EjectaConfig(Section):
    """``[ejecta]``: ballistic ejecta emplacement and ejecta-blanketing diffusion (MRF15 Sec. 2.3)."""

    _section: typing.ClassVar[str] = "ejecta"
    enabled: bool = param(True, doc="emplace ejecta blankets")
    truncation_radii: float | None = param(None, doc="ejecta modelled out to this many crater radii "
                                           "(CTEM 2024 EJECTA_TRUNCATION; the peer's 4); default: v1.1, "
                                           "3 continuous radii 2.3 R^1.006", gt=1.0, le=100.0)
    blanketing: bool = param(True, doc="diffuse the terrain under fresh ejecta (MRF15 Sec. 2.3.4)")
    soften_factor: float = param(2.5, doc="K_d = soften_factor * b_e * l_px (MRF15 Sec. 2.3.4: "
                                 "2.5)", gt=0.0, le=100.0)


@dataclass(frozen=True, kw_only=True)
class DegradationConfig(Section):
    """``[degradation]``: slope collapse and background diffusion."""

    _section: typing.ClassVar[str] = "degradation"
    slope_collapse: bool = param(True, doc="collapse slopes steeper than critical_slope (CTEM "
                                 "DOCOLLAPSE)")
    rim_blend_exponent: float = param(20.0, doc="exponent p of the rim-blending weight "
                                      "((1.5R - r)/0.5R)^p that pulls old terrain toward a new crater's "
                                      "plane (CTEM 2024: 20, our default; v1.1: 2)", ge=0.0, le=100.0)
    critical_slope: float = param(0.7, doc="critical slope tan(theta) (CTEM CRITSLP: 0.7)",
                                  gt=0.0, le=10.0)
    background_diffusivity_m2: float = param(0.0, doc="uniform diffusion applied to the whole grid "
                                             "at each tally (CTEM v1.1 DIFFUSION_CONST)", unit="m^2",
                                             ge=0.0)
    subresolution_factor: float = param(1.6, doc="diffuse mode: kappa = factor*(D/2)^slope per "
                                        "sub-resolution crater (CTEM SOFTEN_FACTOR, idl/ctem.in)",
                                        ge=0.0, le=1000.0)
    subresolution_slope: float = param(1.8, doc="diffuse mode: exponent of kappa (CTEM "
                                       "SOFTEN_SLOPE)", ge=0.0, le=4.0)


@dataclass(frozen=True, kw_only=True)
class TallyConfig(Section):
    """``[tally]``: tag layers, cookie cutting and the tally cadence (ctem-as-coded 1.3, 1.4)."""

    _section: typing.ClassVar[str] = "tally"
    num_layers: int = param(10, doc="tag layers per pixel (CTEM NUMLAYERS: 10)", ge=1, le=64)
    cookie_cut_ratio: float = param(1.0, doc="a new crater erases the tags of craters smaller than "
                                    "this times its diameter (MRF15: 1; CTEM v1.1 COOKIESIZE: 3)",
                                    ge=0.0, le=100.0)
    cadence: int = param(5000, doc="impacts between tallies, initially (CTEM TALLYSTART)", ge=1,
                         le=10**9)
    adaptive: bool = param(True, doc="adapt the cadence to target_kills_per_px2 (CTEM v1.1)")
    min_cadence: int = param(100, doc="the adaptive cadence never drops below this (v1.1 had no floor, "
                             "which on small grids tallies after every impact)", ge=1)
    target_kills_per_px2: float = param(1e-4, doc="kills per px^2 per tally that the adaptive "
                                        "cadence aims at (CTEM TALLYTARGET)", unit="1/px^2", gt=0.0)
    smallest_countable_px: int = param(10, doc="fewest tagged pixels a crater needs to be measured "
                                       "(CTEM v1.1 SMALLESTCOUNTABLE)", unit="px", ge=1)
    cadence_grid_size: int | None = param(None, doc="cadence and min_cadence count impacts on a grid "
                                          "this many px wide and scale with the grid's area "
                                          "(ctem.tally.area_scaled_cadence); default: impacts as given",
                                          unit="px", ge=1)


@dataclass(frozen=True, kw_only=True)
class OutputConfig(Section):
    """``[output]``: what a run writes besides the interfaces.md files."""

    _section: typing.ClassVar[str] = "output"
    snapshots: int = param(0, doc="number of evenly spaced DEM snapshots (snapshots/dem_NNNN.tif)",
                           ge=0, le=10000)
    rplots: bool = param(True, doc="write R-plot tables and PNGs of produced, tracked and "
                         "countable craters")
    checkpoint_every: int = param(0, doc="impacts between checkpoints (0: none)", ge=0)
    truth_format: str | None = param(None, doc="'csv' (truth.csv) or 'parquet' (truth.parquet); empty: "
                                     "CSV up to 200,000 craters, Parquet above (ctem.io.TRUTH_CSV_MAX_ROWS)",
                                     choices=("csv", "parquet"))


@dataclass(frozen=True, kw_only=True)
class RunSection(Section):
    """``[run]``: the seed, the only entropy of a run, and loop settings."""

    _section: typing.ClassVar[str] = "run"
    seed: int = param(1, doc="seed of numpy.random.default_rng", ge=0, le=2**63 - 1)
    batch_size: int = param(20000, doc="impacts per compiled batch (progress granularity)", ge=1,
                            le=10**8)
    progress: bool = param(True, doc="show a progress bar on stderr")


@dataclass(frozen=True, kw_only=True)
class ProvenanceSection(Section):
    """``[provenance]``: written by ``ctem run`` into the resolved config.toml; ignored on input."""

    _section: typing.ClassVar[str] = "provenance"
    ctem_version: str | None = param(None, doc="package version that wrote the run")
    git_revision: str | None = param(None, doc="git revision of the package, if known")
    command: str | None = param(None, doc="command that made the run")
    crater_inversion: str | None = param(None, doc="how craters given by diameter got impactors")


def read_toml(path) -> dict:
    """Parse a config TOML file, with one-line errors (see :func:`ctem.schema.read_toml`)."""
    return schema_read_toml(path, what="config")


def parse_sections(data: dict, sections: dict, *, base_dir: Path | None, where: str) -> dict:
    """Parse top-level TOML tables with the Section classes in `sections` (name -> class).

    A section whose class is wrapped in a ``tuple`` is an array of tables.
    Unknown top-level names are errors with a suggestion.
    """
    check_keys(where, data, sections, kind="section")
    out = {}
    for key, value in data.items():
        cls = sections[key]
        if isinstance(cls, tuple):
            if not isinstance(value, list):
                raise UserError(f"{key}: must be an array of tables ([[{key}]])")
            out[key] = tuple(cls[0].from_dict(v, base_dir=base_dir, where=f"{key}[{i}]") for i, v in enumerate(value))
        else:
            out[key] = cls.from_dict(value, base_dir=base_dir, where=key)
    return out


@dataclass(frozen=True, kw_only=True)
class SimulationConfig:
    """A whole ``ctem run`` configuration: the sections of interfaces.md.

    ``craters`` is a tuple of :class:`CraterSpec` (possibly empty).
    """

    surface: SurfaceConfig = field(default_factory=SurfaceConfig)
    target: TargetConfig = field(default_factory=lambda: TargetConfig(preset="lunar-hard-rock"))
    craters: tuple[CraterSpec, ...] = ()
    impactors: ImpactorsConfig | None = None
    ejecta: EjectaConfig = field(default_factory=EjectaConfig)
    degradation: DegradationConfig = field(default_factory=DegradationConfig)
    tally: TallyConfig = field(default_factory=TallyConfig)
    countability: CountabilityConfig = field(default_factory=CountabilityConfig)
    output: OutputConfig = field(default_factory=OutputConfig)
    run: RunSection = field(default_factory=RunSection)
    provenance: ProvenanceSection = field(default_factory=ProvenanceSection)

    #: top-level TOML tables and the classes that parse them
    SECTIONS: typing.ClassVar[dict] = {
        "surface": SurfaceConfig, "target": TargetConfig, "craters": (CraterSpec,),
        "impactors": ImpactorsConfig, "ejecta": EjectaConfig, "degradation": DegradationConfig,
        "tally": TallyConfig, "countability": CountabilityConfig, "output": OutputConfig,
        "run": RunSection, "provenance": ProvenanceSection,
    }

    def __post_init__(self):
        self._check_craters()
        if self.target.layered and self.impactors is not None and self.impactors.crater_sizes:
            raise UserError("target.regolith_preset: a layered target sizes each crater by its layer, so the "
                            "population must give impactor sizes (size_of = 'impactor', not gault-steps)")

    def _check_craters(self):
        """Each ``[[craters]]`` entry lies on the grid and, if given by diameter, is not a basin.

        A centre outside ``[0, side)`` used to be wrapped silently (``x_m = 1e9``); it is
        refused. A crater given by diameter is inverted to its impactor by the scaling laws
        without a basin thermal profile (no config key gives one), so a basin-sized diameter
        is refused here, naming the entry, instead of failing in the run.
        """
        side = self.surface.side_m
        v_stated = self.impactors.velocity_m_s if self.impactors else LUNAR_RMS_VELOCITY_M_S
        target = None
        for i, c in enumerate(self.craters):
            for key in ("x_m", "y_m"):
                value = getattr(c, key)
                if not 0.0 <= value < side:
                    raise UserError(f"craters[{i}].{key}: must be in [0, {side:g}) m, the grid's side "
                                    f"(surface.grid_size * pixel_size_m) (got {value:g})")
            if c.diameter_m is None:
                continue
            from ctem import scaling  # noqa: PLC0415 (the inversion the run will make)

            target = target or self.target.resolve()
            try:
                scaling.impactor_diameter_for_crater_m(
                    c.diameter_m, c.impact_velocity_m_s or v_stated, c.impact_angle_deg, target,
                    impactor_density_kg_m3=self.target.impactor_density_kg_m3)
            except UserError as exc:
                why = str(exc).removeprefix("crater_diameter_m: ")
                if why.startswith("thermal_profile"):
                    why = ("is basin-sized: a run inverts craters given by diameter without a basin "
                           "thermal profile; give impactor_diameter_m and impact_velocity_m_s instead")
                raise UserError(f"craters[{i}].diameter_m: {c.diameter_m:g} m {why}") from None

    def to_dict(self) -> dict:
        """The complete resolved configuration as a TOML-ready dict (empty sections left out)."""
        return fields_to_dict(self, drop_empty=True)

    def replace(self, **changes) -> "SimulationConfig":
        """Return a copy with some sections replaced."""
        return dataclasses.replace(self, **changes)


#: Bytes per pixel of the surface grids: elevation and ejecta thickness, float64 each
#: (:class:`ctem.surface.Surface`).
SURFACE_BYTES_PER_PX = 8 + 8
#: Bytes per pixel and tag layer: tag_id int32, tag_is_rim uint8, tag_baseline_m and
#: tag_original_depth_m float32 (:class:`ctem.tags.TagLayers`).
TAG_BYTES_PER_PX_LAYER = 4 + 1 + 4 + 4


def run_memory_bytes(cfg: "SimulationConfig") -> int:
    """A lower bound of the memory a run of `cfg` allocates [bytes]: its grids and tag layers.

    ``n^2 (SURFACE_BYTES_PER_PX + num_layers * TAG_BYTES_PER_PX_LAYER)``; the crater
    tables, kernel scratch and outputs come on top. ``grid_size = 20000`` with 10 layers
    is 58.4 GB.

    Examples
    --------
    >>> run_memory_bytes(parse_config({"surface": {"grid_size": 1000}}))
    146000000
    """
    n = cfg.surface.grid_size
    return n * n * (SURFACE_BYTES_PER_PX + cfg.tally.num_layers * TAG_BYTES_PER_PX_LAYER)


def available_memory_bytes() -> int | None:
    """Memory this machine can give a new allocation [bytes]: ``MemAvailable`` of
    /proc/meminfo (Linux), else the physical memory (``os.sysconf``); None if unknown."""
    try:
        with open("/proc/meminfo", encoding="ascii") as fh:
            for line in fh:
                if line.startswith("MemAvailable:"):
                    return int(line.split()[1]) * 1024
    except (OSError, ValueError, IndexError):
        pass
    try:
        return int(os.sysconf("SC_PHYS_PAGES")) * int(os.sysconf("SC_PAGE_SIZE"))
    except (ValueError, OSError, AttributeError):
        return None


def check_memory(cfg: "SimulationConfig", *, available_bytes: int | None = None) -> int:
    """Refuse a config whose grids and tag layers cannot fit in memory; return their bytes.

    Call it before allocating anything: a run that cannot fit is refused up front
    with one line naming the fields, instead of failing (or swapping) an hour later.
    `available_bytes` defaults to :func:`available_memory_bytes`; unknown memory is not
    refused.

    Raises
    ------
    UserError
        When :func:`run_memory_bytes` exceeds the available memory.
    """
    need = run_memory_bytes(cfg)
    have = available_memory_bytes() if available_bytes is None else int(available_bytes)
    if have is not None and need > have:
        raise UserError(
            f"surface.grid_size, tally.num_layers: a {cfg.surface.grid_size}^2 grid with "
            f"{cfg.tally.num_layers} tag layers needs at least {need / 1e9:.1f} GB, more than the "
            f"{have / 1e9:.1f} GB of memory available; use a smaller grid_size or fewer num_layers")
    return need


def describe_all() -> list[tuple[str, str, str, str]]:
    """Rows (key, unit, allowed range, description) of every config key, for the docs."""
    rows = []
    for cls in SimulationConfig.SECTIONS.values():
        rows.extend((cls[0] if isinstance(cls, tuple) else cls).describe())
    return rows


def parse_config(data: dict, *, base_dir: Path | None = None, where: str = "config") -> SimulationConfig:
    """Build a :class:`SimulationConfig` from parsed TOML (unknown names are errors)."""
    return SimulationConfig(**parse_sections(data, SimulationConfig.SECTIONS, base_dir=base_dir, where=where))


def load_config(path) -> SimulationConfig:
    """Read and validate a ``ctem run`` TOML config file.

    Raises
    ------
    UserError
        Missing or malformed file, unknown section or key (with a suggestion), a value
        out of range, or a path that does not exist. One line each.
    """
    path = Path(path)
    return parse_config(read_toml(path), base_dir=path.resolve().parent, where=str(path))


def _toml_value(value) -> str:
    if isinstance(value, bool):
        return "true" if value else "false"
    if isinstance(value, int):
        return str(value)
    if isinstance(value, float):
        if not math.isfinite(value):
            raise ValueError(f"cannot write a non-finite number to TOML ({value!r})")
        return repr(value)
    if isinstance(value, str):
        return '"' + value.replace("\\", "\\\\").replace('"', '\\"').replace("\n", "\\n") + '"'
    if isinstance(value, (list, tuple)):
        return "[" + ", ".join(_toml_value(v) for v in value) + "]"
    raise TypeError(f"cannot write {type(value).__name__} to TOML")


def to_toml(data: dict) -> str:
    """Write a config dict (tables of scalars and arrays, arrays of tables) as TOML text.

    Floats are written with ``repr`` so that reading the text back gives the same
    numbers bit for bit.

    Examples
    --------
    >>> text = to_toml({"surface": {"grid_size": 64, "pixel_size_m": 0.1}})
    >>> import tomllib
    >>> tomllib.loads(text)["surface"]["pixel_size_m"]
    0.1
    """
    lines = []
    for name, table in data.items():
        if isinstance(table, list):
            for item in table:
                lines.append(f"[[{name}]]")
                lines.extend(f"{k} = {_toml_value(v)}" for k, v in item.items())
                lines.append("")
        else:
            lines.append(f"[{name}]")
            lines.extend(f"{k} = {_toml_value(v)}" for k, v in table.items())
            lines.append("")
    return "\n".join(lines)


__all__ = [
    "SimulationConfig", "parse_config", "load_config",
    "param", "suggest", "check_value", "Section", "SurfaceConfig", "TargetConfig", "CraterSpec",
    "CountabilityConfig", "RunSection", "read_toml", "parse_sections", "ImpactorsConfig",
    "EjectaConfig", "DegradationConfig", "TallyConfig", "OutputConfig", "ProvenanceSection",
    "POPULATIONS", "VELOCITY_MODELS", "ANGLE_MODELS", "SUBRESOLUTION_MODES", "MIN_DIAMETER_RULES", "to_toml",
    "describe_all", "MIN_PIXEL_SIZE_M", "run_memory_bytes", "available_memory_bytes", "check_memory",
    "check_keys",
]
