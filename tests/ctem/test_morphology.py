"""Crater form: kernel vs NumPy twin, profile against the formulas, symmetry, translation, slopes."""

import dataclasses

import numpy as np
import pytest

from ctem import morphology, scaling
from ctem._kernels import stamp as kernel
from ctem.errors import UserError
from ctem.surface import Surface
from tests.reference import stamp as reference

PIX_M = 10.0
DTR_M = float(scaling.transition_diameter_m(1.62))


def _form(diameter_m, **kw):
    return morphology.crater_dimensions(diameter_m, transition_diameter_m=DTR_M, pixel_size_m=PIX_M, **kw)


# centres: grid centre, the four borders, corners, fractional positions
CENTRES = [(16.0, 16.0), (0.0, 13.3), (31.9, 7.2), (12.6, 0.07), (20.4, 31.7), (0.3, 31.7), (5.5, 20.25)]


@pytest.mark.parametrize("row_c, col_c", CENTRES)
@pytest.mark.parametrize("diameter_m", [35.0, 120.0, 200.0])
def test_form_crater_matches_reference(row_c, col_c, diameter_m, rng):
    n = 32
    form = _form(diameter_m)
    elevation = rng.normal(size=(n, n))
    ejecta = np.abs(rng.normal(size=(n, n)))
    tag_id = rng.integers(0, 3, size=(n, n, 2)).astype(np.int32)
    baseline = rng.normal(size=(n, n, 2)).astype(np.float32)
    x_m, y_m = col_c * PIX_M, row_c * PIX_M
    plane = kernel.mean_plane(elevation, PIX_M, x_m, y_m, form.radius_m)
    np.testing.assert_allclose(plane, reference.mean_plane(elevation, PIX_M, x_m, y_m, form.radius_m), atol=1e-12)
    vec = form.kernel_record(*plane)
    e2, j2, b2 = elevation.copy(), ejecta.copy(), baseline.copy()
    kernel.form_crater(elevation, ejecta, tag_id, baseline, PIX_M, x_m, y_m, vec)
    reference.form_crater(e2, j2, tag_id, b2, PIX_M, x_m, y_m, vec)
    np.testing.assert_allclose(elevation, e2, rtol=0, atol=1e-10)
    np.testing.assert_allclose(ejecta, j2, rtol=0, atol=1e-10)
    np.testing.assert_allclose(baseline, b2, rtol=0, atol=2e-5)  # float32 accumulation
    if diameter_m == 200.0:
        assert form.reach_m > 0.5 * n * PIX_M  # the rim reach wraps onto itself: accumulation tested


def test_profile_depth_and_rim_height_match_formulas():
    n, d_m = 256, 1000.0
    s = Surface.flat(n, PIX_M, elevation_m=100.0)
    form = _form(d_m)
    assert form.depth_m == pytest.approx(0.19 * d_m) and form.rim_height_m == pytest.approx(0.039 * d_m)
    # the 1e-5 px cut-off reaches 10.8 km, beyond this 2.56 km grid; cut the rim at 1.2 km so
    # that no periodic image of the crater adds its uplift and the profile is the formula's
    form = dataclasses.replace(form, reach_m=1200.0)
    c = n // 2
    morphology.form_crater(s, c * PIX_M, c * PIX_M, form)
    z = s.elevation_m - 100.0
    # vertex of the bowl: d - h below the plane (ctem-as-coded 2.3)
    assert z[c, c] == pytest.approx(-(form.depth_m - form.rim_height_m), abs=1e-9)
    # along a row: z(r) = -(d-h) + d (r/R)^2 inside, h (R/r)^4.2 outside
    r_m = np.abs(np.arange(n) - c) * PIX_M
    np.testing.assert_allclose(z[c], form.profile_m(r_m), atol=1e-9)
    # rim crest pixel (r = R = 50 px) has height h; rim-to-floor depth d
    assert z[c, c + 50] == pytest.approx(form.rim_height_m)
    assert z.max() - z.min() == pytest.approx(form.depth_m)
    # uplift falls off as a power law with index 4.2
    assert z[c, c + 100] / z[c, c + 50] == pytest.approx(2.0**-4.2)


def test_complex_crater_has_flat_floor_at_pike_depth():
    d_m = 60e3
    form = morphology.crater_dimensions(d_m, transition_diameter_m=DTR_M, pixel_size_m=500.0)
    h_max = float(scaling.pike_floor_depth_m(d_m))
    assert form.floor_m == pytest.approx(form.rim_height_m - h_max)  # Pike depth from the rim crest
    s = Surface.flat(256, 500.0)
    # cut the rim at 2 R so that the periodic images of the crater do not lift its floor
    morphology.form_crater(s, 128 * 500.0, 128 * 500.0, dataclasses.replace(form, reach_m=d_m))
    floor = s.elevation_m[128, 128 - 40 : 128 + 41]  # |r| <= 20 km, inside the flat part
    np.testing.assert_allclose(floor, form.rim_height_m - h_max, atol=1e-9)
    as_coded = morphology.crater_dimensions(d_m, transition_diameter_m=DTR_M, pixel_size_m=500.0, floor="as-coded")
    assert as_coded.floor_m == pytest.approx(-h_max)
    # v1.1 only flattened above 2 D_tr
    assert morphology.crater_dimensions(1.5 * DTR_M, transition_diameter_m=DTR_M, pixel_size_m=500.0,
                                        floor="as-coded").floor_m == -np.inf


