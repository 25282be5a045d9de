"""Tests of ctem.production: seeded KS tests of every sampler against its CDF, Poisson counts."""

import math

import numpy as np
import pytest
from scipy import stats

from ctem import production
from ctem.errors import UserError

#: KS tests use n = 20000 draws and accept p > 1e-3 (a correct sampler fails 1 seed in 1000).
N_DRAWS = 20_000
P_MIN = 1e-3


@pytest.fixture
def rng():
    return np.random.default_rng(20150101)


# --- power law -------------------------------------------------------------------------

@pytest.mark.parametrize("p, lo, hi", [(3.0, 1.0, math.inf), (2.0, 10.0, 1e4), (3.25, 0.5, 2.0)])
def test_power_law_sampler_ks(rng, p, lo, hi):
    sfd = production.PowerLawSFD(exponent=p, d_min_m=lo, d_max_m=hi)
    d = sfd.sample(N_DRAWS, rng=rng)
    assert d.min() >= lo and d.max() <= hi
    assert stats.kstest(d, sfd.cdf).pvalue > P_MIN


def test_power_law_cumulative_slope_and_bounds():
    sfd = production.PowerLawSFD(exponent=3.0, d_min_m=1.0)
    assert float(sfd.fraction_larger(2.0)) == pytest.approx(2.0**-3)
    assert float(sfd.fraction_larger(0.5)) == 1.0
    truncated = production.PowerLawSFD(exponent=3.0, d_min_m=1.0, d_max_m=10.0)
    assert float(truncated.fraction_larger(10.0)) == 0.0
    with pytest.raises(UserError, match="d_max_m"):
        production.PowerLawSFD(exponent=3.0, d_min_m=2.0, d_max_m=1.0)
    with pytest.raises(UserError, match="exponent"):
        production.PowerLawSFD(exponent=-1.0, d_min_m=2.0)


def test_same_seed_same_draws():
    sfd = production.PowerLawSFD(exponent=3.0, d_min_m=1.0)
    a = sfd.sample(100, rng=np.random.default_rng(3))
    b = sfd.sample(100, rng=np.random.default_rng(3))
    np.testing.assert_array_equal(a, b)


# --- Gault step populations ------------------------------------------------------------

def test_gault_terrains_classes_and_ratios():
    ta = production.gault_step_population("terra-alta")
    assert ta.diameters_m.size == 7 and ta.diameters_m[-1] == 0.35
    np.testing.assert_allclose(ta.diameters_m[[0, 5]], [5e-3, 0.17])
    np.testing.assert_allclose(ta.diameters_m[1:6] / ta.diameters_m[:5], 34 ** 0.2)
    # MRF15 Table 1 smallest counted classes: 1.01, 2.05, 4.15, 8.40 cm
    np.testing.assert_allclose(ta.diameters_m[1:5] * 100, [1.01, 2.05, 4.15, 8.40], atol=0.005)
    np.testing.assert_allclose(ta.relative_numbers[:-1] / ta.relative_numbers[1:], 6.0)
    assert ta.relative_numbers[-1] == 1.0
    for name, k in (("mare-exemplum", 10), ("mare-nostrum", 16)):
        pop = production.gault_step_population(name)
        assert pop.diameters_m.size == 6
        np.testing.assert_allclose(pop.relative_numbers[:-1] / pop.relative_numbers[1:], k)
        assert pop.equivalent_exponent == pytest.approx(math.log(k + 1) / math.log(2))
    assert ta.equivalent_exponent == pytest.approx(math.log(7) / math.log(2))
    with pytest.raises(UserError, match="terra-alta"):
        production.gault_step_population("mare-imbrium")


