"""Tag layers: the kernel against its NumPy twin, the footprint, cookie cutting, full layers."""

import numpy as np
import pytest

from ctem._kernels import tags as kernel
from ctem.errors import UserError
from ctem.tags import TagLayers, footprint_radius_m, tag_crater
from tests.reference import tags as reference

N = 40
PX = 5.0


def random_layers(rng, num_layers=3, num_old=12, n=N):
    """Layers pre-filled with random tags of `num_old` craters of random diameters."""
    layers = TagLayers.empty(n, num_layers=num_layers, max_num_craters=num_old + 1)
    layers.crater_diameter_m[1:num_old + 1] = rng.uniform(10.0, 200.0, num_old)
    filled = rng.random(layers.tag_id.shape) < 0.5
    layers.tag_id[filled] = rng.integers(1, num_old + 1, filled.sum())
    layers.tag_is_rim[filled] = rng.integers(0, 2, filled.sum())
    layers.tag_baseline_m[filled] = rng.normal(size=filled.sum())
    layers.tag_original_depth_m[filled] = rng.normal(size=filled.sum())
    return layers


def arrays(layers):
    return [a.copy() for a in (layers.tag_id, layers.tag_is_rim, layers.tag_baseline_m,
                               layers.tag_original_depth_m)]


@pytest.mark.parametrize("x_px, y_px", [(20.0, 20.0), (0.0, 20.0), (39.6, 20.2), (20.3, 0.4),
                                        (17.5, 39.9), (0.2, 39.7), (13.37, 24.81)])
@pytest.mark.parametrize("ratio", [0.0, 0.5, 1.0, 3.0])
def test_kernel_matches_reference_at_borders_and_fractional_centres(rng, x_px, y_px, ratio):
    layers = random_layers(rng)
    new_id = layers.max_num_craters
    diameter_m = rng.uniform(40.0, 120.0)
    layers.crater_diameter_m[new_id] = diameter_m
    elevation_m = rng.normal(size=(N, N))
    plane = (rng.normal(), rng.normal(0, 0.1), rng.normal(0, 0.1))
    args = (elevation_m, PX, x_px * PX, y_px * PX, diameter_m, new_id, *plane,
            layers.crater_diameter_m, ratio)
    expected = arrays(layers)
    want = reference.tag_crater(*expected, *args)
    got = kernel.tag_crater(layers.tag_id, layers.tag_is_rim, layers.tag_baseline_m,
                            layers.tag_original_depth_m, *args)
    assert tuple(got) == want
    np.testing.assert_array_equal(layers.tag_id, expected[0])
    np.testing.assert_array_equal(layers.tag_is_rim, expected[1])
    np.testing.assert_allclose(layers.tag_baseline_m, expected[2], rtol=1e-6, atol=1e-6)
    np.testing.assert_allclose(layers.tag_original_depth_m, expected[3], rtol=1e-6, atol=1e-6)


def test_footprint_is_the_paper_circle_for_large_craters_and_one_pixel_wider_for_small():
    # Paper Section 2.3.1: a circle of diameter 1.05 D_c; small craters reach >= 1 px out.
    assert footprint_radius_m(1000.0, 6.0) == pytest.approx(525.0)
    assert footprint_radius_m(60.0, 6.0) == pytest.approx(36.0)
    n, px, d_m = 200, 1.0, 120.0
    layers = TagLayers.empty(n, num_layers=1)
    num = tag_crater(layers, np.zeros((n, n)), pixel_size_m=px, x_m=100.3, y_m=99.8,
                     diameter_m=d_m, crater_id=1, plane=(0.0, 0.0, 0.0))
    # Pixel count of a disk: pi r^2 to within the perimeter (Gauss circle bound ~ 2 pi r).
    r_f = 0.525 * d_m
    assert abs(num - np.pi * r_f**2) < 2 * np.pi * r_f
    rim = layers.tag_is_rim[:, :, 0].astype(bool)
    ring = np.pi * (r_f**2 - (d_m / 2) ** 2)
    assert abs(rim.sum() - ring) < 2 * np.pi * r_f
    # Every small crater, whatever its centre, has rim pixels.
    rng = np.random.default_rng(5)
    for d_px in (1.5, 2.5, 4.0, 7.0, 15.0):
        layers = TagLayers.empty(32, num_layers=1)
        x, y = rng.uniform(0, 32, 2)
        tag_crater(layers, np.zeros((32, 32)), pixel_size_m=1.0, x_m=x, y_m=y, diameter_m=d_px,
                   crater_id=1, plane=(0.0, 0.0, 0.0))
        assert layers.tag_is_rim.sum() >= 4


