"""Checks of a calibrated engine against real counts: the Sinus Medii equilibrium test.

MRF15 Sec. 2.4 (Fig. 8) verifies the calibrated engine on Gault's (1970) counts of the
Sinus Medii mare: the countable craters of 10-60 m of a surface bombarded to equilibrium
must lie at Gault's level, R of about 0.057. A user runs the same test after ``ctem fit``
to check a new countability file (``ctem validate sinus-medii --countability FILE``).

What is compared. The R-plot bins of interfaces.md from 11.05 to 62.5 m (``1 km 2^(k/2)``,
``k = -13 ... -9``: five sqrt(2) bins) hold one of Gault's binned points each (13.2,
18.5, 26.2, 37.1 and 52.5 m; ``datasets/SinusMedii-data-binned.dat``). Our R in each bin
is that of the countable craters at a tally; ``R_10_60`` is the mean over the five bins.
The run's level is the mean of ``R_10_60`` over the last half of its tallies; its value in
each quarter of the run shows whether the level has settled. The verdict band is Gault's
five-bin mean within 30 % (its digitised counts carry about 17 %).

Interrupted runs. The test writes a checkpoint every tenth of its run
(:func:`ctem.sandbox.sinus_medii_config`) and its tally series, after every tally, to
``validation_series.json`` in the run directory; ``resume`` continues the checkpoint and
takes up the series where the checkpoint left it (the tallies after the checkpoint are
made again, at the same positions, with the same numbers), so a resumed test writes the
``validation.json`` of an uninterrupted one.
"""

from __future__ import annotations

import json
import math
from pathlib import Path

import numpy as np

from ctem import datasets
from ctem.config import SimulationConfig
from ctem.errors import UserError
from ctem.io import atomic_write_text, save_figure
from ctem.rplot import bin_edge_m, rplot_table
from ctem.run import CHECKPOINT_NAME, run_config
from ctem.run.outputs import VALIDATION_SERIES_NAME

#: R-plot bins of the comparison: ``k`` of ``1 km 2^(k/2)`` (11.05-62.5 m).
SINUS_MEDII_BINS_K = tuple(range(-13, -8))
#: Half-width of the verdict band around Gault's five-bin mean (relative).
SINUS_MEDII_BAND = 0.30
#: The tally series of a test, in its run directory (what ``resume`` takes up).
SERIES_NAME = VALIDATION_SERIES_NAME


def gault_points() -> list[dict]:
    """Gault's (1970) binned Sinus Medii points in the comparison bins, one per bin."""
    g = datasets.sinus_medii_binned()
    out = []
    for k in SINUS_MEDII_BINS_K:
        lo, hi = float(bin_edge_m(k)), float(bin_edge_m(k + 1))
        inside = g[(g["diameter_m"] >= lo) & (g["diameter_m"] < hi)]
        if len(inside) != 1:
            raise UserError(f"datasets: SinusMedii-data-binned.dat has {len(inside)} points in {lo:.3g}-{hi:.3g} m")
        row = inside.iloc[0]
        out.append({"bin_low_m": lo, "bin_high_m": hi, "gault_diameter_m": float(row["diameter_m"]),
                    "gault_r": float(row["r"]), "gault_n": float(row["n"])})
    return out


def binned_r(diameter_m, area_m2: float) -> tuple[np.ndarray, np.ndarray]:
    """``(R, n)`` of craters in each comparison bin (R = 0 where a bin is empty)."""
    t = rplot_table(np.asarray(diameter_m, float), area_m2)
    r, n = np.zeros(len(SINUS_MEDII_BINS_K)), np.zeros(len(SINUS_MEDII_BINS_K), dtype=np.int64)
    for i, k in enumerate(SINUS_MEDII_BINS_K):
        hit = np.isclose(t["bin_low_m"].to_numpy(), bin_edge_m(k), rtol=1e-9) if len(t) else np.zeros(0, bool)
        if hit.any():
            r[i] = float(t["r"].to_numpy()[hit][0])
            n[i] = int(t["n"].to_numpy()[hit][0])
    return r, n