def test_gault_sampler_chi_square(rng):
    pop = production.gault_step_population("mare-nostrum")
    d = pop.sample(N_DRAWS, rng=rng)
    counts = np.array([(d == c).sum() for c in pop.diameters_m])
    assert counts.sum() == N_DRAWS
    expected = N_DRAWS * pop.fractions
    big = expected >= 5  # chi-square validity; merge the rare large classes
    obs = np.append(counts[big], counts[~big].sum())
    exp = np.append(expected[big], expected[~big].sum())
    assert stats.chisquare(obs, exp).pvalue > P_MIN


def test_gault_cumulative_fraction():
    pop = production.gault_step_population(6.0, n_classes=3, d_min_m=1.0, d_max_m=4.0)
    # numbers 36, 6, 1 for D = 1, 2, 4
    np.testing.assert_allclose(pop.cumulative_fraction_at_least([1.0, 2.0, 3.0, 4.0, 5.0]),
                               np.array([43, 7, 1, 1, 0]) / 43)


# --- tabulated SFDs --------------------------------------------------------------------

def _tabulated_power_law(p=2.5):
    d = np.geomspace(1.0, 1e3, 31)
    return production.TabulatedSFD(diameters_m=d, cumulative_number=1e6 * d**-p)


def test_tabulated_log_log_interpolation_is_exact_for_power_laws():
    sfd = _tabulated_power_law()
    x = np.geomspace(1.0, 1e3, 57)
    np.testing.assert_allclose(sfd.number_larger(x), 1e6 * x**-2.5, rtol=1e-12)
    np.testing.assert_allclose(sfd.diameter_at_number(sfd.number_larger(x)), x, rtol=1e-12)


def test_tabulated_sampler_ks_against_analytic(rng):
    sfd = _tabulated_power_law()
    d = sfd.sample(N_DRAWS, rng=rng, d_min_m=2.0, d_max_m=500.0)
    analytic = production.PowerLawSFD(exponent=2.5, d_min_m=2.0, d_max_m=500.0)
    assert stats.kstest(d, analytic.cdf).pvalue > P_MIN


def test_tabulated_sampler_ks_against_main_belt_table(rng):
    sfd = production.main_belt_sfd()
    d = sfd.sample(N_DRAWS, rng=rng, d_min_m=1e3, d_max_m=500e3)
    n_lo, n_hi = sfd.number_larger(1e3), sfd.number_larger(500e3)
    cdf = lambda x: (n_lo - sfd.number_larger(x)) / (n_lo - n_hi)  # noqa: E731
    assert stats.kstest(d, cdf).pvalue > P_MIN


def test_tabulated_validation():
    with pytest.raises(UserError, match="increasing"):
        production.TabulatedSFD(diameters_m=[2.0, 1.0], cumulative_number=[2.0, 1.0])
    with pytest.raises(UserError, match="decreasing"):
        production.TabulatedSFD(diameters_m=[1.0, 2.0], cumulative_number=[1.0, 2.0])


def test_shipped_tables_load():
    lp = production.lunar_production_sfd()
    assert lp.diameters_m[0] == pytest.approx(1e-3, rel=0.01) and lp.diameters_m[-1] > 5e5
    mb = production.main_belt_sfd()
    assert float(mb.number_larger(913e3)) == pytest.approx(1.0)


# --- impactor counts -------------------------------------------------------------------

def test_expected_count_scales_with_npf_area_and_sfd_shape():
    sfd = production.PowerLawSFD(exponent=2.0, d_min_m=100.0)
    # N(>1 km) / N(>10 km) = 100 for p = 2; 1e-6 per km^2 over 1e6 km^2 = 1 impactor > 10 km
    n = production.expected_impactor_count(1e-6, 1e12, sfd, d_min_m=1e3)
    assert n == pytest.approx(100.0)
    tab = _tabulated_power_law(2.0)
    assert production.expected_impactor_count(1e-6, 1e12, tab, d_min_m=1.0,
                                              reference_diameter_m=10.0) == pytest.approx(100.0)
    with pytest.raises(UserError, match="npf_per_km2"):
        production.expected_impactor_count(-1.0, 1e12, sfd, d_min_m=1e3)


