"""Tests of ctem.scaling: limits, monotonicity, continuity, round trips, validation."""

import dataclasses
import math

import numpy as np
import pytest

from ctem import scaling
from ctem.errors import UserError

STRENGTHLESS = scaling.Target(name="test", gravity_m_s2=1.62, density_kg_m3=2700.0, k1=0.22,
                              mu=0.55, strength_pa=0.0)


def _local_slope(f, x, rel=1e-3):
    """d log f / d log x by central differences."""
    return (math.log(f(x * (1 + rel))) - math.log(f(x / (1 + rel)))) / (2 * math.log1p(rel))


def test_pure_gravity_regime_power_of_impactor_size():
    # Eq. 6 with Ybar = 0: V ~ a^3 (g a)^(-3mu/(2+mu)), so D_t ~ a^(1 - mu/(2+mu)) = a^(2/(2+mu)).
    for mu in (0.41, 0.55):
        target = dataclasses.replace(STRENGTHLESS, mu=mu)
        slope = _local_slope(lambda a: float(scaling.transient_radius_m(a, 15e3, 90.0, target)), 1e3)
        assert slope == pytest.approx(2.0 / (2.0 + mu), abs=1e-6)


def test_pure_strength_regime_is_linear_in_impactor_size():
    # With huge strength (tiny impactor) the gravity term vanishes: D_t ~ a (geometric similarity).
    target = dataclasses.replace(STRENGTHLESS, strength_pa=1e9)
    slope = _local_slope(lambda a: float(scaling.transient_radius_m(a, 15e3, 90.0, target)), 1e-3)
    assert slope == pytest.approx(1.0, abs=1e-5)


def test_strength_regime_velocity_exponent_is_mu():
    # Strength regime: V ~ (rho v^2 / Y)^(3mu/2) m / rho, so R ~ v^mu (Holsapple 1993).
    target = dataclasses.replace(STRENGTHLESS, strength_pa=1e9)
    slope = _local_slope(lambda v: float(scaling.transient_radius_m(1e-3, v, 90.0, target)), 15e3)
    assert slope == pytest.approx(0.55, abs=1e-5)


def test_strength_only_reduces_the_crater_and_gravity_radius_ignores_it():
    d = np.geomspace(1.0, 1e4, 9)
    strong = scaling.TARGETS["hard-rock"]
    rs = scaling.transient_radius_m(d, 18e3, 45.0, strong)
    rg = scaling.gravity_transient_radius_m(d, 18e3, 45.0, strong)
    rg0 = scaling.transient_radius_m(d, 18e3, 45.0, dataclasses.replace(strong, strength_pa=0.0))
    assert np.all(rs < rg)
    np.testing.assert_allclose(rg, rg0, rtol=1e-14)
    # strength matters less and less with size (MRF15: insensitive for craters above 20 km);
    # 18 MPa still shrinks the ~100 km crater of a 10 km impactor by about 1 %
    assert np.all(np.diff(rs / rg) > 0)
    assert rs[-1] / rg[-1] > 0.98


def test_only_the_vertical_velocity_component_counts():
    r_oblique = scaling.transient_radius_m(100.0, 20e3, 30.0, STRENGTHLESS)
    r_vertical = scaling.transient_radius_m(100.0, 10e3, 90.0, STRENGTHLESS)
    np.testing.assert_allclose(r_oblique, r_vertical, rtol=1e-12)


def test_volume_and_diameter_relation_eq7():
    v = scaling.transient_volume_m3(300.0, 17e3, 60.0, scaling.TARGETS["soft-rock"])
    r = scaling.transient_radius_m(300.0, 17e3, 60.0, scaling.TARGETS["soft-rock"])
    np.testing.assert_allclose(v, math.pi * (2 * r) ** 3 / 24.0, rtol=1e-12)


def test_hand_computed_gravity_regime_value():
    # 1 km impactor at 20 km/s vertical, CTEM example target (K1 0.2, mu 0.55, rho 2250, Ybar 0):
    # pi2' = g a / U^2 (rho_t/rho_i)^(-1/3); V = K1 m/rho_t pi2'^(-3mu/(2+mu)).
    a, u, rho_i, rho_t = 500.0, 20e3, 2500.0, 2250.0
    pi2 = 1.62 * a / u**2 * (rho_t / rho_i) ** (-1 / 3)
    v_expected = 0.20 * (rho_i * 4 / 3 * math.pi * a**3 / rho_t) * pi2 ** (-3 * 0.55 / 2.55)
    v = scaling.transient_volume_m3(1000.0, 20e3, 90.0, scaling.TARGETS["ctem-lunar"])
    assert float(v) == pytest.approx(v_expected, rel=1e-12)


