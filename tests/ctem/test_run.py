"""The impact loop: reproducibility, checkpoint/resume, the compiled batch vs its twin,
the vectorised crater forms, sub-resolution handling and the run directory."""

import numpy as np
import pytest

from ctem import morphology, scaling
from ctem._kernels import loop, stamp
from ctem.config import load_config, parse_config
from ctem.run import form_vectors, resolvable, run_config, simulate
from ctem.tags import TagLayers
from tests.reference import loop as reference

BASE = {
    "surface": {"grid_size": 64, "pixel_size_m": 1.0},
    "target": {"preset": "ctem-lunar"},
    "craters": [{"x_m": 0.5, "y_m": 63.2, "diameter_m": 18.0}],
    "impactors": {"population": "power-law", "size_of": "crater", "slope": 2.0,
                  "min_diameter_m": 0.5, "max_diameter_m": 12.0, "num_impacts": 1500,
                  "velocity": "fixed"},
    "tally": {"cadence": 400, "min_cadence": 200},
    "run": {"seed": 11, "batch_size": 350, "progress": False},
}


def cfg_with(**changes):
    data = {k: dict(v) if isinstance(v, dict) else v for k, v in BASE.items()}
    for section, values in changes.items():
        data[section] = {**data.get(section, {}), **values}
    return parse_config(data)


def test_same_seed_gives_byte_identical_files(tmp_path):
    cfg = cfg_with()
    run_config(cfg, tmp_path / "a", progress=False)
    run_config(cfg, tmp_path / "b", progress=False)
    for name in ("dem.tif", "truth.csv", "surface.json", "rplot_countable.csv"):
        assert (tmp_path / "a" / name).read_bytes() == (tmp_path / "b" / name).read_bytes(), name
    other = cfg_with(run={"seed": 12})
    run_config(other, tmp_path / "c", progress=False)
    assert (tmp_path / "a" / "dem.tif").read_bytes() != (tmp_path / "c" / "dem.tif").read_bytes()


def test_resumed_run_equals_uninterrupted_run_byte_for_byte(tmp_path):
    cfg = cfg_with(output={"checkpoint_every": 300})
    run_config(cfg, tmp_path / "whole", progress=False)
    # stop in the middle of a chunk, between tallies, then resume from the checkpoint
    part = simulate(cfg, out_dir=tmp_path / "split", stop_after=777, progress=False)
    assert part.state.position == 777 and (tmp_path / "split" / "checkpoint.npz").is_file()
    run_config(cfg, tmp_path / "split", resume=True, progress=False)
    for name in ("dem.tif", "truth.csv"):
        assert (tmp_path / "whole" / name).read_bytes() == (tmp_path / "split" / name).read_bytes(), name
    assert not (tmp_path / "split" / "checkpoint.npz").exists()


def test_resolved_config_reruns_to_the_same_surface(tmp_path):
    run_config(cfg_with(), tmp_path / "a", progress=False)
    again = load_config(tmp_path / "a" / "config.toml")
    assert again.provenance.ctem_version is not None
    assert "inverse scaling" in again.provenance.crater_inversion
    run_config(again, tmp_path / "b", progress=False)
    assert (tmp_path / "a" / "dem.tif").read_bytes() == (tmp_path / "b" / "dem.tif").read_bytes()
    assert (tmp_path / "a" / "surface.json").read_bytes() == (tmp_path / "b" / "surface.json").read_bytes()


