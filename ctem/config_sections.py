"""The section dataclasses of a config (all but ``[impactors]``) and their :class:`Section` base.

:mod:`ctem.config` is the public module (``SimulationConfig``, ``load_config``,
``parse_config``, ``to_toml``, ...) and re-exports every name defined here; import them
from there. This module holds the machinery that every section shares (declared with
:func:`ctem.schema.param`, validated in ``__post_init__``, read from and written to plain
dicts) and the sections ``[surface]``, ``[target]``, ``[[craters]]``, ``[countability]``,
``[ejecta]``, ``[degradation]``, ``[tally]``, ``[output]``, ``[run]`` and
``[provenance]``; ``[impactors]`` is :mod:`ctem.config_impactors`.

Import layering (``ctem/__init__.py``): this module sits with :mod:`ctem.config`, left of
:mod:`ctem.scaling` and :mod:`ctem.countability`; the few methods that need those import
them inside the method (each says so), so that ``import ctem.config`` does not load numba
or pandas.
"""

from __future__ import annotations

import dataclasses
import functools
import typing
from dataclasses import dataclass
from pathlib import Path

from ctem.errors import UserError
from ctem.schema import base_type, check_keys, check_value, param, range_text, suggest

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


@functools.cache
def _type_hints(cls) -> dict:
    """``typing.get_type_hints(cls)``, once per class: evaluating the string annotations took
    0.6 ms a section, 0.13 s for a config of 200 ``[[craters]]`` (and again at every replace)."""
    return typing.get_type_hints(cls)


class Section:
    """Mixin for config dataclasses: validation, ``from_dict`` and ``to_dict``.

    Subclasses are ``@dataclass(frozen=True, kw_only=True)`` with fields declared by
    :func:`param` (or nested :class:`Section` fields, or tuples of them). Their
    ``_section`` class attribute names them in error messages.
    """

    _section: typing.ClassVar[str] = ""

    def __post_init__(self):
        hints = _type_hints(type(self))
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
        hints = _type_hints(cls)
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
        # function-local: ctem.scaling sits right of the config in the import layering and loads
        # numba (3.5 s); `import ctem.config` must stay light (module docstring)
        from ctem import scaling  # noqa: PLC0415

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
        from ctem import scaling  # noqa: PLC0415 (function-local: as in validate above)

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
        # function-local: ctem.countability sits right of the config in the import layering and
        # loads pandas (1.5 s, through ctem.io); `import ctem.config` must stay light
        from ctem.countability import PAPER, load_countability  # noqa: PLC0415

        return PAPER if self.file is None else load_countability(self.file)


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
    stop_crater_diameter_m: float | None = param(None, doc="end the run right after the impact that forms the "
                                                 "stop_crater_count-th crater larger than this (in the layer that "
                                                 "makes it largest; MRF15 Sec. 3.2 ended a global run at such a "
                                                 "basin); run.json records each one's position and N_pf and where "
                                                 "the run stopped (stop_rule); default: no stop", unit="m", gt=0.0)
    stop_crater_count: int | None = param(None, doc="the number of craters larger than stop_crater_diameter_m "
                                          "after which the run ends (default 1)", ge=1, le=10**9)

    def validate(self):
        if self.stop_crater_count is not None and self.stop_crater_diameter_m is None:
            raise UserError("run.stop_crater_count: needs run.stop_crater_diameter_m")

    @property
    def stop_count(self) -> int | None:
        """Craters larger than ``stop_crater_diameter_m`` after which the run ends (None: no stop rule)."""
        if self.stop_crater_diameter_m is None:
            return None
        return 1 if self.stop_crater_count is None else int(self.stop_crater_count)


@dataclass(frozen=True, kw_only=True)
class ProvenanceSection(Section):
    """``[provenance]``: written by ``ctem run`` into the resolved config.toml; ignored on input."""

    _section: typing.ClassVar[str] = "provenance"
    ctem_version: str | None = param(None, doc="package version that wrote the run")
    git_revision: str | None = param(None, doc="git revision of the package, if known")
    command: str | None = param(None, doc="command that made the run")
    crater_inversion: str | None = param(None, doc="how craters given by diameter got impactors")


__all__ = [
    "Section", "fields_to_dict", "MIN_PIXEL_SIZE_M", "SurfaceConfig", "TargetConfig", "CraterSpec",
    "CountabilityConfig", "EjectaConfig", "DegradationConfig", "TallyConfig", "OutputConfig", "RunSection",
    "ProvenanceSection",
]
