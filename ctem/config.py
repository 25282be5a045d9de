"""Every parameter dataclass of a run, and loading them from TOML.

Configs are TOML files (``tomllib``) parsed into frozen, keyword-only dataclasses
whose field names carry their units. Loading is strict:

* an unknown section or key is an error, with a "did you mean" suggestion;
* every number is range-checked and every path is checked;
* every error is one line naming the field (``surface.pixel_size_m``) and the
  allowed range, raised as :class:`ctem.errors.UserError`;
* types are strict (:func:`ctem.schema.check_value`): a string or a boolean is never a
  number, an array needs numbers element by element.

Refused at load rather than warned about: a ``[[craters]]`` centre outside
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

This is the public module: every config name is imported from here. The section
dataclasses live in :mod:`ctem.config_sections` (the :class:`Section` base and every
section but ``[impactors]``) and :mod:`ctem.config_impactors` (``[impactors]``); this
module re-exports them and holds the whole config (:class:`SimulationConfig`), loading
and writing it, and the memory check.
"""

from __future__ import annotations

import dataclasses
import dataclasses
import math
import os
import typing
from dataclasses import dataclass, field
from pathlib import Path

from ctem.config_impactors import (ANGLE_MODELS, BASIN_VARIANTS, LUNAR_RMS_VELOCITY_M_S, MIN_DIAMETER_RULES,
                                   POPULATIONS, SUBRESOLUTION_MODES, VELOCITY_MODELS, ImpactorsConfig)
from ctem.config_sections import (MIN_PIXEL_SIZE_M, CountabilityConfig, CraterSpec, DegradationConfig, EjectaConfig,
                                  OutputConfig, ProvenanceSection, RunSection, Section, SurfaceConfig, TallyConfig,
                                  TargetConfig, fields_to_dict)
from ctem.errors import UserError
from ctem.schema import check_keys, check_value, param, suggest
from ctem.schema import read_toml as schema_read_toml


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
        for i, c in enumerate(self.craters):
            for key in ("x_m", "y_m"):
                value = getattr(c, key)
                if not 0.0 <= value < side:
                    raise UserError(f"craters[{i}].{key}: must be in [0, {side:g}) m, the grid's side "
                                    f"(surface.grid_size * pixel_size_m) (got {value:g})")
        by_d = [(i, c) for i, c in enumerate(self.craters) if c.diameter_m is not None]
        if not by_d:
            return
        # function-local: ctem.scaling sits right of ctem.config in the import layering
        # (ctem/__init__.py) and loads numba (3.5 s); `import ctem.config` must stay light
        from ctem import scaling  # noqa: PLC0415

        target = self.target.resolve()

        def invert(entries):
            scaling.impactor_diameter_for_crater_m(
                [c.diameter_m for _, c in entries], [c.impact_velocity_m_s or v_stated for _, c in entries],
                [c.impact_angle_deg for _, c in entries], target,
                impactor_density_kg_m3=self.target.impactor_density_kg_m3)

        try:  # all entries in one vectorised inversion (one per entry took 30 ms each)
            invert(by_d)
        except UserError:
            for i, c in by_d:  # only to name the first entry that fails
                try:
                    invert([(i, c)])
                except UserError as exc:
                    why = str(exc).removeprefix("crater_diameter_m: ")
                    if why.startswith("thermal_profile"):
                        why = ("is basin-sized: a run inverts craters given by diameter without a basin "
                               "thermal profile; give impactor_diameter_m and impact_velocity_m_s instead")
                    raise UserError(f"craters[{i}].diameter_m: {c.diameter_m:g} m {why}") from None
            raise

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
    "POPULATIONS", "VELOCITY_MODELS", "ANGLE_MODELS", "SUBRESOLUTION_MODES", "MIN_DIAMETER_RULES", "BASIN_VARIANTS", "to_toml",
    "describe_all", "MIN_PIXEL_SIZE_M", "run_memory_bytes", "available_memory_bytes", "check_memory",
    "check_keys",
]