def test_transition_diameter_eq9():
    assert float(scaling.transition_diameter_m(1.62)) == pytest.approx(16533.8 * 1.62**-1.0303)
    assert float(scaling.transition_diameter_m(1.0)) == pytest.approx(16533.8)
    # D_tr ~ 1/g approximately (MRF15 text): doubling g roughly halves it
    assert float(scaling.transition_diameter_m(3.24) / scaling.transition_diameter_m(1.62)) == \
        pytest.approx(2.0**-1.0303)


def test_final_diameter_continuous_at_transition_and_monotonic():
    dtr = float(scaling.transition_diameter_m(1.62))
    below, above = scaling.final_diameter_m(np.array([dtr * (1 - 1e-12), dtr * (1 + 1e-12)]), 1.62)
    assert below == pytest.approx(dtr, rel=1e-10)
    assert above == pytest.approx(dtr, rel=1e-10)
    ds = np.geomspace(1.0, 1e6, 2001)
    dc = scaling.final_diameter_m(ds, 1.62)
    assert np.all(np.diff(dc) > 0)
    np.testing.assert_array_equal(dc[ds <= dtr], ds[ds <= dtr])
    big = ds > dtr
    np.testing.assert_allclose(dc[big], ds[big] * (ds[big] / dtr) ** 0.179, rtol=1e-14)


def test_pike_depth_units():
    # Pike (1977): 1.044 km at D = 1 km, in metres 1044 m; 1.044 * 100^0.301 km at 100 km
    assert float(scaling.pike_floor_depth_m(1e3)) == pytest.approx(1044.0)
    assert float(scaling.pike_floor_depth_m(100e3)) == pytest.approx(1044.0 * 100**0.301)


def test_potter_basin_relations_in_km():
    # D_t = 100 km: TP1 D_ca = 0.0469 100^1.613 km; D_c = 1.2 D_ca (MRF15 Eqs. 12-14)
    dca1 = scaling.crustal_annulus_diameter_m(100e3, "TP1")
    assert float(dca1) == pytest.approx(1e3 * 0.0469 * 100**1.613)
    assert float(scaling.basin_final_diameter_m(100e3, "TP1")) == pytest.approx(1.2 * float(dca1))
    dca2 = scaling.crustal_annulus_diameter_m(100e3, "TP2")
    assert float(scaling.basin_final_diameter_m(100e3, "TP2")) == pytest.approx(1.56 * float(dca2))


def test_as_coded_basin_variant_equals_fortran_formula():
    # ctem-as-coded 2.2: X = 0.5 D_s in km; TP1 D = 2*1.2*71.8*X^1.613 m, TP2 D = 2*1.56*135.4*X^1.389 m
    dt_m = np.array([200e3, 500e3, 800e3])
    x_km = 0.5 * 1.25 * dt_m / 1e3
    np.testing.assert_allclose(scaling.basin_final_diameter_m(dt_m, "TP1", variant="as-coded"),
                               2 * 1.2 * 71.8 * x_km**1.613, rtol=1e-12)
    np.testing.assert_allclose(scaling.basin_final_diameter_m(dt_m, "TP2", variant="as-coded"),
                               2 * 1.56 * 135.4 * x_km**1.389, rtol=1e-12)
    # it is the paper's relation at D_s = 1.25 D_t (to the paper's rounding of the coefficients)
    np.testing.assert_allclose(scaling.basin_final_diameter_m(dt_m, "TP1", variant="as-coded"),
                               scaling.basin_final_diameter_m(1.25 * dt_m, "TP1"), rtol=2e-3)