def test_poisson_count_mean_and_variance():
    sfd = production.PowerLawSFD(exponent=2.0, d_min_m=100.0)
    rng = np.random.default_rng(7)
    draws = np.array([production.draw_impactor_count(3e-7, 1e12, sfd, d_min_m=1e3, rng=rng)
                      for _ in range(4000)])
    mean = 30.0
    # sample mean sd = sqrt(30/4000) = 0.087; 4 sd. Dispersion index var/mean ~ 1 +- 4*sqrt(2/4000)
    assert abs(draws.mean() - mean) < 0.35
    assert abs(draws.var(ddof=1) / draws.mean() - 1.0) < 0.09
    # and the whole distribution: chi-square against Poisson(30) in merged bins
    edges = np.array([0, 20, 24, 27, 30, 33, 36, 40, 1000])
    obs = np.histogram(draws, bins=edges)[0]
    exp = 4000 * np.diff(stats.poisson.cdf(edges - 1, mean))
    exp *= obs.sum() / exp.sum()
    assert stats.chisquare(obs, exp).pvalue > P_MIN


# --- velocities and angles -------------------------------------------------------------

def test_velocity_table_rms_is_papers_18_3_km_s():
    dist = production.VelocityDistribution.from_table()
    assert dist.rms_m_s == pytest.approx(18.3e3, abs=0.1e3)


def test_velocity_sampler_ks(rng):
    dist = production.VelocityDistribution.from_table()
    v = dist.sample(N_DRAWS, rng=rng)
    assert stats.kstest(v, dist.cdf).pvalue > P_MIN
    # the sample RMS agrees with the tabulated RMS: sd(v^2)/sqrt(n) relative error ~ 0.5 %
    assert np.sqrt(np.mean(v**2)) == pytest.approx(dist.rms_m_s, rel=0.02)


def test_velocity_shift_to_ebelt_median(rng):
    dist = production.VelocityDistribution.from_table(median_m_s=21e3)
    assert dist.median_m_s == pytest.approx(21e3, rel=1e-12)
    v = dist.sample(N_DRAWS, rng=rng)
    assert stats.kstest(v, dist.cdf).pvalue > P_MIN
    # binomial sd of the fraction below the median: 0.0035
    assert abs(np.mean(v < 21e3) - 0.5) < 0.015
    base = production.VelocityDistribution.from_table()
    np.testing.assert_allclose(dist.quantile_m_s([0.1, 0.9]) - base.quantile_m_s([0.1, 0.9]),
                               21e3 - base.median_m_s)


def test_velocity_cdf_matches_table_column():
    # the table's cumulative fraction F_k is the CDF at the upper edge of bin k (the file's own
    # column disagrees with its weights by up to 5e-5 in the sparse tail, above 50 km/s)
    from ctem import datasets

    table = datasets.impactor_velocities()
    dist = production.VelocityDistribution.from_table(table)
    np.testing.assert_allclose(dist.cdf(table["velocity_m_s"].to_numpy() + 500.0),
                               table["cumulative_fraction"].to_numpy(), atol=5e-5)


def test_angle_sampler_ks_and_mode(rng):
    a = production.sample_impact_angles_deg(N_DRAWS, rng=rng)
    assert a.min() > 0.0 and a.max() <= 90.0
    assert stats.kstest(a, production.impact_angle_cdf).pvalue > P_MIN
    # MRF15 Eq. 18: P(angle < 45) = sin^2 45 = 1/2; binomial sd 0.0035
    assert abs(np.mean(a < 45.0) - 0.5) < 0.015
    assert float(production.impact_angle_cdf(30.0)) == pytest.approx(0.25)


def test_sampler_input_validation(rng):
    with pytest.raises(UserError, match="n:"):
        production.sample_impact_angles_deg(-1, rng=rng)
    with pytest.raises(UserError, match="median_m_s"):
        production.VelocityDistribution.from_table(median_m_s=-5.0)
