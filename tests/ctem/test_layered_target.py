"""The layered target (regolith over bedrock), the one-pixel impactor cutoff and untracked
craters (issue 15; ctem.run.layers, ctem._kernels.loop.form_batch_layered).

Reference values: the transient crater of MRF15 Eq. 6 (Holsapple 1993) written out here
by hand, and the rules of the original code (MintonGroup/CTEM@8630aab crater_generate.f90:
scaled in the regolith unless 0.1 R_t reaches below the ejecta cover at the centre pixel;
init_domain.f90: the smallest impactor making a 1 px crater at the top speed, vertical,
in the weaker layer).
"""

import math

import numpy as np
import pytest

from ctem import scaling
from ctem._kernels import loop
from ctem.config import parse_config
from ctem.errors import UserError
from ctem.run import EjectaModel, Sampler, form_records, resolve_target, simulate
from ctem.run.layers import burial_depth_m, centre_cover_m, one_pixel_impactor_diameter_m, regolith_target
from ctem.run.outputs import run_summary
from ctem.sandbox import sinus_medii_config
from ctem.tags import TagLayers
from tests.reference import loop as reference

#: the Sinus Medii input's layers (trunk/idl/ctem.in@8630aab): (density, K1, mu, Ybar)
REGOLITH = (1500.0, 0.24, 0.41, 0.0)
BEDROCK = (2250.0, 0.24, 0.41, 0.18e6)


def final_diameter_by_hand_m(impactor_m, speed_m_s, angle_deg, layer, g=1.62, rho_i=2500.0):
    """MRF15 Eqs. 6-8: V = K1 (m/rho_t) [pi2 (rho_t/rho_i)^(-1/3) + (Y/(rho_t U^2))^((2+mu)/2)]^(-3mu/(2+mu)),
    R_t = (3V/pi)^(1/3), D = 1.25 * 2 R_t (simple craters); U the vertical speed. Returns (D, R_t)."""
    rho_t, k1, mu, ybar = layer
    a = impactor_m / 2
    u = speed_m_s * math.sin(math.radians(angle_deg))
    mass = rho_i * 4 / 3 * math.pi * a**3
    bracket = g * a / u**2 * (rho_t / rho_i) ** (-1 / 3) + (ybar / (rho_t * u**2)) ** ((2 + mu) / 2)
    volume = k1 * mass / rho_t * bracket ** (-3 * mu / (2 + mu))
    rt = (3 * volume / math.pi) ** (1 / 3)
    return 2.5 * rt, rt


def layered_config(craters=(), n=64, cover_m=None, impactors=None, **target):
    tgt = {"preset": "sinus-medii-bedrock", "regolith_preset": "sinus-medii-regolith", **target}
    if cover_m is not None:
        tgt["regolith_thickness_m"] = cover_m
    data = {"surface": {"grid_size": n, "pixel_size_m": 3.6}, "target": tgt, "run": {"progress": False},
            "craters": [dict(c) for c in craters]}
    if impactors is not None:
        data["impactors"] = impactors
    return parse_config(data)


IMPACT = {"x_m": 115.3, "y_m": 116.1, "impactor_diameter_m": 0.5, "impact_velocity_m_s": 18300.0,
          "impact_angle_deg": 45.0}


def test_presets_are_the_stored_inputs_layers():
    for name, (rho, k1, mu, ybar) in (("sinus-medii-regolith", REGOLITH), ("sinus-medii-bedrock", BEDROCK)):
        t = scaling.get_target(name)
        assert (t.density_kg_m3, t.k1, t.mu, t.strength_pa, t.gravity_m_s2) == (rho, k1, mu, ybar, 1.62)
        assert "ctem.in@8630aab" in t.source
    reg = regolith_target(layered_config().target, 1.62)
    assert reg.name == "sinus-medii-regolith" and reg.strength_pa == 0.0
    assert regolith_target(layered_config(regolith_strength_pa=5.0).target, 1.62).strength_pa == 5.0
    assert regolith_target(parse_config({}).target, 1.62) is None