def test_scale_impactors_regimes_and_keys():
    d = np.array([10.0, 2e3, 30e3, 40e3, 100e3])
    out = scaling.scale_impactors(d, 18e3, 45.0, STRENGTHLESS, thermal_profile="TP2")
    for key in ("transient_diameter_m", "simple_diameter_m", "final_diameter_m", "regime",
                "transition_diameter_m", "gravity_transient_radius_m", "transient_radius_m"):
        assert out[key].shape == d.shape
    names = [scaling.REGIME_NAMES[c] for c in out["regime"]]
    assert names == ["simple", "complex", "complex", "basin", "basin"]
    np.testing.assert_allclose(out["simple_diameter_m"], 1.25 * out["transient_diameter_m"])
    np.testing.assert_array_equal(out["thermal_profile"], [0, 0, 0, 2, 2])


def test_random_thermal_profile_half_and_half_and_reproducible():
    d = np.full(4000, 100e3)
    a = scaling.scale_impactors(d, 15e3, 90.0, STRENGTHLESS, rng=np.random.default_rng(5))
    b = scaling.scale_impactors(d, 15e3, 90.0, STRENGTHLESS, rng=np.random.default_rng(5))
    np.testing.assert_array_equal(a["final_diameter_m"], b["final_diameter_m"])
    frac_tp1 = np.mean(a["thermal_profile"] == 1)
    # binomial(4000, 1/2): sd = 0.0079; 4 sd tolerance
    assert abs(frac_tp1 - 0.5) < 0.032
    with pytest.raises(UserError, match="thermal_profile"):
        scaling.scale_impactors(d, 15e3, 90.0, STRENGTHLESS)


def test_forward_monotonic_within_each_branch():
    d = np.geomspace(1e-2, 35e3, 400)
    for target in scaling.TARGETS.values():
        dc = scaling.scale_impactors(d, 18.3e3, 45.0, target)["final_diameter_m"]
        assert np.all(np.diff(dc) > 0), target.name
    db = np.geomspace(35.01e3, 500e3, 100)
    for tp in ("TP1", "TP2"):
        dc = scaling.scale_impactors(db, 18.3e3, 45.0, STRENGTHLESS, thermal_profile=tp)["final_diameter_m"]
        assert np.all(np.diff(dc) > 0)


@pytest.mark.parametrize("target_name", ["lunar-hard-rock", "dry-soil", "sand", "water", "ice"])
def test_inverse_round_trip(target_name):
    target = scaling.TARGETS[target_name]
    d_imp = np.array([0.05, 3.0, 250.0, 5e3, 30e3])
    v = np.array([6e3, 12e3, 18.3e3, 25e3, 40e3])
    ang = np.array([15.0, 30.0, 45.0, 70.0, 90.0])
    dc = scaling.scale_impactors(d_imp, v, ang, target)["final_diameter_m"]
    back = scaling.impactor_diameter_for_crater_m(dc, v, ang, target)
    np.testing.assert_allclose(back, d_imp, rtol=1e-9)


def test_inverse_stops_halving_only_when_no_bracket_changes():
    """The inverse stops once a halving changes no bracket: the same bits as all 100 halvings
    (a plain bisection on log D_i, written out here), for craters from 1 m to 30 km."""
    from ctem import portable

    target = scaling.TARGETS["lunar-hard-rock"]
    rng = np.random.default_rng(11)
    dc = 10 ** rng.uniform(0.0, 4.5, 400)
    v, ang = rng.uniform(5e3, 40e3, 400), rng.uniform(10.0, 90.0, 400)
    lo, hi = np.full(400, portable.log(1e-9)), np.full(400, portable.log(scaling.BASIN_IMPACTOR_DIAMETER_M))
    for _ in range(100):
        mid = 0.5 * (lo + hi)
        above = scaling.scale_impactors(portable.exp(mid), v, ang, target,
                                        basin_impactor_diameter_m=1e9)["final_diameter_m"] > dc
        hi, lo = np.where(above, mid, hi), np.where(above, lo, mid)
    full = portable.exp(0.5 * (lo + hi))
    fast = scaling.impactor_diameter_for_crater_m(dc, v, ang, target)
    assert np.array_equal(fast.view(np.int64), full.view(np.int64))


def test_inverse_round_trip_basins():
    d_imp = np.array([100e3, 170e3])
    for tp in ("TP1", "TP2"):
        dc = scaling.scale_impactors(d_imp, 15e3, 60.0, STRENGTHLESS, thermal_profile=tp)["final_diameter_m"]
        back = scaling.impactor_diameter_for_crater_m(dc, 15e3, 60.0, STRENGTHLESS, thermal_profile=tp)
        np.testing.assert_allclose(back, d_imp, rtol=1e-9)
    with pytest.raises(UserError, match="thermal_profile"):
        scaling.impactor_diameter_for_crater_m(2000e3, 15e3, 60.0, STRENGTHLESS)