def quarter_means(series: np.ndarray) -> list[dict]:
    """Mean and standard deviation of ``R_10_60`` over the tallies of each quarter of the run."""
    out = []
    for part in np.array_split(np.asarray(series, float), 4):
        out.append({"mean": float(part.mean()) if part.size else float("nan"),
                    "std": float(part.std(ddof=1)) if part.size > 1 else 0.0, "num_tallies": int(part.size)})
    return out


def sinus_medii_report(series: list, final_diameters_m, area_m2: float, num_impacts: int) -> dict:
    """The ``validation.json`` dict from the tally series ``[(position, R bins, n bins,
    num_produced)]`` and the final countable diameters."""
    points = gault_points()
    gault_mean = float(np.mean([p["gault_r"] for p in points]))
    r_final, n_final = binned_r(final_diameters_m, area_m2)
    for p, r, n in zip(points, r_final, n_final):
        p.update(r=float(r), n=int(n))
    means = np.array([float(np.mean(s[1])) for s in series]) if series else np.zeros(0)
    last_half = means[len(means) // 2:]
    level = float(last_half.mean()) if last_half.size else float(np.mean(r_final))
    band = [gault_mean * (1 - SINUS_MEDII_BAND), gault_mean * (1 + SINUS_MEDII_BAND)]
    quarters = quarter_means(means) if means.size >= 4 else []
    settled = None
    if quarters:
        q3, q4 = quarters[2], quarters[3]
        settled = bool(abs(q4["mean"] - q3["mean"]) <= math.hypot(q3["std"], q4["std"]) + 1e-12)
    return {
        "test": "sinus-medii", "reference": "Gault (1970), datasets/SinusMedii-data-binned.dat",
        "bins": points, "R_10_60": level, "R_10_60_final": float(np.mean(r_final)),
        "R_10_60_gault": gault_mean, "band": band,
        "verdict": "within" if band[0] <= level <= band[1] else ("above" if level > band[1] else "below"),
        "quarters": quarters, "settled": settled, "num_tallies": int(len(series)),
        "num_impacts": int(num_impacts), "area_m2": float(area_m2),
        "series": [{"position": int(s[0]), "R_10_60": float(np.mean(s[1])), "num_produced": int(s[3])}
                   for s in series],
    }


def plot_validation(report: dict, path) -> None:
    """``validation.png``: our R beside Gault's in the five bins, and R_10_60 over the run."""
    import matplotlib  # heavy, and only where a figure is drawn

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt  # after the backend is chosen

    fig, (ax_r, ax_t) = plt.subplots(1, 2, figsize=(11, 4.5))
    bins = report["bins"]
    centre = [math.sqrt(b["bin_low_m"] * b["bin_high_m"]) for b in bins]
    ax_r.errorbar(centre, [b["r"] for b in bins], yerr=[b["r"] / math.sqrt(max(b["n"], 1)) for b in bins],
                  marker="o", color="tab:blue", capsize=2, label="CTEM countable (final tally)")
    ax_r.plot([b["gault_diameter_m"] for b in bins], [b["gault_r"] for b in bins], "ko", mfc="none",
              label="Gault (1970) Sinus Medii")
    ax_r.axhspan(*report["band"], color="0.85", label="Gault's mean +- 30 %")
    ax_r.set_xscale("log")
    ax_r.set_yscale("log")
    ax_r.set_xlabel("crater diameter D [m]")
    ax_r.set_ylabel("R")
    ax_r.legend(fontsize=8, loc="upper left")
    series = report["series"]
    if series:
        ax_t.plot([s["num_produced"] for s in series], [s["R_10_60"] for s in series], color="tab:blue",
                  label="CTEM R_10_60 at each tally")
        ax_t.set_xscale("log")
    ax_t.axhspan(*report["band"], color="0.85")
    ax_t.axhline(report["R_10_60_gault"], color="k", lw=1, label="Gault")
    ax_t.set_xlabel("craters formed")
    ax_t.set_ylabel("mean R over 11-62.5 m")
    ax_t.legend(fontsize=8, loc="upper left")
    fig.suptitle(f"Sinus Medii test: R_10_60 = {report['R_10_60']:.3f} ({report['verdict']} "
                 f"{report['band'][0]:.3f}-{report['band'][1]:.3f})")
    save_figure(fig, path, dpi=110)


def _series_json(series: list) -> str:
    """The tally series ``[(position, R bins, n bins, num_produced)]`` as the JSON of
    :data:`SERIES_NAME` (floats written exactly: ``json`` gives ``repr``)."""
    rows = [{"position": int(p), "r": [float(v) for v in r], "n": [int(v) for v in n], "num_produced": int(m)}
            for p, r, n, m in series]
    return json.dumps({"series": rows}) + "\n"


def read_series(path) -> list:
    """The tally series written by :func:`validate_sinus_medii` (:data:`SERIES_NAME`).

    Raises
    ------
    UserError
        One line if the file is missing or not a series.
    """
    path = Path(path)
    try:
        rows = json.loads(path.read_text(encoding="utf-8"))["series"]
        return [(int(x["position"]), np.array(x["r"], dtype=float), np.array(x["n"], dtype=np.int64),
                 int(x["num_produced"])) for x in rows]
    except FileNotFoundError:
        raise UserError(f"resume: {path.parent} holds no {SERIES_NAME}: it is not a ctem validate run") from None
    except (ValueError, KeyError, TypeError) as exc:
        raise UserError(f"resume: {path} is not a tally series ({exc.__class__.__name__})") from None


def validate_sinus_medii(cfg: SimulationConfig, out_dir, *, resume: bool = False, overwrite: bool = False,
                         progress=None) -> dict:
    """Run the Sinus Medii test `cfg` into the run directory `out_dir` and write
    ``validation.json`` and ``validation.png`` beside the run's files; return the report.

    `cfg` must be in ``mode = "remove"`` (the test compares the countable craters that
    survive the tallies); :func:`ctem.sandbox.sinus_medii_config` gives the default.
    With `resume` the test continues the checkpoint and the tally series (module
    docstring) of an interrupted test in `out_dir`; `overwrite` replaces what it holds.
    """
    if cfg.countability.mode != "remove":
        raise UserError("countability.mode: the Sinus Medii test needs 'remove' (got 'measure')")
    area = cfg.surface.side_m**2
    out = Path(out_dir)
    # without a checkpoint the run directory refuses to resume, with its own message
    series = read_series(out / SERIES_NAME) if resume and (out / CHECKPOINT_NAME).is_file() else []
    resumed = [False]

    def on_tally(position, state, res):
        if not resumed[0]:  # the tallies from the checkpoint on are made again
            series[:] = [s for s in series if s[0] < position]
            resumed[0] = True
        d = state.layers.crater_diameter_m[res.crater_id]
        r, n = binned_r(d[res.countable], area)
        series.append((position, r, n, int(state.num_craters)))
        atomic_write_text(out / SERIES_NAME, _series_json(series))

    run = run_config(cfg, out_dir, resume=resume, overwrite=overwrite, progress=progress, on_tally=on_tally,
                     command="ctem validate sinus-medii")
    report = sinus_medii_report(series, run.countable["diameter_m"].to_numpy(), area, run.info["num_impacts"])
    report["countability"] = cfg.countability.file or "paper (MRF15 Eqs. 15-16)"
    plot_validation(report, out / "validation.png")
    atomic_write_text(out / "validation.json", json.dumps(report, indent=2) + "\n")
    return report


__all__ = ["SINUS_MEDII_BINS_K", "SINUS_MEDII_BAND", "gault_points", "binned_r", "quarter_means",
           "sinus_medii_report", "plot_validation", "read_series", "validate_sinus_medii", "SERIES_NAME"]
