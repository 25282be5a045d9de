"""The impact loop: reproducibility, checkpoint/resume, the compiled batch vs its twin,
the vectorised crater forms, sub-resolution handling and the run directory."""

import numpy as np
import pytest

from ctem import morphology, scaling
from ctem._kernels import loop, stamp
from ctem.config import load_config, parse_config
from ctem.run import form_records, resolvable, run_config, simulate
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
        data[section] = {**data.get(section, {}), **values} if isinstance(values, dict) else values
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
    cfg = cfg_with(surface={"grid_size": n}, craters=[])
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
    forms = form_records(impacts[:, 2], transition_diameter_m=1e4, pixel_size_m=px, side_m=n * px)
    model = EjectaModel(cfg, resolve_target(cfg))
    params, index = model.arrays(chunk, sel, forms)
    rays = chunk["rays_u"][sel]
    options = loop.LoopOptions(cookie_cut_ratio=1.0, soften_factor=2.5, ejecta=True, collapse=True,
                               critical_tangent=0.7, collapse_tolerance_m=1e-6, collapse_max_iter=1000)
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
        states.append((z, ej, layers.tag_id, layers.tag_is_rim, layers.tag_baseline_m,
                       layers.tag_original_depth_m, stats))
    # the twin runs the NumPy stage twins (tests/reference/loop.py): the same tags, heights to
    # float64 rounding (1e-12 m on metres of relief); the float32 layers are rounded once per
    # later crater whose rim lifts them (half an ulp of the running value each), so up to m ulps
    (z1, ej1, id1, rim1, base1, depth1, st1), (z2, ej2, id2, rim2, base2, depth2, st2) = states
    np.testing.assert_array_equal(id1, id2)
    np.testing.assert_array_equal(rim1, rim2)
    np.testing.assert_allclose(z1, z2, rtol=0, atol=1e-12)
    np.testing.assert_allclose(ej1, ej2, rtol=0, atol=1e-12)
    for a, b in ((base1, base2), (depth1, depth2)):
        np.testing.assert_allclose(a, b, rtol=0, atol=m * 2.0**-23 * np.abs(a).max())
    for stat in (loop.STAT_TAGGED, loop.STAT_CUT, loop.STAT_DROPPED, loop.STAT_DIFFUSION_SUBSTEPS,
                 loop.STAT_COLLAPSE_ITER):
        assert st1[stat] == st2[stat], stat
    # the kernel counts updates, the twin cells: they differ where the 30 m blanket wraps onto itself
    assert 0 < st2[loop.STAT_EJECTA_PIXELS] < st1[loop.STAT_EJECTA_PIXELS]
    assert st1[loop.STAT_TAGGED] > 0 and st1[loop.STAT_CUT] > 0
    assert st1[loop.STAT_DIFFUSION_SUBSTEPS] > 0 and st1[loop.STAT_COLLAPSE_ITER] > 0


def test_cavity_volume_of_form_records_equals_morphology():
    # the analytic cavity volume (what the "excavated" normalisation puts in the blanket)
    # equals morphology's quadrature
    from ctem.run import cavity_volume_m3

    dtr = float(scaling.transition_diameter_m(1.62))
    d = np.array([3.0, 12.0, 3e4])
    v = form_records(d, transition_diameter_m=dtr, pixel_size_m=1.0, side_m=1e9)
    for row, di in zip(cavity_volume_m3(v), d):
        f = morphology.crater_dimensions(di, transition_diameter_m=dtr, pixel_size_m=1.0, side_m=1e9)
        assert row == pytest.approx(f.cavity_volume_m3(), rel=1e-5)