def test_stored_baseline_and_original_depth_of_a_fresh_parabolic_crater():
    # Tilted surface: the baseline is the pre-impact plane; the deepest original depth is
    # the bowl depth below the mean rim, d = 0.19 D as formed (ctem-as-coded 2.3).
    n, px, d_m = 96, 4.0, 200.0
    cols = np.arange(n) * px
    elevation_m = 0.05 * cols[None, :] - 0.02 * cols[:, None] + 3.0
    layers = TagLayers.empty(n, num_layers=2)
    x_m, y_m = 190.0, 194.0
    plane = reference.form_parabolic_crater(elevation_m, layers.tag_id, layers.tag_baseline_m,
                                            px, x_m, y_m, d_m)
    assert plane[1] == pytest.approx(0.05) and plane[2] == pytest.approx(-0.02)
    tag_crater(layers, elevation_m, pixel_size_m=px, x_m=x_m, y_m=y_m, diameter_m=d_m,
               crater_id=1, plane=plane)
    tagged = layers.tag_id[:, :, 0] == 1
    pre_impact = 0.05 * cols[None, :] - 0.02 * cols[:, None] + 3.0
    np.testing.assert_allclose(layers.tag_baseline_m[:, :, 0][tagged], pre_impact[tagged], atol=1e-4)
    depth = layers.tag_original_depth_m[:, :, 0][tagged]
    # Mean rim is slightly below the crest (rim pixels lie outside R): depth within 3 %.
    assert depth.max() == pytest.approx(0.19 * d_m, rel=0.03)


def test_large_crater_cuts_small_one_where_they_overlap_and_not_vice_versa():
    n, px = 100, 10.0
    layers = TagLayers.empty(n, num_layers=4)
    flat = np.zeros((n, n))
    zero = (0.0, 0.0, 0.0)
    tag_crater(layers, flat, pixel_size_m=px, x_m=500.0, y_m=500.0, diameter_m=200.0,
               crater_id=1, plane=zero)
    small_before = (layers.tag_id == 1).sum()
    tag_crater(layers, flat, pixel_size_m=px, x_m=650.0, y_m=500.0, diameter_m=400.0,
               crater_id=2, plane=zero)
    left = (layers.tag_id == 1).any(axis=2)
    assert 0 < left.sum() < small_before
    # The survivors are exactly those outside the new footprint.
    rows, cols = np.nonzero(left)
    assert np.all(np.hypot(cols * px - 650.0, rows * px - 500.0) > footprint_radius_m(400.0, px))
    # Small craters inside a large one never erase it.
    big_before = (layers.tag_id == 2).sum()
    for k, x in enumerate((600.0, 650.0, 700.0)):
        tag_crater(layers, flat, pixel_size_m=px, x_m=x, y_m=520.0, diameter_m=60.0,
                   crater_id=3 + k, plane=zero)
    assert (layers.tag_id == 2).sum() == big_before


def test_cookie_cut_ratio_three_cuts_larger_older_craters_as_coded():
    # v1.1 COOKIESIZE = 3: a new crater erases older craters up to 3x its size.
    flat = np.zeros((60, 60))
    zero = (0.0, 0.0, 0.0)
    for ratio, survives in ((1.0, True), (3.0, False)):
        layers = TagLayers.empty(60, num_layers=3)
        tag_crater(layers, flat, pixel_size_m=1.0, x_m=30, y_m=30, diameter_m=30.0, crater_id=1,
                   plane=zero, cookie_cut_ratio=ratio)
        tag_crater(layers, flat, pixel_size_m=1.0, x_m=30, y_m=30, diameter_m=12.0, crater_id=2,
                   plane=zero, cookie_cut_ratio=ratio)
        at_centre = layers.tag_id[30, 30]
        assert (1 in at_centre) is survives and 2 in at_centre
        assert layers.num_cut == (0 if survives else (layers.tag_id == 2).sum())