def test_basin_switch_is_a_downward_jump_and_inverse_prefers_non_basin():
    # At D_i = 35 km the complex law gives more than the basin laws (481 km vs 323/277 km at
    # 18.3 km/s, 45 deg), so craters in between have two impactors; the inverse returns the smaller.
    just = np.array([35e3, 35e3 * (1 + 1e-9)])
    for tp in ("TP1", "TP2"):
        below, above = scaling.scale_impactors(just, 18.3e3, 45.0, STRENGTHLESS,
                                               thermal_profile=tp)["final_diameter_m"]
        assert above < below
        middle = 0.5 * (above + below)
        d = scaling.impactor_diameter_for_crater_m(middle, 18.3e3, 45.0, STRENGTHLESS, thermal_profile=tp)
        assert float(d) < 35e3
        again = scaling.scale_impactors(d, 18.3e3, 45.0, STRENGTHLESS)["final_diameter_m"]
        np.testing.assert_allclose(again, middle, rtol=1e-9)


@pytest.mark.parametrize("kwargs, field", [
    (dict(gravity_m_s2=0.0), "gravity_m_s2"),
    (dict(density_kg_m3=-1.0), "density_kg_m3"),
    (dict(k1=0.0), "k1"),
    (dict(mu=1.0), "mu"),
    (dict(strength_pa=-5.0), "strength_pa"),
    (dict(mu=float("nan")), "mu"),
])
def test_target_validation(kwargs, field):
    with pytest.raises(UserError, match=field):
        dataclasses.replace(STRENGTHLESS, **kwargs)


@pytest.mark.parametrize("args, field", [
    ((-1.0, 1e4, 45.0), "impactor_diameter_m"),
    ((1.0, 0.0, 45.0), "velocity_m_s"),
    ((1.0, 1e4, 0.0), "angle_deg"),
    ((1.0, 1e4, 91.0), "angle_deg"),
    ((np.array([1.0, np.nan]), 1e4, 45.0), "impactor_diameter_m"),
])
def test_impact_validation(args, field):
    with pytest.raises(UserError, match=field) as info:
        scaling.scale_impactors(*args, STRENGTHLESS)
    assert "\n" not in str(info.value)


def test_get_target_lists_names():
    assert scaling.get_target("dry-soil").mu == 0.41
    with pytest.raises(UserError, match="lunar-hard-rock"):
        scaling.get_target("granite")


def test_presets_match_materials_table():
    # ../shared/data/materials.md (Holsapple 1993 via Richardson 2009 Table 1)
    expected = {"water": (2.30, 0.55, 0.0, 1000), "sand": (0.24, 0.41, 0.0, 1750),
                "dry-soil": (0.24, 0.41, 0.18e6, 1500), "wet-soil": (0.20, 0.55, 1.14e6, 2000),
                "soft-rock": (0.20, 0.55, 7.6e6, 2250), "hard-rock": (0.20, 0.55, 18e6, 2500),
                "ice": (15.625, 0.48, 0.0, 900), "lunar-hard-rock": (0.22, 0.55, 18e6, 2700)}
    for name, (k1, mu, y, rho) in expected.items():
        t = scaling.TARGETS[name]
        assert (t.k1, t.mu, t.strength_pa, t.density_kg_m3, t.gravity_m_s2) == (k1, mu, y, rho, 1.62)
        assert t.source


# --- ejection velocities ---------------------------------------------------------------

def test_c_vpg_eq3():
    assert scaling.c_vpg(0.55) == pytest.approx(math.sqrt(2) / 0.85 * 0.55 / 1.55)
    # ctem-as-coded 2.4: c_e1^2 = 2/CT^2 mu^2/(1+mu)^2 with CT = KT (pi/3)^(1/6) -> 0.343
    ct = 0.85 * (math.pi / 3) ** (1 / 6)
    assert scaling.c_vpg(0.55, c_tg=ct) ** 2 == pytest.approx(0.343, abs=5e-4)