@pytest.mark.parametrize("centre_m", [(64.3, 64.6), (0.4, 127.8)])  # inside, and across the corner
def test_run_blanket_holds_the_cavity_volume_to_pixel_sampling(centre_m):
    # One crater with its blanket truncated at 2 R: l_c = min(2.3 R^1.006, 2 R) = 2 R, so there is
    # no ray zone and the blanket is the continuous annulus R..2R holding the cavity volume
    # (normalisation "excavated"). The grid differs from it only by sampling the thickness at pixel
    # centres: ~1.27 L/px pixels straddle an edge of length L, each misplacing a uniform fraction
    # in [-1/2, 1/2] of px^2 (standard deviation 1/sqrt(12)), times the jump T there. Four standard
    # deviations of that (1.6 % for R = 20 px) bound the difference; the old bound was 10 %.
    # The blanket is what the run adds to ejecta_thickness_m with ejecta on beyond the run without
    # (inside R that layer also holds the bowl's rise above the pre-impact plane).
    from ctem import ejecta
    from ctem.config import CraterSpec
    from ctem.run import cavity_volume_m3

    n, px, diameter_m = 128, 1.0, 40.0
    layers = []
    for enabled in (True, False):
        cfg = cfg_with(surface={"grid_size": n, "pixel_size_m": px}, impactors={"num_impacts": 0},
                       degradation={"slope_collapse": False}, craters=[],
                       ejecta={"enabled": enabled, "blanketing": False, "truncation_radii": 2.0})
        cfg = cfg.replace(craters=(CraterSpec(x_m=centre_m[0], y_m=centre_m[1], diameter_m=diameter_m),))
        layers.append(simulate(cfg, progress=False).state.surface.ejecta_thickness_m)
    blanket_m3 = float((layers[0] - layers[1]).sum()) * px**2
    dtr = float(scaling.transition_diameter_m(1.62))
    cavity_m3 = cavity_volume_m3(form_records(np.array([diameter_m]), transition_diameter_m=dtr,
                                              pixel_size_m=px, side_m=n * px))[0]
    # the thickness at both edges: the gravity-regime table (ctem-lunar: mu 0.55, Ybar 0),
    # R_t = R / 1.25 (simple crater), scaled so that R..2R holds the cavity volume
    radius_m = diameter_m / 2
    rt_m = radius_m / scaling.SIMPLE_TO_TRANSIENT_RATIO
    table = ejecta.ejecta_table(0.55)
    scale_m = cavity_m3 / table.fraction_between(radius_m / rt_m, 2 * radius_m / rt_m) / rt_m**2
    centres = 0.5 * (table.log_edges[1:] + table.log_edges[:-1])
    sd_m3 = 0.0
    for edge_m in (radius_m, 2 * radius_m):
        jump_m = scale_m * np.interp(np.log(edge_m / rt_m), centres, table.thickness)
        sd_m3 += jump_m * px**2 * np.sqrt(1.27 * 2 * np.pi * edge_m / px / 12.0)
    assert 4 * sd_m3 / cavity_m3 < 0.02
    assert blanket_m3 == pytest.approx(cavity_m3, abs=4 * sd_m3)


def test_form_records_equal_crater_dimensions():
    dtr = float(scaling.transition_diameter_m(1.62))
    d = np.array([0.7, 3.0, 150.0, 2.5e4, 3e5])
    v = form_records(d, transition_diameter_m=dtr, pixel_size_m=2.0, side_m=1e6)
    assert v.dtype == stamp.FORM_DTYPE
    for row, di in zip(v, d):
        f = morphology.crater_dimensions(di, transition_diameter_m=dtr, pixel_size_m=2.0, side_m=1e6)
        want = f.kernel_record()
        for name in ("radius_m", "depth_m", "rim_height_m", "floor_m", "rim_drop", "blend_factor", "reach_m"):
            np.testing.assert_allclose(row[name], want[name], rtol=1e-12, err_msg=name)
        assert row["plane_z0_m"] == row["plane_dzdx"] == row["plane_dzdy"] == 0.0
        assert row["blend_exponent"] == want["blend_exponent"] == 20.0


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


def test_kernel_records_are_built_by_name_with_every_field():
    from ctem._kernels.ejecta import EJECTA_DTYPE
    from ctem._numba import record

    rec = record(EJECTA_DTYPE, transient_radius_m=1.0, thickness_scale_m=2.0, inner_radius_m=3.0,
                 continuous_radius_m=4.0, max_radius_m=5.0)
    assert [float(rec[k]) for k in EJECTA_DTYPE.names] == [1.0, 2.0, 3.0, 4.0, 5.0]
    with pytest.raises(ValueError, match=r"missing \['continuous_radius_m', 'inner_radius_m'"):
        record(EJECTA_DTYPE, transient_radius_m=1.0, thickness_scale_m=2.0, max_radius_m=5.0)
    with pytest.raises(ValueError, match=r"unknown \['radius'\]"):
        record(EJECTA_DTYPE, transient_radius_m=1.0, thickness_scale_m=2.0, inner_radius_m=3.0,
               continuous_radius_m=4.0, max_radius_m=5.0, radius=1.0)


@pytest.mark.parametrize("room", ["every impact", "one id"])
def test_room_for_crater_ids_changes_no_bit_and_does_not_grow_with_untracked_impacts(monkeypatch, room):
    # A Sinus Medii run tracks a few per mille of its impacts: the per-crater arrays are sized
    # by the tracked share of the first chunk, not by the impacts. Room for every impact (the
    # old rule) or for one id (every array grown by doubling as ids come) gives the same bits.
    from ctem.run import loop as loop_mod
    from ctem.sandbox import sinus_medii_config

    cfg = sinus_medii_config(grid=64, seed=3, impactors_over_1m_per_km2=40.0)
    base = simulate(cfg, progress=False)
    capacity = base.state.craters["x_m"].size
    assert base.num_impacts > 50 * base.state.num_craters > 0
    assert base.state.num_craters < capacity < 0.05 * base.num_impacts
    monkeypatch.setattr(loop_mod._Run, "expected_craters",
                        (lambda self: self.total) if room == "every impact" else (lambda self: 1))
    other = simulate(cfg, progress=False)
    assert np.array_equal(other.state.surface.elevation_m, base.state.surface.elevation_m)
    assert other.truth.equals(base.truth)
