"""Ejecta: ballistic table physics, kernel vs twin (borders, fractional centres, wrap), volumes."""

import numpy as np
import pytest

from ctem import ejecta, morphology, scaling
from ctem._kernels import ejecta as kernel
from ctem._kernels import stamp
from ctem.errors import UserError
from ctem.surface import Surface
from tests.reference import ejecta as reference

PIX_M = 10.0
TABLE = ejecta.ejecta_table(0.55)


def _blanket(diameter_m, **kw):
    form = morphology.crater_dimensions(diameter_m, transition_diameter_m=1e5, pixel_size_m=PIX_M)
    return form, ejecta.ejecta_blanket(form, diameter_m / 2 / scaling.SIMPLE_TO_TRANSIENT_RATIO, TABLE, **kw)


def test_gravity_regime_speed_vanishes_at_transient_rim():
    # MRF15 Eqs. 1-2 with Ybar = 0: v_ef(R_g) = 0, so material from the rim lands where it starts
    assert ejecta.landing_ratio(1.0, 0.55) == pytest.approx(1.0)
    # closer to the centre it lands farther out (monotone over the launch radii that matter)
    x = np.linspace(0.05, 1.0, 200)
    assert np.all(np.diff(ejecta.landing_ratio(x, 0.55)) < 0)
    # range of a 45-deg launch at x = 0.5: x + C^2 (x^-2/mu - x) sin(90 deg)
    c2 = scaling.c_vpg(0.55) ** 2
    theta = 55 - 20 * 0.5
    assert ejecta.landing_ratio(0.5, 0.55) == pytest.approx(0.5 + c2 * (0.5 ** (-2 / 0.55) - 0.5) * np.sin(np.deg2rad(2 * theta)))


def test_table_conserves_launched_volume():
    # every launched volume lands in some bin or beyond the table: bins + beyond = 1
    centres_area = np.pi * np.diff(np.exp(2 * TABLE.log_edges))
    landed = np.sum(TABLE.thickness * centres_area)
    assert landed + TABLE.beyond_fraction[-1] == pytest.approx(1.0, abs=1e-9)
    assert np.all(TABLE.thickness >= 0) and np.all(np.diff(TABLE.beyond_fraction) <= 1e-12)


@pytest.mark.parametrize("x0", [0.3, 0.5, 0.7, 0.9])
def test_volume_launched_inside_a_radius_lands_beyond_its_landing_distance(x0):
    """The launched volume inside ``r = x0 R_t`` is ``x0^3`` of V_L (a hemispherical
    excavation, volume ~ r^3; MRF15 Sec. 2.4), and since l(x) falls with x (gravity regime)
    all of it lands beyond ``l(x0)``: the table's beyond-fraction there is ``x0^3``, to the
    bin's resolution (the slope of x^3 against ln l times one bin)."""
    l0 = float(ejecta.landing_ratio(x0, 0.55))
    beyond = np.interp(np.log(l0), TABLE.log_edges, TABLE.beyond_fraction)
    x1 = 1.001 * x0
    slope = (x1**3 - x0**3) / abs(np.log(float(ejecta.landing_ratio(x1, 0.55))) - np.log(l0))
    assert beyond == pytest.approx(x0**3, abs=slope * np.diff(TABLE.log_edges)[0])


def test_thickness_falls_as_the_point_source_power_law():
    # far from the rim x = r/R_g -> 0, l ~ v^2 ~ x^(-2/mu) and dV ~ d(x^3), so
    # T ~ x^2 dx / (l dl) ~ l^-(2 + 3 mu / 2): -2.825 for mu = 0.55
    centres = np.exp(0.5 * (TABLE.log_edges[1:] + TABLE.log_edges[:-1]))
    far = (centres > 20) & (centres < 60)
    slope = np.polyfit(np.log(centres[far]), np.log(TABLE.thickness[far]), 1)[0]
    assert slope == pytest.approx(-(2 + 1.5 * 0.55), abs=0.03)
    _, blanket = _blanket(1000.0)
    assert blanket.thickness_m(0.9 * blanket.radius_m) == 0.0


