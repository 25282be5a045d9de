"""``ctem scale`` and ``ctem targets``: forward, inverse, JSON keys, one-line errors (exit 2)."""

import json
import subprocess
import sys

import pytest

from ctem import scaling
from ctem.cli import main


def scale_json(capsys, *args):
    assert main(["scale", *args, "--json"]) == 0
    return json.loads(capsys.readouterr().out)


def test_forward_json_keys_and_values(capsys):
    out = scale_json(capsys, "--impactor-diameter", "200", "--velocity", "15000", "--target", "sand")
    for key in ("transient_diameter_m", "simple_diameter_m", "final_diameter_m", "regime",
                "transition_diameter_m"):
        assert key in out
    expected = scaling.scale_impactors(200.0, 15e3, 90.0, scaling.TARGETS["sand"])
    assert out["final_diameter_m"] == pytest.approx(float(expected["final_diameter_m"]), rel=1e-12)
    assert out["regime"] == "simple" and out["angle_deg"] == 90.0
    assert out["target"]["name"] == "sand"


def test_inverse_round_trip_through_cli(capsys):
    fwd = scale_json(capsys, "--impactor-diameter", "5500", "--velocity", "18300", "--angle", "45")
    assert fwd["regime"] == "complex"
    inv = scale_json(capsys, "--crater-diameter", str(fwd["final_diameter_m"]), "--velocity", "18300",
                     "--angle", "45")
    assert inv["impactor_diameter_m"] == pytest.approx(5500.0, rel=1e-9)


def test_basin_needs_thermal_profile(capsys):
    out = scale_json(capsys, "--impactor-diameter", "75e3", "--velocity", "15e3",
                     "--thermal-profile", "TP2")
    assert out["regime"] == "basin" and out["thermal_profile"] == "TP2"
    assert main(["scale", "--impactor-diameter", "75e3", "--velocity", "15e3"]) == 2
    assert "--thermal-profile" in capsys.readouterr().err


def test_explicit_target_equals_preset(capsys):
    t = scaling.TARGETS["wet-soil"]
    explicit = scale_json(capsys, "--impactor-diameter", "3", "--velocity", "9000", "--gravity",
                          str(t.gravity_m_s2), "--target-density", str(t.density_kg_m3), "--k1",
                          str(t.k1), "--mu", str(t.mu), "--strength", str(t.strength_pa))
    preset = scale_json(capsys, "--impactor-diameter", "3", "--velocity", "9000", "--target", "wet-soil")
    assert explicit["final_diameter_m"] == preset["final_diameter_m"]


@pytest.mark.parametrize("args, option", [
    (["--velocity", "1e4"], "--impactor-diameter"),
    (["--impactor-diameter", "1", "--crater-diameter", "10", "--velocity", "1e4"], "--impactor-diameter"),
    (["--impactor-diameter", "-1", "--velocity", "1e4"], "--impactor-diameter"),
    (["--impactor-diameter", "1", "--velocity", "-3"], "--velocity"),
    (["--impactor-diameter", "1", "--velocity", "1e4", "--angle", "120"], "--angle"),
    (["--impactor-diameter", "1", "--velocity", "1e4", "--target", "cheese"], "target"),
    (["--impactor-diameter", "1", "--velocity", "1e4", "--k1", "0.2"], "--gravity"),
    (["--impactor-diameter", "1", "--velocity", "1e4", "--target", "sand", "--mu", "0.4"], "--target"),
    (["--impactor-diameter", "1", "--velocity", "1e4", "--gravity", "1.6", "--target-density", "2000",
      "--k1", "0.2", "--mu", "1.5", "--strength", "0"], "mu"),
])
def test_bad_input_exit_2_one_line(capsys, args, option):
    assert main(["scale", *args]) == 2
    err = capsys.readouterr().err.strip()
    assert len(err.splitlines()) == 1 and option in err


def test_table_output_and_subprocess_exit_code():
    ok = subprocess.run([sys.executable, "-m", "ctem.cli", "scale", "--impactor-diameter", "76.7",
                         "--velocity", "15000"], capture_output=True, text=True)
    assert ok.returncode == 0 and "final_diameter_m" in ok.stdout and "simple" in ok.stdout
    bad = subprocess.run([sys.executable, "-m", "ctem.cli", "scale", "--impactor-diameter", "0",
                          "--velocity", "15000"], capture_output=True, text=True)
    assert bad.returncode == 2 and "Traceback" not in bad.stderr
    assert len(bad.stderr.strip().splitlines()) == 1


def test_targets_lists_every_preset_with_source(capsys):
    assert main(["targets"]) == 0
    text = capsys.readouterr().out
    for name, t in scaling.TARGETS.items():
        assert name in text and t.source in text
    assert main(["targets", "--json"]) == 0
    data = json.loads(capsys.readouterr().out)
    assert set(data) == set(scaling.TARGETS)
    assert data["dry-soil"] == scaling.TARGETS["dry-soil"].to_dict()