@pytest.mark.parametrize("centre", [(0.0, 0.0), (47.7, 23.2), (23.5, 47.9), (17.25, 0.4)])
def test_compiled_batch_equals_one_impact_at_a_time_twin(rng, centre):
    from ctem.run import EjectaModel, resolve_target

    n, px, m = 48, 1.0, 30
    cfg = cfg_with(surface={"grid_size": n})
    chunk = {"x_m": rng.random(m) * n * px, "y_m": rng.random(m) * n * px,
             "diameter_m": 1.0 + 7.0 * rng.random(m) ** 3, "rays_u": rng.random((m, 20))}
    chunk["x_m"][0], chunk["y_m"][0] = centre  # at the borders and at fractional centres
    chunk["diameter_m"][1] = 30.0  # ejecta and collapse windows wider than the grid
    sc = scaling.scale_impactors(scaling.impactor_diameter_for_crater_m(chunk["diameter_m"], 18300.0, 90.0,
                                                                        scaling.get_target("ctem-lunar")),
                                 18300.0, 90.0, scaling.get_target("ctem-lunar"))
    chunk["transient_diameter_m"] = sc["transient_diameter_m"]
    chunk["gravity_transient_radius_m"] = sc["gravity_transient_radius_m"]
    sel = np.ones(m, dtype=bool)
    impacts = np.empty((m, loop.IMPACT_SIZE))
    impacts[:, 0], impacts[:, 1], impacts[:, 2] = chunk["x_m"], chunk["y_m"], chunk["diameter_m"]
    impacts[:, 3] = np.arange(1, m + 1)
    forms = form_vectors(impacts[:, 2], transition_diameter_m=1e4, pixel_size_m=px, side_m=n * px)
    model = EjectaModel(cfg, resolve_target(cfg))
    params, index, rays = model.arrays(chunk, sel, forms)
    options = np.array([1.0, 2.5, 1.0, 1.0, 0.7, 1e-6, 1000.0])
    states = []
    for impl in (loop.form_batch, reference.form_batch):
        z = np.sin(np.arange(n) / 5.0)[None, :] * np.ones((n, 1))
        ej = np.zeros((n, n))
        layers = TagLayers.empty(n, num_layers=4, max_num_craters=m)
        layers.crater_diameter_m[1:] = impacts[:, 2]
        stats = np.zeros(loop.STAT_SIZE, dtype=np.int64)
        scratch = (np.zeros((n, n)), np.zeros((n, n)), np.zeros((3, n, n)))
        impl(z, ej, (layers.tag_id, layers.tag_is_rim, layers.tag_baseline_m, layers.tag_original_depth_m),
             layers.crater_diameter_m, px, impacts, forms.copy(), (params, index, model.profiles(), rays),
             options, scratch, stats)
        states.append((z, ej, layers.tag_id, layers.tag_baseline_m, layers.tag_original_depth_m, stats))
    for a, b in zip(*states):
        np.testing.assert_array_equal(a, b)
    assert states[0][5][loop.STAT_TAGGED] > 0 and states[0][5][loop.STAT_EJECTA_PIXELS] > 0
    assert states[0][5][loop.STAT_DIFFUSION_SUBSTEPS] > 0


def test_ejecta_volume_equals_the_excavated_cavity():
    # a single crater on a flat grid: the ejecta added equals the cavity volume (normalisation
    # "excavated"), and the analytic cavity volume equals morphology's quadrature
    from ctem.run import cavity_volume_m3

    dtr = float(scaling.transition_diameter_m(1.62))
    d = np.array([3.0, 12.0, 3e4])
    v = form_vectors(d, transition_diameter_m=dtr, pixel_size_m=1.0, side_m=1e9)
    for row, di in zip(cavity_volume_m3(v), d):
        f = morphology.crater_dimensions(di, transition_diameter_m=dtr, pixel_size_m=1.0, side_m=1e9)
        assert row == pytest.approx(f.cavity_volume_m3(), rel=1e-5)
    from ctem.config import CraterSpec

    cfg = cfg_with(impactors={"num_impacts": 0}, degradation={"slope_collapse": False},
                   ejecta={"blanketing": False})

    cfg = cfg.replace(craters=(CraterSpec(x_m=32.3, y_m=31.6, diameter_m=8.0),))
    res = simulate(cfg, progress=False)
    ej = res.state.surface.ejecta_thickness_m
    expected = cavity_volume_m3(form_vectors(np.array([8.0]), transition_diameter_m=dtr, pixel_size_m=1.0,
                                             side_m=64.0))[0]
    # pixel sampling of the blanket: a few per cent
    assert ej.sum() == pytest.approx(expected, rel=0.1)


def test_form_vectors_equal_crater_dimensions():
    dtr = float(scaling.transition_diameter_m(1.62))
    d = np.array([0.7, 3.0, 150.0, 2.5e4, 3e5])
    v = form_vectors(d, transition_diameter_m=dtr, pixel_size_m=2.0, side_m=1e6)
    for row, di in zip(v, d):
        f = morphology.crater_dimensions(di, transition_diameter_m=dtr, pixel_size_m=2.0, side_m=1e6)
        np.testing.assert_allclose(row[: stamp.FORM_PLANE], f.kernel_vector()[: stamp.FORM_PLANE], rtol=1e-12)
        assert row[stamp.FORM_BLEND_EXPONENT] == f.kernel_vector()[stamp.FORM_BLEND_EXPONENT] == 20.0