def _hand_thickness(landing, mu=0.55):
    """Blanket thickness [in V_L / R_t^2] at landing distances `landing` [R_t], gravity regime.

    Written from MRF15 Eqs. 1-3 alone: material launched at x = r/R_t (volume 3 x^2 dx) lands at
    l(x) = x + C^2 (x^(-2/mu) - x) sin(2 theta), theta = 55 - 20 x deg, and spreads over the
    ring 2 pi l |dl/dx| dx, so T(l) = 3 x^2 / (2 pi l |dl/dx|); l(x) is decreasing on (0, 1].
    """
    c2 = scaling.c_vpg(mu) ** 2
    x = np.geomspace(0.02, 1.0, 200001)
    two_theta = np.deg2rad(2.0 * (55.0 - 20.0 * x))
    l = x + c2 * (x ** (-2 / mu) - x) * np.sin(two_theta)
    dl_dx = (1.0 - c2 * ((2 / mu) * x ** (-2 / mu - 1) + 1.0) * np.sin(two_theta)
             - c2 * (x ** (-2 / mu) - x) * np.cos(two_theta) * 2.0 * np.deg2rad(20.0))
    t = 3 * x**2 / (2 * np.pi * l * np.abs(dl_dx))
    assert np.all(np.diff(l) < 0)
    return np.interp(np.log(landing), np.log(l[::-1]), t[::-1])


def test_proximal_blanket_is_the_ballistic_profile_of_eqs_1_to_3():
    # Near the rim the gravity term of Eq. 1 steepens the blanket beyond the point-source -2.825
    # (Fassett et al. 2011 measured -2.8 for Orientale, McGetchin et al. 1973 about -3). The
    # table bins volume in log l with width dlog; averaging and interpolating a power law of
    # slope s there errs by about (s dlog)^2 relative, which bounds both comparisons below.
    form, blanket = _blanket(1000.0)
    r = np.linspace(blanket.radius_m, blanket.continuous_radius_m, 40)
    want = blanket.thickness_scale_m * _hand_thickness(r / blanket.transient_radius_m)
    got = blanket.thickness_m(r)
    slope_want = np.polyfit(np.log(r / blanket.radius_m), np.log(want), 1)[0]
    tol = (slope_want * np.diff(TABLE.log_edges)[0]) ** 2  # 1.1e-3
    np.testing.assert_allclose(got, want, rtol=tol)
    slope = np.polyfit(np.log(r / blanket.radius_m), np.log(got), 1)[0]
    assert slope == pytest.approx(slope_want, abs=tol / np.log(r[-1] / r[0]))
    assert slope_want < -(2 + 1.5 * 0.55) - 0.5  # -3.77 for a 1 km simple crater (R_t = 0.8 R)


def test_excavated_normalisation_puts_the_cavity_volume_in_the_blanket():
    form, blanket = _blanket(1000.0)
    assert blanket.deposited_to_excavated == pytest.approx(1.0, rel=1e-9)
    assert blanket.deposited_volume_m3 == pytest.approx(form.cavity_volume_m3(), rel=1e-9)
    # integrating the continuous profile to l_max gives the same volume
    r = np.linspace(blanket.radius_m, blanket.max_radius_m, 200001)
    vol = np.trapezoid(blanket.thickness_m(r) * 2 * np.pi * r, r)
    assert vol == pytest.approx(form.cavity_volume_m3(), rel=2e-3)
    _, coded = _blanket(1000.0, normalisation="as-coded")
    assert 0 < coded.deposited_to_excavated < 1  # the v1.1 formula puts less in the blanket
    with pytest.raises(UserError, match="normalisation"):
        _blanket(1000.0, normalisation="x")


CENTRES = [(24.0, 24.0), (0.0, 13.3), (47.9, 7.2), (12.6, 0.07), (20.4, 47.7), (5.5, 20.25)]