def _ejecta_setup(target, d_imp=1e3, v=15e3, ang=90.0):
    rg = float(scaling.gravity_transient_radius_m(d_imp, v, ang, target))
    rs = float(scaling.transient_radius_m(d_imp, v, ang, target))
    yt = float(scaling.transition_strength_pa(d_imp, v, ang, target))
    return dict(gravity_transient_radius_m=rg, transient_radius_m=rs, target=target,
                transition_strength_pa=yt)


def test_ejection_velocity_vanishes_at_rim_in_gravity_regime():
    kw = _ejecta_setup(STRENGTHLESS)
    rg = kw["gravity_transient_radius_m"]
    for convention in ("paper", "as-coded"):
        assert float(scaling.ejection_velocity_m_s(rg, convention=convention, **kw)) == \
            pytest.approx(0.0, abs=1e-6)
        assert float(scaling.ejection_velocity_m_s(1.5 * rg, convention=convention, **kw)) == 0.0


def test_ejection_velocity_power_law_near_centre_is_minus_one_over_mu():
    # Housen et al. (1983): v ~ r^(-1/mu) far inside the crater (gravity term negligible).
    kw = _ejecta_setup(STRENGTHLESS)
    rg = kw["gravity_transient_radius_m"]
    slope = _local_slope(lambda r: float(scaling.ejection_velocity_m_s(r, **kw)), 1e-3 * rg)
    assert slope == pytest.approx(-1.0 / 0.55, abs=1e-4)
    coded = _local_slope(lambda r: float(scaling.ejection_velocity_m_s(r, convention="as-coded", **kw)),
                         1e-3 * rg)
    assert coded == pytest.approx(-3.0 / 0.55, abs=1e-4)


def test_ejection_velocity_at_rim_small_with_strength():
    # Eq. 4 is built so the strength term nearly cancels v_e at R_s (exact when (2+mu)/2 -> 1).
    target = scaling.TARGETS["soft-rock"]
    kw = _ejecta_setup(target, d_imp=10.0)
    rs, rg = kw["transient_radius_m"], kw["gravity_transient_radius_m"]
    assert rs < 0.8 * rg  # strength matters here
    g = target.gravity_m_s2
    ve = scaling.c_vpg(target.mu) * math.sqrt(g * rg) * (rs / rg) ** (-1 / target.mu)
    v_rim = float(scaling.ejection_velocity_m_s(rs, **kw))
    assert v_rim < 0.25 * ve
    v_inside = float(scaling.ejection_velocity_m_s(0.5 * rs, **kw))
    assert v_inside > v_rim


def test_transition_strength_equalises_the_two_terms_of_eq6():
    # With Ybar = Y_t the strength and gravity terms of Eq. 6 are equal: V = K1 m/rho (2 pi2')^(-3mu/(2+mu))
    t0 = STRENGTHLESS
    yt = float(scaling.transition_strength_pa(500.0, 12e3, 90.0, t0))
    v_g = float(scaling.transient_volume_m3(500.0, 12e3, 90.0, t0))
    v_both = float(scaling.transient_volume_m3(500.0, 12e3, 90.0, dataclasses.replace(t0, strength_pa=yt)))
    assert v_both / v_g == pytest.approx(2.0 ** (-3 * 0.55 / 2.55), rel=1e-12)


# --- the paper's own numbers (MRF15 Section 2.2, Section 4) ------------------------------
# The paper prints its inputs to two significant figures (D_i = 75 km and 170 km, v = 15 and
# 10 km/s), so a faithful implementation can only be held to the half unit of the last printed
# digit, carried through the scaling exponents: D_t ~ D_i^(2/(2+mu)) (v sin theta)^(2mu/(2+mu))
# (Eq. 6, gravity regime; strength changes these basins by < 0.2 %), and D_c ~ D_t^b with
# b = 1.613 (TP1) or 1.389 (TP2) (Eqs. 12-14; the as-coded form has the same exponents).
# docs/validation.md records which documented choice reproduces which number: the printed
# Eqs. 12-14 give SPA, the as-coded radius form (ctem-as-coded 2.2) gives Orientale.

BASIN_EXPONENT = {"TP1": 1.613, "TP2": 1.389}