def test_subresolution_rule_as_v11():
    cfg = cfg_with(impactors={"min_crater_px": 1.0, "min_ejecta_px": 1.5}, ejecta={"truncation_radii": 2.0})
    # D = 0.5 px: ejecta reach 2 * 0.25 = 0.5 px < 1.5: skipped; D = 0.9 px: reach 0.9 < 1.5: skipped;
    # D = 1.6 px: crater >= 1 px: kept; a crater wider than side / 1.5 is too large
    assert resolvable(np.array([0.5, 0.9, 1.6, 50.0]), cfg).tolist() == [False, False, True, False]
    cfg4 = cfg_with(ejecta={"truncation_radii": 4.0})
    assert resolvable(np.array([0.8]), cfg4).tolist() == [True]  # its ejecta reaches 1.6 px


def test_skipped_craters_are_counted_and_diffuse_mode_smooths(tmp_path):
    kw = {"min_diameter_m": 0.3, "max_diameter_m": 8.0}
    skip = simulate(cfg_with(impactors={**kw, "min_ejecta_px": 50.0}), progress=False)
    diff = simulate(cfg_with(impactors={**kw, "min_ejecta_px": 50.0, "subresolution": "diffuse"},
                             degradation={"subresolution_factor": 50.0}), progress=False)
    assert skip.state.num_skipped == diff.state.num_skipped > 300
    assert skip.state.num_craters + skip.state.num_skipped == skip.num_impacts
    # the same craters were formed; aggregated background diffusion lowers the relief
    assert skip.state.num_craters == diff.state.num_craters
    assert diff.state.surface.elevation_m.std() < skip.state.surface.elevation_m.std()
    assert diff.truth["countable"].sum() <= skip.truth["countable"].sum()


def test_explicit_crater_is_first_and_keeps_its_diameter():
    res = simulate(cfg_with(), progress=False)
    t = res.truth
    assert t["crater_id"].iloc[0] == 1 and t["formed_index"].iloc[0] == 0
    assert t["diameter_m"].iloc[0] == 18.0 and t["x_m"].iloc[0] == 0.5
    # its impactor comes from the inverse scaling: scaling it forward gives 18 m back
    sc = scaling.scale_impactors(t["impactor_diameter_m"].iloc[0], t["impact_velocity_m_s"].iloc[0], 90.0,
                                 scaling.get_target("ctem-lunar"))
    assert float(sc["final_diameter_m"]) == pytest.approx(18.0, rel=1e-6)
    assert set(t.columns[:9]) >= {"crater_id", "x_m", "diameter_m", "formed_index"}


def test_periodic_diffusion_decays_a_sine_mode_exactly_and_conserves_mass():
    from ctem.run import diffuse_periodic

    n, px, kt = 32, 0.5, 0.3
    x = np.arange(n) * px
    z = 2.0 + np.sin(2 * np.pi * x / (n * px))[None, :] * np.ones((n, 1))
    diffuse_periodic(z, px, kt)
    decay = np.exp(-kt * (2 * np.pi / (n * px)) ** 2)
    expected = 2.0 + decay * np.sin(2 * np.pi * x / (n * px))[None, :] * np.ones((n, 1))
    np.testing.assert_allclose(z, expected, atol=1e-12)
    assert z.mean() == pytest.approx(2.0, abs=1e-12)


def test_npf_density_sets_the_impact_count():
    from ctem.run import num_random_impacts

    # power law N(>D) ~ D^-2 from 1 m: N(>10 km) / N(>1 m) = 1e-8; N_pf = 1e-12 per m^2 over 64^2 m^2
    cfg = cfg_with(impactors={"size_of": "impactor", "min_diameter_m": 1.0, "max_diameter_m": 1e5,
                              "num_impacts": None, "npf_per_m2": 1e-12})
    mean = 1e-12 * 64**2 * ((1.0**-2 - 1e5**-2) / (1e4**-2 - 1e5**-2))
    n = num_random_impacts(cfg)
    assert abs(n - mean) < 5 * np.sqrt(mean)
    with pytest.raises(Exception, match="one of num_impacts"):
        cfg_with(impactors={"npf_per_m2": 1e-12})


def test_snapshots_are_written(tmp_path):
    cfg = cfg_with(output={"snapshots": 3})
    run_config(cfg, tmp_path / "s", progress=False)
    snaps = sorted((tmp_path / "s" / "snapshots").glob("dem_*.tif"))
    assert [p.name for p in snaps] == ["dem_0001.tif", "dem_0002.tif", "dem_0003.tif"]
    from ctem.io import read_dem

    assert read_dem(snaps[-1]).std() > 0