def test_same_impactor_is_regolith_sized_on_thick_cover_and_bedrock_sized_on_bare_bedrock():
    d_reg, _ = final_diameter_by_hand_m(0.5, 18300.0, 45.0, REGOLITH)
    d_bed, _ = final_diameter_by_hand_m(0.5, 18300.0, 45.0, BEDROCK)
    assert d_reg == pytest.approx(20.76, abs=0.01) and d_bed == pytest.approx(12.41, abs=0.01)
    thick = simulate(layered_config([IMPACT], cover_m=10.0))
    bare = simulate(layered_config([IMPACT]))
    assert thick.truth["diameter_m"].iloc[0] == pytest.approx(d_reg, rel=1e-9)
    assert bare.truth["diameter_m"].iloc[0] == pytest.approx(d_bed, rel=1e-9)
    assert (thick.state.num_regolith, thick.state.num_bedrock) == (1, 0)
    assert (bare.state.num_regolith, bare.state.num_bedrock) == (0, 1)
    # the transient diameter in truth.csv is the layer's too; the tagged size is the formed one
    assert thick.truth["transient_diameter_m"].iloc[0] == pytest.approx(d_reg / 1.25, rel=1e-9)
    assert bare.truth["transient_diameter_m"].iloc[0] == pytest.approx(d_bed / 1.25, rel=1e-9)
    assert bare.state.layers.crater_diameter_m[1] == pytest.approx(d_bed, rel=1e-9)
    # the bedrock crater is the one-layer run's crater in the bedrock, bit for bit
    one = simulate(parse_config({"surface": {"grid_size": 64, "pixel_size_m": 3.6}, "run": {"progress": False},
                                 "target": {"preset": "sinus-medii-bedrock"}, "craters": [IMPACT]}))
    np.testing.assert_array_equal(one.state.surface.elevation_m, bare.state.surface.elevation_m)


def test_the_layer_switches_where_the_cover_equals_a_tenth_of_the_regolith_transient_radius():
    _, rt_reg = final_diameter_by_hand_m(0.5, 18300.0, 45.0, REGOLITH)
    depth = 0.1 * rt_reg
    assert depth == pytest.approx(0.830, abs=1e-3)
    assert burial_depth_m(2 * rt_reg) == pytest.approx(depth, rel=1e-12)
    got = [simulate(layered_config([IMPACT], cover_m=f * depth)).state.num_bedrock for f in (0.99, 1.01)]
    assert got == [1, 0]


def test_excavation_removes_the_cover_so_the_same_impact_again_meets_bedrock():
    d_reg, rt_reg = final_diameter_by_hand_m(0.5, 18300.0, 45.0, REGOLITH)
    d_bed, _ = final_diameter_by_hand_m(0.5, 18300.0, 45.0, BEDROCK)
    first = simulate(layered_config([IMPACT], cover_m=1.0))
    cover = centre_cover_m(first.state.surface.ejecta_thickness_m, IMPACT["x_m"], IMPACT["y_m"], 3.6)
    assert cover < 0.1 * rt_reg  # the bowl (about 4 m deep) took the 1 m cover away
    twice = simulate(layered_config([IMPACT, IMPACT], cover_m=1.0))
    assert twice.truth["diameter_m"].to_numpy() == pytest.approx([d_reg, d_bed], rel=1e-9)
    # and ejecta add cover: around the first crater, outside its rim, the cover grew
    ej = first.state.surface.ejecta_thickness_m
    row, col = round(IMPACT["y_m"] / 3.6), round(IMPACT["x_m"] / 3.6)
    assert ej[row, col + 4] > 1.0  # 14.4 m from the centre, beyond the 10.4 m rim