def test_full_layers_drop_the_smallest_tag_and_count_it():
    flat = np.zeros((30, 30))
    zero = (0.0, 0.0, 0.0)
    layers = TagLayers.empty(30, num_layers=2)
    for cid, d in ((1, 20.0), (2, 16.0)):
        tag_crater(layers, flat, pixel_size_m=1.0, x_m=15, y_m=15, diameter_m=d, crater_id=cid,
                   plane=zero)
    # Paper cookie cutting: the new 6 m crater is the smallest where both layers are full.
    tagged = tag_crater(layers, flat, pixel_size_m=1.0, x_m=15, y_m=15, diameter_m=6.0,
                        crater_id=3, plane=zero)
    assert tagged == 0 and layers.num_dropped == (np.hypot(*np.indices((30, 30)) - 15) <= 4).sum()
    # Without cookie cutting a larger new crater displaces the smallest stored one.
    layers = TagLayers.empty(30, num_layers=2)
    for cid, d in ((1, 8.0), (2, 5.0), (3, 12.0)):
        tag_crater(layers, flat, pixel_size_m=1.0, x_m=15, y_m=15, diameter_m=d, crater_id=cid,
                   plane=zero, cookie_cut_ratio=0.0)
    assert set(layers.tag_id[15, 15]) == {1, 3}
    assert layers.num_dropped == (np.hypot(*np.indices((30, 30)) - 15) <= 3.5).sum()


def test_crater_straddling_the_border_tags_the_rolled_footprint(rng):
    n = 48
    elevation_m = rng.normal(size=(n, n))
    centre = TagLayers.empty(n, num_layers=2)
    tag_crater(centre, elevation_m, pixel_size_m=1.0, x_m=24.3, y_m=23.6, diameter_m=30.0,
               crater_id=1, plane=(0.1, 0.01, -0.02))
    shift = (-24, 24)
    border = TagLayers.empty(n, num_layers=2)
    tag_crater(border, np.roll(elevation_m, shift, axis=(0, 1)), pixel_size_m=1.0,
               x_m=24.3 + 24 - 48, y_m=23.6 - 24, diameter_m=30.0, crater_id=1,
               plane=(0.1, 0.01, -0.02))
    for a, b in zip(arrays(centre), arrays(border)):
        np.testing.assert_allclose(np.roll(a, shift, axis=(0, 1)), b, atol=1e-5)


def test_footprint_wider_than_the_grid_tags_each_pixel_once(rng):
    n = 16
    layers = TagLayers.empty(n, num_layers=2)
    want = arrays(layers)
    args = (rng.normal(size=(n, n)), 1.0, 3.3, 7.7, 40.0, 1, 0.0, 0.0, 0.0,
            np.array([0.0, 40.0]), 1.0)
    got = kernel.tag_crater(layers.tag_id, layers.tag_is_rim, layers.tag_baseline_m,
                            layers.tag_original_depth_m, *args)
    assert tuple(got) == reference.tag_crater(*want, *args) == (n * n, 0, 0)
    assert np.all(layers.tag_id[:, :, 0] == 1) and np.all(layers.tag_id[:, :, 1] == 0)


def test_bad_input_raises_one_line_user_error():
    layers = TagLayers.empty(8, num_layers=1)
    z = np.zeros((8, 8))
    ok = dict(pixel_size_m=1.0, x_m=4.0, y_m=4.0, diameter_m=2.0, crater_id=1, plane=(0.0, 0.0, 0.0))
    for key, bad in (("pixel_size_m", 0.0), ("diameter_m", -3.0), ("crater_id", 0),
                     ("cookie_cut_ratio", -1.0)):
        with pytest.raises(UserError, match=key):
            tag_crater(layers, z, **{**ok, key: bad})
    with pytest.raises(UserError, match="num_layers"):
        TagLayers.empty(8, num_layers=0)


def test_memory_of_a_2000_grid_with_ten_layers_and_a_million_craters_fits_4_gb():
    # 2000^2 px x 10 layers x 13 B = 520 MB of tags; the tally adds at most 8 B per tag.
    tags_only = TagLayers.estimate_nbytes(2000, 10, 10**6, during_tally=False)
    assert tags_only == 2000**2 * 10 * 13 + (10**6 + 1) * 9
    assert TagLayers.estimate_nbytes(2000, 10, 10**6) < 4 * 2**30
    small = TagLayers.empty(50, num_layers=4, max_num_craters=99)
    assert small.nbytes == TagLayers.estimate_nbytes(50, 4, 99, during_tally=False)


def test_capacity_grows_for_new_ids():
    layers = TagLayers.empty(10, num_layers=1, max_num_craters=2)
    tag_crater(layers, np.zeros((10, 10)), pixel_size_m=1.0, x_m=5, y_m=5, diameter_m=3.0,
               crater_id=7, plane=(0.0, 0.0, 0.0))
    assert layers.max_num_craters >= 7 and layers.crater_diameter_m[7] == 3.0
    assert layers.pixel_counts()[7] == (layers.tag_id == 7).sum() > 0