@pytest.mark.parametrize("row_c, col_c", CENTRES)
@pytest.mark.parametrize("diameter_m", [40.0, 150.0])
def test_ejecta_window_matches_reference(row_c, col_c, diameter_m, rng):
    n = 48
    _, blanket = _blanket(diameter_m)
    rays = ejecta.draw_ray_reaches_m(blanket, rng=rng)
    x_m, y_m = col_c * PIX_M, row_c * PIX_M
    spec = np.zeros(stamp.WIN_SIZE, np.int64)
    stamp.window_spec(spec, n, PIX_M, x_m, y_m, blanket.max_radius_m, 1)
    h, w = spec[stamp.WIN_HEIGHT], spec[stamp.WIN_WIDTH]
    got, want = np.full((h + 2, w + 2), 7.0), np.zeros((h, w))
    kernel.ejecta_window(got, spec, PIX_M, x_m, y_m, blanket.kernel_record(), TABLE.profile, rays)
    reference.ejecta_window(want, spec, PIX_M, x_m, y_m, blanket.kernel_record(), TABLE.profile, rays)
    np.testing.assert_allclose(got[:h, :w], want, rtol=1e-12, atol=1e-12)
    if diameter_m == 150.0:
        assert blanket.max_radius_m > 0.5 * n * PIX_M and h == n  # wrapped, accumulated blanket
    e1, j1 = rng.normal(size=(n, n)), np.zeros((n, n))
    e2, j2 = e1.copy(), j1.copy()
    kernel.add_window(e1, j1, spec, got)
    reference.add_window(e2, j2, spec, want)
    np.testing.assert_allclose(e1, e2, atol=1e-12)
    np.testing.assert_allclose(j1, j2, atol=1e-12)


def test_rays_carry_the_annulus_volume(rng):
    # with rays of equal reach L the coverage c(l) is exact and the ray zone holds
    # the continuous profile's volume between l_c and L (up to pixelisation)
    n, pix = 512, 2.0
    form = morphology.crater_dimensions(200.0, transition_diameter_m=1e5, pixel_size_m=pix)
    blanket = ejecta.ejecta_blanket(form, 80.0, TABLE)
    s = Surface.flat(n, pix)
    rays = np.full(20, blanket.max_radius_m)
    report = ejecta.emplace_ejecta(s, 256 * pix, 256 * pix, blanket, rng=rng, soften_factor=0.0, ray_reach_m=rays)
    # The grid holds the excavated cavity volume (morphology's number, the normalisation), up to
    # sampling the blanket at pixel centres. Its largest error is the jump from 0 to the thickest
    # blanket at the rim R: a ring of half a pixel there holds T(R) 2 pi R pix / 2 (2 % here).
    r = np.linspace(blanket.radius_m, blanket.max_radius_m, 100001)
    expected = np.trapezoid(blanket.thickness_m(r) * 2 * np.pi * r, r)
    assert expected == pytest.approx(form.cavity_volume_m3(), rel=1e-3)
    rim_band_m3 = float(blanket.thickness_m(blanket.radius_m)) * 2 * np.pi * blanket.radius_m * pix / 2
    assert s.volume_m3() == pytest.approx(form.cavity_volume_m3(), abs=rim_band_m3)
    assert report.deposited_volume_m3 == pytest.approx(s.volume_m3(), rel=1e-12)
    np.testing.assert_allclose(s.ejecta_thickness_m, s.elevation_m)


def test_emplacement_with_blanketing_diffusion_conserves_terrain_volume(rng):
    n = 64
    terrain = rng.normal(scale=5.0, size=(n, n))
    s = Surface(terrain.copy(), PIX_M)
    _, blanket = _blanket(150.0)
    report = ejecta.emplace_ejecta(s, 100.0, 630.0, blanket, rng=rng)
    assert report.num_substeps >= 1
    # diffusion moved terrain but kept its volume; the ejecta added exactly its own
    assert s.volume_m3() - terrain.sum() * PIX_M**2 == pytest.approx(report.deposited_volume_m3, rel=1e-10)
    assert not np.allclose(s.elevation_m - s.ejecta_thickness_m, terrain)  # the terrain was smoothed
    s2 = Surface(terrain.copy(), PIX_M)
    ejecta.emplace_ejecta(s2, 100.0, 630.0, blanket, rng=np.random.default_rng(5))
    s3 = Surface(terrain.copy(), PIX_M)
    ejecta.emplace_ejecta(s3, 100.0, 630.0, blanket, rng=np.random.default_rng(5))
    assert np.array_equal(s2.elevation_m, s3.elevation_m) # same seed, same result


def test_bad_ray_reach_is_rejected(rng):
    s = Surface.flat(32, PIX_M)
    _, blanket = _blanket(40.0)
    with pytest.raises(UserError, match="ray_reach_m"):
        ejecta.emplace_ejecta(s, 0.0, 0.0, blanket, rng=rng, ray_reach_m=np.full(20, 10 * blanket.max_radius_m))
    with pytest.raises(UserError, match="soften_factor"):
        ejecta.emplace_ejecta(s, 0.0, 0.0, blanket, rng=rng, soften_factor=-1.0)