def test_one_pixel_cutoff_is_the_weaker_layers_at_the_top_speed():
    cfg = sinus_medii_config(grid=64)
    sampler = Sampler(cfg, resolve_target(cfg))
    top = 69500.0  # top of the last bin of the shipped lunar main-belt speeds (69 +- 0.5 km/s)
    assert sampler.min_diameter_m == pytest.approx(0.0304, abs=1e-4)
    d, _ = final_diameter_by_hand_m(sampler.min_diameter_m, top, 90.0, REGOLITH)
    assert d == pytest.approx(3.6, rel=1e-9)  # one pixel in the regolith
    assert final_diameter_by_hand_m(sampler.min_diameter_m, top, 90.0, BEDROCK)[0] < 0.5 * 3.6  # 1.52 m
    assert one_pixel_impactor_diameter_m(3.6, top, [scaling.get_target("sinus-medii-bedrock")],
                                         impactor_density_kg_m3=2500.0) == pytest.approx(0.0720, abs=1e-4)
    one = sinus_medii_config(grid=64, layered=False)  # the paper's one dry-soil layer
    assert Sampler(one, resolve_target(one)).min_diameter_m == pytest.approx(0.0682, abs=1e-4)
    chunk = sampler.chunk(0, 20000)
    assert chunk["impactor_diameter_m"].min() >= sampler.min_diameter_m
    assert chunk["impactor_diameter_m"].min() < 1.001 * sampler.min_diameter_m
    # a fixed speed: the cutoff at that speed
    fixed = layered_config(impactors={"population": "power-law", "max_diameter_m": 1.0, "num_impacts": 1,
                                      "min_diameter_rule": "one-pixel-crater", "velocity": "fixed",
                                      "velocity_m_s": 20000.0})
    d_min = Sampler(fixed, resolve_target(fixed)).min_diameter_m
    assert final_diameter_by_hand_m(d_min, 20000.0, 90.0, REGOLITH)[0] == pytest.approx(3.6, rel=1e-9)


def random_run(n=48, num=4000, track=None, layered=True, seed=3, **extra):
    imp = {"population": "power-law", "slope": 3.25, "min_diameter_rule": "one-pixel-crater",
           "max_diameter_m": 0.8, "num_impacts": num, **extra}
    if track is not None:
        imp["track_min_diameter_m"] = track
    data = {"surface": {"grid_size": n, "pixel_size_m": 3.6}, "impactors": imp,
            "target": {"preset": "sinus-medii-bedrock"}, "tally": {"cadence": 500, "adaptive": False},
            "run": {"seed": seed, "progress": False, "batch_size": 1500}}
    if layered:
        data["target"].update(regolith_preset="sinus-medii-regolith", regolith_thickness_m=0.2)
    return parse_config(data)


@pytest.mark.parametrize("layered", [False, True])
def test_untracked_craters_are_formed_but_get_no_row_and_leave_the_same_surface(layered):
    full = simulate(random_run(layered=layered))
    part = simulate(random_run(track=7.2, layered=layered))
    # tags never change the elevation: the surface is that of the run tracking every crater
    np.testing.assert_array_equal(full.state.surface.elevation_m, part.state.surface.elevation_m)
    np.testing.assert_array_equal(full.state.surface.ejecta_thickness_m, part.state.surface.ejecta_thickness_m)
    assert part.state.num_untracked > 10 * part.state.num_craters > 0
    assert part.state.num_craters + part.state.num_untracked == full.state.num_craters
    assert part.state.num_skipped == full.state.num_skipped
    assert part.state.num_craters + part.state.num_untracked + part.state.num_skipped == part.num_impacts
    d_full, d_part = full.truth["diameter_m"].to_numpy(), part.truth["diameter_m"].to_numpy()
    if layered:  # tracked: 7.2 m or more in the weaker layer, so the formed bedrock size may be less
        assert d_part.min() < 7.2 and part.state.num_regolith + part.state.num_bedrock == full.state.num_craters
        assert full.state.num_regolith > 0 and full.state.num_bedrock > 0
        assert np.isin(d_part, d_full).all()
    else:
        np.testing.assert_array_equal(d_part, d_full[d_full >= 7.2])
    info = run_summary(random_run(track=7.2, layered=layered), part)
    assert info["num_untracked"] == part.state.num_untracked
    assert ("num_formed_bedrock" in info) is layered
    assert "num_untracked" not in run_summary(random_run(layered=layered), full)


