"""Validation section: every number MRF15 quotes about crater scaling and populations.

``section()`` computes everything live with :mod:`ctem.scaling` and
:mod:`ctem.production`, shows the paper's value beside ours, and explains the
differences. Nothing here is tuned: where the stated equations miss a quoted number,
the documented alternative that would give it is shown next to them.
"""

from __future__ import annotations

import dataclasses
import math


def _table(header, rows):
    lines = ["| " + " | ".join(header) + " |", "|" + "---|" * len(header)]
    lines += ["| " + " | ".join(str(c) for c in r) + " |" for r in rows]
    return "\n".join(lines)


def _km(x_m, digits=3):
    return f"{float(x_m) / 1e3:.{digits}g}"


def _pct(ours, paper):
    return f"{100.0 * (float(ours) / paper - 1.0):+.1f} %"


def section() -> str:
    from scipy.optimize import brentq

    from ctem import production, scaling

    hard = scaling.TARGETS["lunar-hard-rock"]
    strengthless = dataclasses.replace(hard, name="lunar-hard-rock, Ybar = 0", strength_pa=0.0)
    ctem_lunar = scaling.TARGETS["ctem-lunar"]
    out = ["## Crater scaling and impactor populations", ""]
    out += [
        "Module `ctem.scaling` (MRF15 Eqs. 1-14) and `ctem.production` (Sections 2.4-2.5, 3). "
        "Unless stated, impactor density 2500 kg/m^3, lunar gravity 1.62 m/s^2, the paper's "
        f"complex exponent {scaling.COMPLEX_EXPONENT} and the basin relations as printed "
        f"(Eqs. 12-14). Transition diameter D_tr = {_km(scaling.transition_diameter_m(1.62), 5)} km "
        "(Eq. 9).",
        "",
    ]

    # --- Fig. 1 test craters -------------------------------------------------------------
    out += ["### Fig. 1 test craters (76.7 m and 200 m impactors at 15 km/s)", ""]
    rows = []
    for target in (hard, strengthless, ctem_lunar, scaling.TARGETS["hard-rock"]):
        for angle in (90.0, 45.0):
            dc = scaling.scale_impactors([76.7, 200.0], 15e3, angle, target)["final_diameter_m"]
            rows.append([target.name, f"{angle:g}", _km(dc[0]), _km(dc[1]), f"{dc[1] / dc[0]:.3f}"])
    rows.append(["**paper (Fig. 1 caption)**", "?", "1.0", "2.48", f"{2.48:.3f}"])
    out += [_table(["target", "angle (deg)", "D_c(76.7 m) km", "D_c(200 m) km", "ratio"], rows), ""]

    def d_small(y_pa):
        t = dataclasses.replace(hard, strength_pa=y_pa)
        return float(scaling.scale_impactors(76.7, 15e3, 90.0, t)["final_diameter_m"]) - 1e3

    y_needed = brentq(d_small, 1e6, 1e10, xtol=1.0)
    free = scaling.scale_impactors([76.7, 200.0], 15e3, 90.0, strengthless)["final_diameter_m"]
    t_needed = dataclasses.replace(hard, strength_pa=y_needed)
    d200 = float(scaling.scale_impactors(200.0, 15e3, 90.0, t_needed)["final_diameter_m"])
    ratio_gravity = (200.0 / 76.7) ** (2.0 / 2.55)
    out += [
        "No preset reproduces the caption's 1.0 and 2.48 km: Eq. 6 with the caption's "
        "parameters (rho_t 2700 kg/m^3, g 1.62 m/s^2, K1 0.22, mu 0.55) gives "
        f"{_km(free[0])} and {_km(free[1])} km for a strengthless target at 90 deg. The caption's ratio 2.48 is close to the impactor "
        f"ratio 200/76.7 = {200 / 76.7:.3f}, i.e. to strength-dominated scaling "
        f"(D ~ a), not to gravity scaling (D ~ a^(2/(2+mu)), ratio {ratio_gravity:.3f}). "
        "The caption does not state the strength. For illustration only (not adopted): a "
        f"vertical impact on a target with Ybar = {y_needed / 1e6:.0f} MPa gives 1.0 km for "
        f"the 76.7 m impactor and then {_km(d200)} km for the 200 m one ({_pct(d200, 2480.0)} from "
        "the paper's 2.48 km), so a strength of order 10^2 MPa (an intact-rock value, not "
        "Holsapple's 18 MPa) would explain both numbers together. We keep Holsapple's 18 MPa for "
        "`lunar-hard-rock`.",
        "",
    ]

    # --- Orientale and SPA ----------------------------------------------------------------
    out += ["### Basins: Orientale and South Pole-Aitken (Section 2.2)", ""]
    cases = [("Orientale", 75e3, 15e3, "TP2", 930e3), ("SPA", 170e3, 10e3, "TP1", 2033e3),
             ("SPA", 170e3, 10e3, "TP2", 1355e3)]
    rows, dev, rs_rg = [], {}, []
    for name, d_i, v, tp, paper in cases:
        for target in (hard, ctem_lunar):
            res = {}
            for variant in ("paper", "as-coded"):
                res[variant] = scaling.scale_impactors(d_i, v, 90.0, target, thermal_profile=tp,
                                                       basin_variant=variant)
            dt = res["paper"]["transient_diameter_m"]
            for variant in res:
                dev[(name, tp, target.name, variant)] = float(res[variant]["final_diameter_m"]) / paper - 1
            rs_rg.append(float(res["paper"]["transient_radius_m"] / res["paper"]["gravity_transient_radius_m"]))
            rows.append([name, f"{d_i / 1e3:g} km, {v / 1e3:g} km/s, {tp}", target.name, _km(dt),
                         f"{_km(res['paper']['final_diameter_m'], 4)} ({_pct(res['paper']['final_diameter_m'], paper)})",
                         f"{_km(res['as-coded']['final_diameter_m'], 4)} ({_pct(res['as-coded']['final_diameter_m'], paper)})",
                         f"{paper / 1e3:g}"])
    out += [_table(["basin", "impactor", "target", "D_t km", "D_c, Eqs. 12-14 (km)",
                    "D_c, as coded (km)", "paper (km)"], rows), ""]
    spa = lambda t, v: max(abs(dev[("SPA", tp, t, v)]) for tp in ("TP1", "TP2"))  # noqa: E731
    ori = lambda t, v: dev[("Orientale", "TP2", t, v)]  # noqa: E731
    out += [
        "Vertical impacts (the code's test craters, TESTANG = 90). The printed equations "
        f"(Potter et al. 2012 applied to D_t) reproduce both SPA numbers to {100 * spa(hard.name, 'paper'):.1f} % "
        f"({100 * spa(ctem_lunar.name, 'paper'):.1f} % with the original code's example target, K1 0.20, "
        f"rho 2250), but miss Orientale by {100 * ori(hard.name, 'paper'):+.0f} %. The as-coded relation "
        "(ctem-as-coded 2.2: the same relations in radius form, evaluated at the *simple* radius "
        f"0.5 D_s = 0.625 D_t) gives Orientale to {100 * ori(hard.name, 'as-coded'):+.1f} % "
        f"({100 * ori(ctem_lunar.name, 'as-coded'):+.1f} %) but misses SPA by up to "
        f"{100 * spa(ctem_lunar.name, 'as-coded'):+.0f} %. So the paper's "
        "Orientale number matches the code's form and its SPA numbers match the printed "
        "equations; no single documented choice gives all three. The default is the paper's "
        "equations; `basin_variant=\"as-coded\"` selects the code's. Strength plays no role "
        f"here (R_s/R_g >= {min(rs_rg):.6f} with lunar-hard-rock's 18 MPa).",
        "",
    ]
    below = scaling.scale_impactors(35e3, 18.3e3, 45.0, strengthless)["final_diameter_m"]
    above = {tp: scaling.scale_impactors(35e3 * (1 + 1e-9), 18.3e3, 45.0, strengthless,
                                         thermal_profile=tp)["final_diameter_m"] for tp in ("TP1", "TP2")}
    out += [
        f"The switch to basin scaling at D_i = 35 km is a downward jump: at 18.3 km/s and 45 deg "
        f"the complex law gives {_km(below)} km just below it, the basin laws {_km(above['TP1'])} "
        f"km (TP1) and {_km(above['TP2'])} km (TP2) just above it. Craters between these sizes have "
        "two possible impactors; the inverse returns the smaller (non-basin) one.",
        "",
    ]

    # --- Fig. 17 --------------------------------------------------------------------------
    out += ["### Fig. 17: impactors of D_c = 100 km and 1200 km at 18.3 km/s", ""]
    rows, fig17 = [], {}
    for angle in (90.0, 45.0):
        d100 = float(scaling.impactor_diameter_for_crater_m(100e3, 18.3e3, angle, strengthless))
        fig17[(angle, "100")] = d100
        row = [f"{angle:g}", _km(d100)]
        for variant in ("paper", "as-coded"):
            for tp in ("TP1", "TP2"):
                d1200 = float(scaling.impactor_diameter_for_crater_m(
                    1200e3, 18.3e3, angle, strengthless, thermal_profile=tp, basin_variant=variant))
                fig17[(angle, variant, tp)] = d1200
                row.append(_km(d1200))
        rows.append(row)
    rows.append(["**paper**", "~5.5 (5-6)", "~70", "", "", ""])
    out += [_table(["angle (deg)", "D_i for 100 km (km)", "1200 km, TP1 (km)", "1200 km, TP2 (km)",
                    "1200 km, TP1 as coded (km)", "1200 km, TP2 as coded (km)"], rows), ""]
    mb = production.main_belt_sfd()
    n = lambda d_m: float(mb.number_larger(d_m))  # noqa: E731
    span = lambda v: (min(fig17[(a, v, tp)] for a in (90.0, 45.0) for tp in ("TP1", "TP2")),  # noqa: E731
                      max(fig17[(a, v, tp)] for a in (90.0, 45.0) for tp in ("TP1", "TP2")))
    out += [
        f"The paper's D_i = 5.5 km for D_c = 100 km is close to ours at vertical incidence "
        f"({_km(fig17[(90.0, '100')])} km); at 45 deg, the most likely angle, it takes "
        f"{_km(fig17[(45.0, '100')])} km (the paper's Section 4: most 90.5-128 km craters come from "
        "5-6 km impactors, over all angles and speeds). For the 1200 km megabasins the printed "
        f"equations need {_km(span('paper')[0])}-{_km(span('paper')[1])} km impactors (vertical TP1 "
        f"to 45 deg TP2) and the as-coded form {_km(span('as-coded')[0])}-{_km(span('as-coded')[1])} km; "
        f"the paper's 'D_i ~ 70 km' lies inside the as-coded range (TP1: {_km(fig17[(90.0, 'as-coded', 'TP1')])} "
        f"km vertical, {_km(fig17[(45.0, 'as-coded', 'TP1')])} km at 45 deg) and below the whole range "
        "of the printed equations: like Orientale (and unlike SPA) it points to the code's form. The paper's alternates are not scaling results but SFD "
        "requirements: with the Marchi et al. (2014) main-belt SFD, "
        f"N(>2.2 km)/N(>70 km) = {n(2.2e3) / n(70e3):.0f} and N(>5.5 km)/N(>155 km) = "
        f"{n(5.5e3) / n(155e3):.0f} (N(>5.5)/N(>156) = {n(5.5e3) / n(156e3):.0f}), against the "
        "paper's required 630 (its Section 4; its SFD was a WISE + SKADS model, not this table).",
        "",
    ]
    rows = []
    for label, d_i, dc in (("100 km crater", None, 100e3), ("1200 km basin, TP1", None, 1200e3)):
        tp = "TP1" if dc > 500e3 else None
        d_i = float(scaling.impactor_diameter_for_crater_m(dc, 18.3e3, 90.0, strengthless, thermal_profile=tp))
        res = scaling.scale_impactors(d_i, 18.3e3, 90.0, strengthless, thermal_profile=tp or "TP1")
        for name, di in (("ours", d_i), ("paper alternate", 2.2e3 if dc < 500e3 else 155e3)):
            m = 2500.0 * math.pi / 6.0 * di**3
            pi2 = 1.61 * 1.62 * di / 18.3e3**2
            pid = float(res["transient_diameter_m"]) * (2700.0 / m) ** (1.0 / 3.0)
            rows.append([label, name, _km(di), f"{pi2:.3g}", f"{pid:.3g}"])
    out += [
        "Fig. 17 coordinates (pi_2 = 1.61 g D_i / v^2, pi_D = D_t (rho_t/m_i)^(1/3), vertical, "
        "rho_t 2700 kg/m^3; the alternates keep the same D_t):",
        "",
        _table(["crater", "impactor", "D_i (km)", "pi_2", "pi_D"], rows), "",
    ]

    # --- populations ----------------------------------------------------------------------
    out += ["### Populations", ""]
    lp = production.lunar_production_sfd()
    vel = production.VelocityDistribution.from_table()
    fast = vel.with_median()
    rows = [
        ["main belt N(>5.5 km)/N(>70 km), Marchi et al. (2014)", f"{n(5.5e3) / n(70e3):.0f}", "~100"],
        ["lunar production table N(>5.5 km)/N(>70 km)",
         f"{float(lp.number_larger(5.5e3) / lp.number_larger(70e3)):.0f}", "(not quoted)"],
        ["impact velocity RMS (km/s)", f"{vel.rms_m_s / 1e3:.2f}", "18.3"],
        ["impact velocity median (km/s)", f"{vel.median_m_s / 1e3:.2f}", "(not quoted)"],
        ["E-belt: shift added to reach median 21 km/s (km/s); RMS after",
         f"{fast.shift_m_s / 1e3:.2f}; {fast.rms_m_s / 1e3:.2f}", "median 21"],
        ["P(angle < 45 deg) from Eq. 18", f"{float(production.impact_angle_cdf(45.0)):.2f}", "0.5"],
    ]
    for name in ("terra-alta", "mare-exemplum", "mare-nostrum"):
        pop = production.gault_step_population(name)
        sizes = ", ".join(f"{d * 100:.3g}" for d in pop.diameters_m)
        rows.append([f"{name}: k = {pop.k:g}, classes (cm)", f"{sizes}; p = {pop.equivalent_exponent:.3f}",
                     "5 mm-17 cm (+35 cm Terra Alta); p = log(k+1)/log 2"])
    out += [_table(["quantity", "ours", "paper"], rows), ""]
    out += [
        "The main-belt ratio from the Marchi et al. (2014) table is 20 % above the paper's "
        "'~100', which was read from the paper's own WISE/SKADS model SFD (its Fig. 15), not "
        "from this table; the shipped lunar production table (MintonLunarProduction.dat) has a "
        "much steeper 5.5-70 km range and is not the population of the paper's Section 4 "
        "argument. Velocity: each table speed is taken as the centre of a 1 km/s bin; this "
        "gives the paper's RMS. The Gault classes are spaced geometrically from 5 mm to 17 cm "
        "(ratio 34^(1/5) = 2.02), which reproduces the smallest counted sizes of MRF15 Table 1 "
        "(1.01, 2.05, 4.15, 8.40 cm).",
        "",
    ]

    # --- ejection velocity convention -----------------------------------------------------
    out += ["### Ejection velocity exponent (Eqs. 1-2 vs the code)", ""]
    kw = {}
    for label, target, d_i in (("gravity regime (lunar, Ybar = 0, 1 km impactor)", strengthless, 1e3),
                               ("strength regime (soft rock, 10 m impactor)", scaling.TARGETS["soft-rock"], 10.0)):
        rg = float(scaling.gravity_transient_radius_m(d_i, 15e3, 90.0, target))
        rs = float(scaling.transient_radius_m(d_i, 15e3, 90.0, target))
        yt = float(scaling.transition_strength_pa(d_i, 15e3, 90.0, target))
        kw[label] = dict(gravity_transient_radius_m=rg, transient_radius_m=rs, target=target,
                         transition_strength_pa=yt)
    rows = []
    for label, k in kw.items():
        rs = k["transient_radius_m"]
        for conv in ("paper", "as-coded"):
            v = [float(scaling.ejection_velocity_m_s(f * rs, convention=conv, **k)) for f in (0.1, 0.5, 1.0)]
            slope = math.log(v[1] / v[0]) / math.log(5.0)
            rows.append([label, conv, f"{v[0]:.3g}", f"{v[1]:.3g}", f"{v[2]:.3g}", f"{slope:.2f}"])
    out += [_table(["case", "convention", "v(0.1 R_s) m/s", "v(0.5 R_s) m/s", "v(R_s) m/s",
                    "d log v / d log r"], rows), ""]
    out += [
        "The Fortran uses v^2 ~ (R_g/r)^(6/mu) (`p = 6.0_DP / mu` in "
        "`MintonGroup/CTEM:src/ejecta/ejecta_blanket.f90@10db508`; ctem-as-coded 2.4), while Eq. 2 (Housen et al. "
        "1983; Richardson 2007) has v ~ (r/R_g)^(-1/mu), i.e. v^2 ~ (R_g/r)^(2/mu). Point-source "
        f"scaling requires the latter (slope -1/mu = {-1 / 0.55:.2f} for mu = 0.55, "
        f"{-1 / 0.41:.2f} for mu = 0.41); the code's power gives -3/mu = {-3 / 0.55:.2f}. With 2/mu the "
        "strength term of Eq. 4 nearly cancels v_e at the rim R_s as it is designed to (the table's "
        "v(R_s)); with 6/mu it does not. The default is therefore the paper's exponent; the "
        "as-coded one stays available as `convention=\"as-coded\"`. C_Tg = 0.85 (the code's KT; "
        f"the paper: 0.8-0.9), so C_vpg = {scaling.c_vpg(0.55):.4f} for mu = 0.55.",
        "",
    ]
    return "\n".join(out)


if __name__ == "__main__":  # pragma: no cover
    print(section())