def _rounding_tolerance(d_i_m, d_i_half_unit_m, v_m_s, v_half_unit_m_s, thermal_profile, mu=0.55):
    """Worst-case relative change of D_c when D_i and v move by half their last printed digit."""
    d_t = 2.0 / (2.0 + mu) * d_i_half_unit_m / d_i_m + 2.0 * mu / (2.0 + mu) * v_half_unit_m_s / v_m_s
    return BASIN_EXPONENT[thermal_profile] * d_t


# (basin, D_i, its half unit, v, its half unit, thermal profile, paper's D_c, variant that gives it)
PAPER_BASINS = [
    ("Orientale", 75e3, 0.5e3, 15e3, 0.5e3, "TP2", 930e3, "as-coded"),  # MRF15 l. 333
    ("SPA", 170e3, 5e3, 10e3, 0.5e3, "TP1", 2033e3, "paper"),  # MRF15 l. 342
    ("SPA", 170e3, 5e3, 10e3, 0.5e3, "TP2", 1355e3, "paper"),  # MRF15 l. 342
]


@pytest.mark.parametrize("name, d_i, dd_i, v, dv, tp, paper_m, variant", PAPER_BASINS)
def test_basin_diameters_reproduce_the_paper_within_its_printed_digits(name, d_i, dd_i, v, dv, tp,
                                                                         paper_m, variant):
    target = scaling.TARGETS["lunar-hard-rock"]  # K1 0.22, mu 0.55 (MRF15 l. 333), rho 2700
    tol = _rounding_tolerance(d_i, dd_i, v, dv, tp)
    assert 0.02 < tol < 0.08  # 2.7 % for Orientale, 7.2 % / 6.2 % for SPA
    dc = {var: float(scaling.scale_impactors(d_i, v, 90.0, target, thermal_profile=tp,
                                             basin_variant=var)["final_diameter_m"])
          for var in ("paper", "as-coded")}
    assert dc[variant] == pytest.approx(paper_m, rel=tol), (name, tp, variant)
    # the documented inconsistency: the other choice misses the number by far more (-25 % for
    # Orientale with Eqs. 12-14, +34-40 % for SPA as coded), so no single choice gives all three
    other = "paper" if variant == "as-coded" else "as-coded"
    assert abs(dc[other] / paper_m - 1.0) > 3.0 * tol, (name, tp, other)


def test_impactor_of_a_100_km_crater_is_the_papers_5_to_6_km():
    # MRF15 Section 4 (Fig. 17): 90.5-128 km craters come mostly from 5-6 km impactors at the
    # RMS speed 18.3 km/s; the paper's D_i ~ 5 km (l. 806). Vertical incidence, as its test craters.
    for target in (STRENGTHLESS, scaling.TARGETS["lunar-hard-rock"]):
        d_i = float(scaling.impactor_diameter_for_crater_m(100e3, 18.3e3, 90.0, target))
        assert 5e3 <= d_i <= 6e3, target.name


def test_megabasin_impactor_70_km_lies_in_the_as_coded_range_not_the_printed_one():
    # MRF15 l. 806: D_c > 1200 km megabasins need D_i >~ 70 km (at 18.3 km/s). docs/validation.md:
    # the as-coded form spans it over vertical..45 deg (TP1); the printed Eqs. 12-14 need more.
    def d_i(angle, variant, tp):
        return float(scaling.impactor_diameter_for_crater_m(1200e3, 18.3e3, angle, STRENGTHLESS,
                                                            thermal_profile=tp, basin_variant=variant))

    assert d_i(90.0, "as-coded", "TP1") < 70e3 < d_i(45.0, "as-coded", "TP1")
    assert min(d_i(a, "paper", tp) for a in (90.0, 45.0) for tp in ("TP1", "TP2")) > 70e3


def test_validation_section_reports_the_librarys_basin_numbers():
    # docs/validation.md is generated by this script; its basin table must show what the library
    # computes (4 significant digits, as the table prints them).
    from scripts._load import load_script

    text = load_script("validation/scaling").section()
    target = scaling.TARGETS["lunar-hard-rock"]
    for _, d_i, _, v, _, tp, _, _ in PAPER_BASINS:
        for variant in ("paper", "as-coded"):
            dc = float(scaling.scale_impactors(d_i, v, 90.0, target, thermal_profile=tp,
                                               basin_variant=variant)["final_diameter_m"])
            assert f"| {dc / 1e3:.4g} (" in text