def test_each_layers_records_are_made_only_where_the_impact_can_form_in_it(monkeypatch):
    """The loop reads a layer's records only where the impact leaves a mark in that layer: making
    them for every impact (as before) gives the same surface and truth, bit for bit."""
    from ctem.run import loop as run_loop

    cfg = random_run(num=6000, track=7.2)
    made = []
    lean = run_loop._Run._records_where

    def counting(self, chunk, sel, flags, layer, target):
        made.append((layer, int(((flags >> layer) & 1).sum()), int(sel.sum())))
        return lean(self, chunk, sel, flags, layer, target)

    monkeypatch.setattr(run_loop._Run, "_records_where", counting)
    sparse = simulate(cfg)
    monkeypatch.setattr(run_loop._Run, "_records_where",
                        lambda self, chunk, sel, flags, layer, target: self._records(chunk, sel, target))
    every = simulate(cfg)
    np.testing.assert_array_equal(sparse.state.surface.elevation_m, every.state.surface.elevation_m)
    np.testing.assert_array_equal(sparse.state.surface.ejecta_thickness_m, every.state.surface.ejecta_thickness_m)
    assert sparse.truth.equals(every.truth) and len(sparse.truth) > 0
    bedrock = [(need, m) for layer, need, m in made if layer == loop.LAYER_BEDROCK]
    # most impacts of this population leave no mark in the bedrock: its records are the fewer
    assert sum(need for need, _ in bedrock) < 0.5 * sum(m for _, m in bedrock)


def test_chunks_drawn_ahead_in_a_thread_give_the_same_run(monkeypatch, tmp_path):
    """With several cores the next chunk is drawn in a background thread while the loop forms
    the current one (ctem.run.loop, "Drawing ahead"): the same surface and truth as drawing
    every chunk in turn, also when the run stops part-way and resumes. On Linux the drawing
    threads run at the lowest priority (nice 19), the main thread's unchanged."""
    import os
    import sys
    import threading

    from ctem.run import loop as run_loop
    from ctem.run import parallel

    cfg = random_run(num=6000, track=7.2)  # 4 chunks of 1500
    drawn_by = []
    draw = run_loop._Run._draw

    nice = {}  # in the main thread and in the drawing threads

    def spying(self, chunk_id, c0, c1, **kwargs):
        main = threading.current_thread() is threading.main_thread()
        drawn_by.append((chunk_id, main))
        if sys.platform.startswith("linux"):
            nice.setdefault(main, set()).add(os.getpriority(os.PRIO_PROCESS, threading.get_native_id()))
        return draw(self, chunk_id, c0, c1, **kwargs)

    monkeypatch.setattr(run_loop._Run, "_draw", spying)
    monkeypatch.setattr(parallel, "num_threads", lambda: 1)
    in_turn = simulate(cfg)
    assert all(main for _, main in drawn_by)
    drawn_by.clear()
    monkeypatch.setattr(parallel, "num_threads", lambda: 2)
    ahead = simulate(cfg)
    np.testing.assert_array_equal(in_turn.state.surface.elevation_m, ahead.state.surface.elevation_m)
    assert in_turn.truth.equals(ahead.truth)
    # the first chunk in the main thread (once, also to size the crater arrays), the others ahead
    assert sorted(j for j, main in drawn_by if not main) == [1, 2, 3]
    if sys.platform.startswith("linux"):
        assert nice[False] == {run_loop.DRAW_NICE} and nice[True] == {os.getpriority(os.PRIO_PROCESS, 0)}
    simulate(cfg, out_dir=tmp_path, stop_after=2500)  # stops inside chunk 1, which is not drawn ahead
    again = simulate(cfg, out_dir=tmp_path, resume=True)
    np.testing.assert_array_equal(in_turn.state.surface.elevation_m, again.state.surface.elevation_m)
    assert in_turn.truth.equals(again.truth)