def test_rim_height_models_at_the_transition():
    below, above = DTR_M * (1 - 1e-9), DTR_M * (1 + 1e-9)
    cont = morphology.rim_height_m(np.array([below, above]), DTR_M, model="continuous")
    assert cont[1] == pytest.approx(cont[0], rel=1e-6)  # continuous at D_tr
    pike = morphology.rim_height_m(np.array([below, above]), DTR_M, model="pike1977")
    assert pike[1] / pike[0] == pytest.approx(0.236 * (DTR_M / 1e3) ** 0.399 / (0.039 * DTR_M / 1e3), rel=1e-6)
    # far above D_tr, the continuous model grows with Pike's exponent 0.399
    h1, h2 = morphology.rim_height_m(np.array([100e3, 200e3]), DTR_M)
    assert h2 / h1 == pytest.approx(2.0**0.399)
    with pytest.raises(UserError, match="rim_height_model"):
        morphology.rim_height_m(1e3, DTR_M, model="nope")


def test_crater_at_centre_is_fourfold_symmetric():
    n = 64
    s = Surface.flat(n, PIX_M)
    morphology.form_crater(s, 32 * PIX_M, 32 * PIX_M, _form(300.0))
    z = s.elevation_m
    # symmetric about row/col 32: compare the block centred on it
    block = z[1:, 1:]  # rows/cols 1..63, centre at index 31
    np.testing.assert_allclose(block, np.rot90(block), atol=1e-12)
    np.testing.assert_allclose(block, block[::-1, :], atol=1e-12)
    np.testing.assert_allclose(block, block.T, atol=1e-12)


@pytest.mark.parametrize("shift", [(5, -9), (-31, 17), (40, 3)])
def test_translation_commutes_with_periodic_roll(shift, rng):
    n = 48
    terrain = rng.normal(scale=3.0, size=(n, n))
    form = _form(220.0)
    x_m, y_m = 13.4 * PIX_M, 41.7 * PIX_M
    a = Surface(terrain.copy(), PIX_M)
    morphology.form_crater(a, x_m, y_m, form)
    b = Surface(np.roll(terrain, shift, axis=(0, 1)), PIX_M)
    morphology.form_crater(b, x_m + shift[1] * PIX_M, y_m + shift[0] * PIX_M, form)
    np.testing.assert_allclose(b.elevation_m, np.roll(a.elevation_m, shift, axis=(0, 1)), atol=1e-9)


def test_crater_on_tilted_plane_has_the_same_shape_relative_to_the_plane():
    n = 96
    rows, cols = np.indices((n, n)) * PIX_M
    # a tilt that is periodic would need wrapping; use a plane and a crater far from the seam
    tilt = 0.05 * cols - 0.03 * rows
    form = _form(250.0)
    x_m, y_m = 47.3 * PIX_M, 48.6 * PIX_M
    tilted = Surface(tilt.copy(), PIX_M)
    flat = Surface.flat(n, PIX_M)
    plane = morphology.form_crater(tilted, x_m, y_m, form)
    morphology.form_crater(flat, x_m, y_m, form)
    assert plane[1] == pytest.approx(0.05) and plane[2] == pytest.approx(-0.03)
    np.testing.assert_allclose(tilted.elevation_m - tilt, flat.elevation_m, atol=1e-9)


def test_rim_raises_baselines_of_tagged_layers_only_and_ejecta_floor():
    n = 64
    s = Surface.flat(n, PIX_M)
    s.ejecta_thickness_m[:] = 5.0
    tag_id = np.zeros((n, n, 2), np.int32)
    tag_id[:, :, 0] = 7
    baseline = np.zeros((n, n, 2), np.float32)
    form = dataclasses.replace(_form(200.0), reach_m=300.0)  # within half the grid: no wrapped uplift
    morphology.form_crater(s, 32 * PIX_M, 32 * PIX_M, form, tag_id=tag_id, tag_baseline_m=baseline)
    uplift = np.where(s.distance_grid_m(32 * PIX_M, 32 * PIX_M) >= form.radius_m, s.elevation_m, 0.0)
    np.testing.assert_allclose(baseline[:, :, 0], uplift, atol=1e-5)
    assert not baseline[:, :, 1].any()
    # interior: the ejecta cover lost what the elevation lost, floored at 0
    assert s.ejecta_thickness_m[32, 32] == 0.0
    np.testing.assert_allclose(s.ejecta_thickness_m[32, 41], 5.0 + s.elevation_m[32, 41])
    assert s.elevation_m[32, 41] > 0 and s.ejecta_thickness_m[32, 36] == 0.0 and s.elevation_m[32, 36] < -5.0


def test_too_large_crater_is_rejected():
    s = Surface.flat(32, PIX_M)
    with pytest.raises(UserError, match="diameter_m"):
        morphology.form_crater(s, 0.0, 0.0, _form(250.0))
    with pytest.raises(UserError, match="diameter_m"):
        _form(-1.0)


def test_cavity_volume_of_a_paraboloid():
    form = _form(1000.0)
    # depth below the plane d - h at the centre, zero at r0 = R sqrt((d-h)/d): paraboloid pi r0^2 (d-h) / 2
    a = form.depth_m - form.rim_height_m
    r0 = form.radius_m * np.sqrt(a / form.depth_m)
    assert form.cavity_volume_m3() == pytest.approx(np.pi * r0**2 * a / 2, rel=1e-6)
