"""Config loading: the minimal interfaces.md schema, strictness, ranges, paths."""

import textwrap

import pytest

from ctem.config import CountabilityConfig, SurfaceConfig, load_config, parse_config, suggest
from ctem.errors import UserError

MINIMAL = """
[surface]
grid_size = 1000
pixel_size_m = 6.0

[target]
preset = "lunar-hard-rock"

[[craters]]
x_m = 3000.0
y_m = 3000.0
diameter_m = 1000.0

[countability]
mode = "remove"

[run]
seed = 1
"""


def write(tmp_path, text, name="c.toml"):
    p = tmp_path / name
    p.write_text(textwrap.dedent(text))
    return p


def test_minimal_interfaces_schema_loads(tmp_path):
    cfg = load_config(write(tmp_path, MINIMAL))
    assert cfg.surface.grid_size == 1000
    assert cfg.surface.pixel_size_m == 6.0
    assert cfg.surface.side_m == 6000.0
    assert cfg.target.preset == "lunar-hard-rock"
    assert len(cfg.craters) == 1 and cfg.craters[0].diameter_m == 1000.0
    assert cfg.countability.mode == "remove"
    assert cfg.run.seed == 1


def test_round_trip_through_to_dict(tmp_path):
    cfg = load_config(write(tmp_path, MINIMAL))
    again = parse_config(cfg.to_dict())
    assert again == cfg


@pytest.mark.parametrize(
    "text, expected",
    [
        ("[surface]\npixel_sise_m = 6.0\n", "surface: unknown key 'pixel_sise_m' (did you mean 'pixel_size_m'?)"),
        ("[surface]\npixel_size_m = -6.0\n", "surface.pixel_size_m: must be > 0.0"),
        ("[surface]\ngrid_size = 3\n", "surface.grid_size: must be >= 8"),
        ("[surfce]\ngrid_size = 30\n", "unknown section [surfce] (did you mean 'surface'?)"),
        ("[countability]\nmode = \"remov\"\n", "countability.mode: must be one of remove, measure"),
        ("[countability]\nfile = \"missing.toml\"\n", "countability.file: file 'missing.toml' does not exist"),
        ("[[craters]]\nx_m = 1.0\ny_m = 2.0\n", "craters[0]: give either diameter_m or impactor_diameter_m"),
        ("[[craters]]\nx_m = 1.0\ny_m = 2.0\ndiameter_m = -5.0\n", "craters[0].diameter_m: must be > 0.0"),
        ("[run]\nseed = \"one\"\n", "run.seed: must be an integer"),
        ("[surface\n", "not valid TOML"),
    ],
)
def test_bad_configs_give_one_clear_line(tmp_path, text, expected):
    with pytest.raises(UserError) as err:
        load_config(write(tmp_path, text))
    msg = str(err.value)
    assert expected in msg
    assert "\n" not in msg


def test_missing_config_file(tmp_path):
    with pytest.raises(UserError, match="does not exist"):
        load_config(tmp_path / "nope.toml")


def test_relative_paths_resolve_against_the_config_folder(tmp_path):
    (tmp_path / "sub").mkdir()
    (tmp_path / "sub" / "curves.toml").write_text("[score]\nthreshold = 0.4\n")
    cfg = load_config(write(tmp_path / "sub", '[countability]\nfile = "curves.toml"\n'))
    assert cfg.countability.params().threshold == 0.4


def test_integers_are_accepted_for_floats_and_bools_are_not():
    assert SurfaceConfig(grid_size=16, pixel_size_m=2).pixel_size_m == 2.0
    with pytest.raises(UserError, match="must be a number"):
        SurfaceConfig(grid_size=16, pixel_size_m=True)


def test_suggest():
    assert suggest("seeed", ["seed"]) == " (did you mean 'seed'?)"
    assert suggest("zzz", ["seed"]) == ""


def test_default_countability_is_the_paper():
    assert CountabilityConfig().params().threshold == 0.5


def test_the_split_config_modules_are_one_public_module_and_stay_light():
    """ctem.config re-exports the sections of ctem.config_sections and ctem.config_impactors (the
    same classes), and importing it loads neither numba nor pandas: the reason its few
    function-local imports of scaling, production, io and countability give (validating a
    target preset then loads scaling)."""
    import subprocess
    import sys

    import ctem.config as config
    from ctem import config_impactors, config_sections

    for name in config_sections.__all__:
        assert getattr(config, name) is getattr(config_sections, name)
    for name in config_impactors.__all__:
        assert getattr(config, name) is getattr(config_impactors, name)
    keys = {row[0] for row in config.describe_all()}
    assert {"impactors.max_crater_diameter_m", "impactors.basin_variant", "impactors.velocity_median_m_s",
            "run.stop_crater_diameter_m", "run.stop_crater_count", "surface.grid_size"} <= keys
    code = "import sys, ctem.config; print([m for m in ('numba', 'pandas') if m in sys.modules])"
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True).stdout
    assert out.strip() == "[]"


def test_craters_by_diameter_are_checked_in_one_vectorised_inversion(monkeypatch):
    # issue 18, found on the peer list: the check inverted each [[craters]] entry on its own
    # (30 ms each, 60 s for the list's 2000 craters, again at every cfg.replace); now one call
    from ctem import scaling
    from ctem.config import CraterSpec, SimulationConfig, TargetConfig

    calls = []
    inverse = scaling.impactor_diameter_for_crater_m
    monkeypatch.setattr(scaling, "impactor_diameter_for_crater_m",
                        lambda d, *a, **k: calls.append(len(d)) or inverse(d, *a, **k))
    craters = tuple(CraterSpec(x_m=float(i % 100), y_m=5.0, diameter_m=2.0 + i) for i in range(500))
    cfg = SimulationConfig(surface=SurfaceConfig(grid_size=100, pixel_size_m=1.0),
                           target=TargetConfig(preset="ctem-lunar"), craters=craters)
    assert calls == [500]
    # a basin-sized entry among them is still named by its index, with the same message as alone
    calls.clear()
    bad = craters[:3] + (CraterSpec(x_m=1.0, y_m=1.0, diameter_m=1e7),) + craters[3:6]
    with pytest.raises(UserError, match=r"^craters\[3\]\.diameter_m: 1e\+07 m is basin-sized"):
        cfg.replace(craters=bad)
    assert calls[0] == 7 and calls[-1] == 1  # the whole list, then entry by entry up to the bad one
    assert len(calls) == 1 + 4