def test_ejecta_tables_follow_each_impacts_rounded_strength_term_in_order_of_first_use():
    """EjectaModel.arrays groups the impacts by table in bulk; each impact gets the table of its
    own key (log10 s to 0.25, R_t/R_g to 0.05, the gravity table below log10 s = -3), and the
    tables are made in the order the impacts first need them."""
    cfg = layered_config(n=64)
    target = resolve_target(cfg)
    rng = np.random.default_rng(11)
    m = 3000
    di = 0.03 * 10 ** (5 * rng.random(m))  # 3 cm to 3 km: strength to gravity regime
    vel, ang = 8000 + 20000 * rng.random(m), 15 + 75 * rng.random(m)
    sc = scaling.scale_impactors(di, vel, ang, target)
    chunk = {"diameter_m": sc["final_diameter_m"], "transient_diameter_m": sc["transient_diameter_m"],
             "gravity_transient_radius_m": sc["gravity_transient_radius_m"], "impactor_diameter_m": di,
             "impact_velocity_m_s": vel, "impact_angle_deg": ang, "rays_u": rng.random((m, 8))}
    forms = form_records(chunk["diameter_m"], transition_diameter_m=1e4, pixel_size_m=3.6, side_m=64 * 3.6)
    model = EjectaModel(cfg, target)
    _, index = model.arrays(chunk, np.ones(m, dtype=bool), forms)
    # the rule one impact at a time (the loop this replaced)
    rt, rg = 0.5 * chunk["transient_diameter_m"], chunk["gravity_transient_radius_m"]
    yt = scaling.transition_strength_pa(di, vel, ang, target)
    s = scaling.c_vps(target, gravity_transient_radius_m=rg, transient_radius_m=rt, transition_strength_pa=yt) ** 2 \
        * target.strength_pa / (target.density_kg_m3 * target.gravity_m_s2 * rg)
    expected = []
    for k in range(m):
        log_s = round(float(np.log10(max(s[k], 1e-30))) * 4.0) / 4.0
        ratio = min(max(round(rt[k] / rg[k] * 20.0) / 20.0, 0.05), 1.0)
        expected.append((target.mu, "gravity") if log_s < -3 else (target.mu, log_s, ratio))

    def readable(key):  # a table key as (mu, "gravity") or (mu, log10 s, R_t/R_g)
        mu, s_key, r_key = key
        if s_key == 0.0:
            assert r_key == 1.0
            return mu, "gravity"
        assert s_key == pytest.approx(10.0 ** (round(float(np.log10(s_key)) * 4) / 4), rel=1e-14)
        return mu, round(float(np.log10(s_key)) * 4) / 4, r_key

    by_index = {v: k for k, v in model.keys.items()}
    assert [readable(by_index[i]) for i in index] == expected
    assert [readable(k) for k in model.keys] == list(dict.fromkeys(expected))
    assert len(model.tables) > 5
    # a strengthless layer: every impact takes the one gravity table
    regolith = regolith_target(cfg.target, target.gravity_m_s2)
    _, index = model.arrays(chunk, np.ones(m, dtype=bool), forms, regolith)
    assert {by_index.get(i, None) for i in index} == {None} and len(set(index.tolist())) == 1
    assert {v: k for k, v in model.keys.items()}[int(index[0])] == (regolith.mu, 0.0, 1.0)


def test_a_layered_run_resumes_bit_for_bit(tmp_path):
    cfg = random_run(num=3000, track=7.2)
    whole = simulate(cfg)
    simulate(cfg, out_dir=tmp_path, stop_after=1700)
    again = simulate(cfg, out_dir=tmp_path, resume=True)
    np.testing.assert_array_equal(whole.state.surface.elevation_m, again.state.surface.elevation_m)
    assert whole.truth.equals(again.truth)
    assert (whole.state.num_untracked, whole.state.num_bedrock) == (again.state.num_untracked, again.state.num_bedrock)


def test_compiled_layered_batch_equals_the_twin(rng):
    n, px, m = 40, 3.6, 40
    cfg = layered_config(n=n)
    target, regolith = resolve_target(cfg), regolith_target(cfg.target, 1.62)
    di = 0.05 + 0.6 * rng.random(m) ** 2
    vel, ang = np.full(m, 18300.0), 30.0 + 60.0 * rng.random(m)
    chunk = {"x_m": rng.random(m) * n * px, "y_m": rng.random(m) * n * px, "rays_u": rng.random((m, 16)),
             "impactor_diameter_m": di, "impact_velocity_m_s": vel, "impact_angle_deg": ang}
    per_layer = {}
    for name, t in (("regolith", regolith), ("bedrock", target)):
        sc = scaling.scale_impactors(di, vel, ang, t)
        per_layer[name] = {**chunk, "diameter_m": sc["final_diameter_m"],
                           "transient_diameter_m": sc["transient_diameter_m"],
                           "gravity_transient_radius_m": sc["gravity_transient_radius_m"]}
    sel = np.ones(m, dtype=bool)
    model = EjectaModel(cfg, target)
    arrays = {}
    for name, t in (("regolith", regolith), ("bedrock", target)):
        forms = form_records(per_layer[name]["diameter_m"], transition_diameter_m=1e4, pixel_size_m=px, side_m=n * px)
        arrays[name] = (forms, *model.arrays(per_layer[name], sel, forms, t))
    burial = burial_depth_m(per_layer["regolith"]["transient_diameter_m"])
    flags = np.full(m, 3, dtype=np.uint8)
    flags[::7] = 1  # these leave no mark in the bedrock: not formed there
    options = loop.LoopOptions(cookie_cut_ratio=1.0, soften_factor=2.5, ejecta=True, collapse=True,
                               critical_tangent=0.7, collapse_tolerance_m=1e-6, collapse_max_iter=1000)
    cover0 = np.where(rng.random((n, n)) < 0.5, 0.0, 1.5)  # half the pixels covered deeper than any burial
    out = []
    for impl in ("compiled", "twin"):
        z = np.sin(np.arange(n) / 5.0)[None, :] * np.ones((n, 1))
        ej = cover0.copy()
        layers = TagLayers.empty(n, num_layers=4, max_num_craters=m)
        impacts = np.zeros((m, loop.IMPACT_SIZE))
        impacts[:, 0], impacts[:, 1] = chunk["x_m"], chunk["y_m"]
        impacts[:, 2] = per_layer["regolith"]["diameter_m"]
        impacts[::2, 3] = 1.0  # every other impact to be tracked (ids given by the loop), the others not
        layers.crater_diameter_m[1:m // 2 + 1] = -1.0  # set by the loop
        forms, params, index = (a.copy() for a in arrays["regolith"])
        rays = chunk["rays_u"].copy()  # the rays' draws, one row per impact for both layers
        alt = tuple(a.copy() for a in arrays["bedrock"])
        layer_out = np.full(m, -1, dtype=np.int8)
        next_id = np.array([1], dtype=np.int64)
        layered = (per_layer["bedrock"]["diameter_m"].copy(), alt[0], alt[1], alt[2], burial, flags, layer_out,
                   next_id)
        stats = np.zeros(loop.STAT_SIZE, dtype=np.int64)
        tags = (layers.tag_id, layers.tag_is_rim, layers.tag_baseline_m, layers.tag_original_depth_m)
        ejecta = (params, index, model.profiles(), rays)
        scratch = (np.zeros((n, n)), np.zeros((n, n)), np.zeros((3, n, n)))
        if impl == "compiled":
            loop.form_batch_layered(z, ej, tags, layers.crater_diameter_m, px, impacts, forms, ejecta, options,
                                    scratch, stats, np.zeros((1, 1), dtype=np.uint8), n, layered)
        else:
            reference.form_batch_layered(z, ej, tags, layers.crater_diameter_m, px, impacts, forms, ejecta, options,
                                         scratch, stats, layered)
        out.append((z, ej, layers, impacts, layer_out, stats, int(next_id[0])))
    (z1, ej1, l1, i1, lo1, s1, n1), (z2, ej2, l2, i2, lo2, s2, n2) = out
    np.testing.assert_array_equal(lo1, lo2)
    assert set(lo1.tolist()) == {0, 1, 3}  # regolith, bedrock, and not formed in the bedrock
    np.testing.assert_array_equal(i1, i2)
    np.testing.assert_allclose(z1, z2, rtol=0, atol=1e-12)
    np.testing.assert_allclose(ej1, ej2, rtol=0, atol=1e-12)
    np.testing.assert_array_equal(l1.tag_id, l2.tag_id)
    np.testing.assert_array_equal(l1.crater_diameter_m, l2.crater_diameter_m)
    # tracked impacts that are formed get the ids 1, 2, ... in order, and the diameter of the
    # layer chosen; untracked ones and those not formed leave no tags
    tracked = i1[:, 3] > 0
    formed = lo1 < 2
    assert n1 == n2 == tracked.sum() + 1 and np.array_equal(i1[tracked, 3], np.arange(1, n1))
    assert np.array_equal(tracked, formed & (np.arange(m) % 2 == 0))
    assert set(np.unique(l1.tag_id)) <= {0} | set(i1[tracked, 3].astype(int))
    formed_tracked = tracked & (lo1 < 2)
    assert np.array_equal(l1.crater_diameter_m[i1[formed_tracked, 3].astype(int)], i1[formed_tracked, 2])
    bedrock = (lo1 & 1) == 1
    assert np.array_equal(i1[bedrock, 2], per_layer["bedrock"]["diameter_m"][bedrock])
    assert np.array_equal(i1[~bedrock, 2], per_layer["regolith"]["diameter_m"][~bedrock])
    for stat in (loop.STAT_TAGGED, loop.STAT_CUT, loop.STAT_DIFFUSION_SUBSTEPS, loop.STAT_COLLAPSE_ITER):
        assert s1[stat] == s2[stat], stat


def test_new_keys_leave_existing_configs_as_they_were():
    plain = parse_config({"impactors": {"population": "power-law", "min_diameter_m": 1.0, "max_diameter_m": 10.0,
                                        "num_impacts": 5}})
    d = plain.to_dict()
    assert not any(k.startswith("regolith") for k in d["target"])
    assert "min_diameter_rule" not in d["impactors"] and "track_min_diameter_m" not in d["impactors"]
    assert not plain.target.layered and not plain.impactors.min_from_rule


@pytest.mark.parametrize("data, field", [
    ({"target": {"preset": "sand", "regolith_preset": "sandd"}}, "target.regolith_preset"),
    ({"target": {"preset": "sand", "regolith_thickness_m": 1.0}}, "target.regolith_thickness_m"),
    ({"target": {"preset": "sand", "regolith_k1": 0.2}}, "target"),
    ({"impactors": {"population": "power-law", "min_diameter_m": 0.1, "max_diameter_m": 1.0,
                    "min_diameter_rule": "one-pixel-crater"}}, "impactors.min_diameter_m"),
    ({"impactors": {"population": "gault-steps", "class_diameters_m": [1.0],
                    "min_diameter_rule": "one-pixel-crater"}}, "impactors.min_diameter_rule"),
    ({"impactors": {"population": "power-law", "max_diameter_m": 1.0}}, "impactors.min_diameter_m"),
    ({"impactors": {"population": "power-law", "min_diameter_rule": "one-pixel"}}, "impactors.min_diameter_rule"),
    ({"impactors": {"population": "power-law", "min_diameter_m": 0.1, "max_diameter_m": 1.0,
                    "track_min_diameter_m": 0.0}}, "impactors.track_min_diameter_m"),
    ({"target": {"preset": "sand", "regolith_preset": "sand"},
      "impactors": {"population": "gault-steps", "class_diameters_m": [1.0]}}, "target.regolith_preset"),
])
def test_bad_layer_and_cutoff_keys_are_refused_in_one_line(data, field):
    with pytest.raises(UserError) as err:
        parse_config(data)
    msg = str(err.value)
    assert msg.startswith(field) and "\n" not in msg


def test_sinus_medii_grid_too_small_for_its_exposure_is_a_one_line_error(capsys):
    from ctem.cli import main
    from ctem.errors import UserError

    # the exposure is the impactors above 1 m per km^2; up to side/200 there are none below 56 px
    with pytest.raises(UserError, match=r"^grid: must be at least 56 at 3.6 m/px .* got 55"):
        sinus_medii_config(grid=55)
    assert sinus_medii_config(grid=56).impactors.num_impacts > 0
    assert sinus_medii_config(grid=20, num_impacts=100).impactors.num_impacts == 100
    assert main(["validate", "sinus-medii", "--grid", "32", "--out", "unused", "--no-progress"]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "--grid: must be at least 56" in err[0]
