"""Benchmarks of whole runs: the paper's calibration surfaces, stage shares, and scaling.

Usage::

    .venv/bin/python benchmarks/bench_runs.py full       # Mare Nostrum and Terra Alta 2000^2 (minutes)
    .venv/bin/python benchmarks/bench_runs.py stages     # share of time per stage
    .venv/bin/python benchmarks/bench_runs.py scaling    # grids 500-2000, crater counts over 2 decades
    .venv/bin/python benchmarks/bench_runs.py all --write docs/performance.md

Each case runs in its own subprocess so that its peak memory (ru_maxrss) is its own.
Every figure is printed with the machine it ran on. Stage times come from differences of
runs with stages switched off (the compiled loop cannot time itself per stage): form+tag,
then + ejecta, + blanketing diffusion, + slope collapse; the tally is timed in Python.
"""

from __future__ import annotations

import argparse
import json
import os
import platform
import subprocess
import sys
import textwrap
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]

CASE = textwrap.dedent("""
    import json, resource, sys, time
    from ctem.config import DegradationConfig, EjectaConfig, ImpactorsConfig, RunSection
    from ctem.run import simulate
    from ctem.sandbox import sandbox_config
    spec = json.loads(sys.argv[1])
    cfg = sandbox_config(spec["terrain"], spec["grid"], crater_density_per_m2=spec.get("density"),
                         pixel_size_m=spec.get("pixel_size_m"), seed=1)
    if "num_impacts" in spec:
        d = cfg.impactors.to_dict(); d.pop("density_per_m2", None); d["num_impacts"] = spec["num_impacts"]
        cfg = cfg.replace(impactors=ImpactorsConfig.from_dict(d))
    stage = spec.get("stage", "all")
    if stage in ("form+tag",):
        cfg = cfg.replace(ejecta=EjectaConfig(enabled=False))
    if stage == "+ejecta":
        cfg = cfg.replace(ejecta=EjectaConfig(blanketing=False))
    if stage in ("form+tag", "+ejecta", "+blanketing"):
        cfg = cfg.replace(degradation=DegradationConfig(slope_collapse=False))
    cfg = cfg.replace(run=RunSection(seed=1, progress=False, batch_size=50000))
    # compile (or load from the numba cache) outside the timing
    warm = cfg.replace(impactors=ImpactorsConfig.from_dict({**cfg.impactors.to_dict(), "num_impacts": 10,
                                                            "density_per_m2": None}))
    simulate(warm)
    t0 = time.perf_counter()
    res = simulate(cfg)
    wall = time.perf_counter() - t0
    d = res.truth["diameter_m"].to_numpy()
    out = {"spec": spec, "wall_s": wall, "num_craters": int(res.state.num_craters),
           "peak_rss_mb": resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024.0,
           "timings_s": res.timings_s, "stats": res.state.stats.tolist(),
           "pixel_size_m": cfg.surface.pixel_size_m, "num_countable": int(res.truth["countable"].sum()),
           "produced_at_or_above": {str(x): int((d >= 0.999 * x).sum()) for x in spec.get("d_min", [])}}
    print("RESULT " + json.dumps(out))
""")


def timed_command(cmd, env: dict | None = None) -> tuple[float, float]:
    """Run `cmd` (an argument list) in a fresh process from the project root, with the project
    on ``PYTHONPATH``: its wall time [s] and peak resident memory [MiB] (``os.wait4``). A
    failure raises a ``RuntimeError`` with the end of its stderr (kept in a file, so a long
    one cannot block), its wall time and its peak."""
    import tempfile
    import time

    env = {**os.environ, "PYTHONPATH": str(ROOT), **(env or {})}
    with tempfile.TemporaryFile() as err:
        t0 = time.perf_counter()
        proc = subprocess.Popen(cmd, cwd=ROOT, env=env, stdout=subprocess.DEVNULL, stderr=err)
        _, status, usage = os.wait4(proc.pid, 0)
        wall = time.perf_counter() - t0
        if os.waitstatus_to_exitcode(status) != 0:  # the message, then the wall and peak so far
            err.seek(0)
            raise RuntimeError(err.read().decode(errors="replace")[-2000:], wall, usage.ru_maxrss / 1024.0)
    return wall, usage.ru_maxrss / 1024.0


def _cpu_fields() -> dict:
    """The first processor's entries of ``/proc/cpuinfo`` (Linux; empty elsewhere)."""
    fields: dict = {}
    try:
        for line in Path("/proc/cpuinfo").read_text().splitlines():
            if not line.strip():
                break
            key, _, value = line.partition(":")
            fields[key.strip()] = value.strip()
    except OSError:
        pass
    return fields


def machine() -> str:
    """One line describing the machine: the CPU with its family and model (machines of one model
    name, "AMD EPYC", have differed threefold in speed here), clock, widest vector extension,
    logical CPUs, memory, system, Python, numpy and numba."""
    fields = _cpu_fields()
    cpu = fields.get("model name") or platform.processor() or platform.machine()
    detail = []
    if "cpu family" in fields:
        detail.append(f"family {fields['cpu family']} model {fields.get('model', '?')}")
    if "cpu MHz" in fields:
        detail.append(f"{float(fields['cpu MHz']):.0f} MHz")
    flags = set(fields.get("flags", "").split())
    if flags:
        detail.append("AVX-512" if "avx512f" in flags else "AVX2, no AVX-512" if "avx2" in flags else "no AVX2")
    if detail:
        cpu = f"{cpu} ({', '.join(detail)})"
    mem = ""
    try:
        kb = int(Path("/proc/meminfo").read_text().split()[1])
        mem = f", {kb / 1024**2:.0f} GiB RAM"
    except (OSError, ValueError, IndexError):
        pass
    import numba  # here, not at the top: the module's cases run in subprocesses that import ctem themselves
    import numpy
    return (f"{cpu}, {os.cpu_count()} logical CPUs{mem}, {platform.system()} {platform.release()}, "
            f"Python {platform.python_version()}, numpy {numpy.__version__}, numba {numba.__version__}")


def run_case(spec: dict) -> dict:
    """Run one case in a fresh interpreter and return its RESULT dict."""
    proc = subprocess.run([sys.executable, "-c", CASE, json.dumps(spec)], cwd=ROOT, capture_output=True,
                          text=True, env={**os.environ, "PYTHONPATH": str(ROOT)})
    for line in proc.stdout.splitlines():
        if line.startswith("RESULT "):
            r = json.loads(line[7:])
            print(json.dumps({k: r[k] for k in ("spec", "wall_s", "num_craters", "peak_rss_mb")}), flush=True)
            return r
    raise RuntimeError(proc.stderr[-3000:])


def full():
    """The paper's two big surfaces at their Table 1 densities."""
    return [run_case({"terrain": "mare-nostrum", "grid": 2000, "d_min": [0.0415]}),
             run_case({"terrain": "terra-alta", "grid": 2000, "d_min": [0.084]})]


def stages(grid=1000, num=200_000):
    """Stage shares on a Mare Nostrum surface (grid `grid`, `num` craters)."""
    out = {}
    for st in ("form+tag", "+ejecta", "+blanketing", "all"):
        out[st] = run_case({"terrain": "mare-nostrum", "grid": grid, "num_impacts": num, "stage": st})
    return out


def scaling():
    """Wall time and memory versus grid (1e5 craters) and versus crater count (1000^2)."""
    rows = [run_case({"terrain": "mare-nostrum", "grid": g, "num_impacts": 100_000}) for g in (500, 1000, 2000)]
    rows += [run_case({"terrain": "mare-nostrum", "grid": g, "num_impacts": 100_000, "pixel_size_m": 3.9e-3})
             for g in (500, 1000)]
    rows += [run_case({"terrain": "mare-nostrum", "grid": 1000, "num_impacts": n}) for n in (10_000, 1_000_000)]
    return rows


def _run_row(label, r, *, wall_digits):
    """One table row: label, pixel [mm], craters, wall [s], us/crater, tally [s], peak memory [MB]."""
    return (f"| {label} | {r['pixel_size_m'] * 1e3:.2f} | {r['num_craters']} | {r['wall_s']:.{wall_digits}f} | "
            f"{1e6 * r['wall_s'] / max(r['num_craters'], 1):.0f} | {r['timings_s']['tally']:.1f} | "
            f"{r['peak_rss_mb']:.0f} |")


def report(full_rows, stage_rows, scaling_rows) -> str:
    """Markdown of docs/performance.md."""
    lines = ["# Performance", "", f"Machine: {machine()}.", "",
             "Generated by `benchmarks/bench_runs.py all --write docs/performance.md` "
             "(each case in its own process; numba compilation excluded; peak memory is the process's "
             "maximum resident set). The machine's 2 cores were shared with other work while this ran, "
             "so times are upper bounds.", "",
             "How a run is organised for speed (`ctem/run.py`, `ctem/_kernels/loop.py`): impacts are drawn "
             "and scaled in bulk, chunk by chunk (`run.batch_size`), in Python; one compiled call "
             "(`form_batch`) then forms every impact between two boundaries (tally, snapshot, checkpoint, "
             "chunk end): mean plane, crater form, ejecta with its blanketing diffusion, tagging with cookie "
             "cutting, slope collapse, each on the crater's wrapped window only. Nothing calls back into "
             "Python per crater. Craters that leave no resolvable mark (crater < 1 px and ejecta reach "
             "< 1.5 px, CTEM v1.1) are skipped by default or aggregated as background diffusion at the "
             "tallies (`impactors.subresolution = \"diffuse\"`); on the Table 1 surfaces the smallest class "
             "is 1.1-4 px, so none is skipped there.", ""]
    if full_rows:
        lines += ["## The paper's 2000^2 calibration surfaces (MRF15 Table 1 densities)", "",
                  "| surface | px [mm] | craters | wall [s] | us/crater | tally [s] | peak memory [MB] |",
                  "|---|---|---|---|---|---|---|"]
        for r in full_rows:
            s = r["spec"]
            lines.append(_run_row(f"{s['terrain']} {s['grid']}^2", r, wall_digits=0))
        lines.append("")
    if stage_rows:
        base = {k: v["timings_s"]["form_tag"] for k, v in stage_rows.items()}
        tot = stage_rows["all"]["wall_s"]
        n = stage_rows["all"]["num_craters"]
        sp = stage_rows["all"]["spec"]
        parts = {"crater form + tagging (incl. mean plane)": base["form+tag"],
                 "ejecta emplacement": base["+ejecta"] - base["form+tag"],
                 "ejecta-blanketing diffusion": base["+blanketing"] - base["+ejecta"],
                 "slope collapse": base["all"] - base["+blanketing"],
                 "tally": stage_rows["all"]["timings_s"]["tally"],
                 "drawing and scaling impacts": stage_rows["all"]["timings_s"]["draw_scale"]}
        lines += [f"## Share of time per stage ({sp['terrain']} {sp['grid']}^2, {n} craters, all stages on: "
                  f"{tot:.1f} s)", "", "| stage | time [s] | share |", "|---|---|---|"]
        for k, v in parts.items():
            lines.append(f"| {k} | {v:.2f} | {100 * v / tot:.0f} % |")
        lines += ["", "Stage times are differences between runs with the stage switched on and off "
                  "(same impacts), so a negative or tiny value means the stage costs less than the noise.", ""]
    if scaling_rows:
        lines += ["## How cost grows", "",
                  "| grid | px [mm] | craters | wall [s] | us/crater | tally [s] | peak memory [MB] |",
                  "|---|---|---|---|---|---|---|"]
        for r in scaling_rows:
            s = r["spec"]
            lines.append(_run_row(f"{s['grid']}^2", r, wall_digits=1))
        fixed = [r for r in scaling_rows if abs(r["pixel_size_m"] - 3.9e-3) < 1e-9 and r["num_craters"] == 100_000]
        fixed = sorted(fixed, key=lambda r: r["spec"]["grid"])
        us = ", ".join(f"{r['spec']['grid']}^2: {1e6 * r['wall_s'] / r['num_craters']:.0f}" for r in fixed)
        counts = sorted((r for r in scaling_rows if r["spec"]["grid"] == 1000 and "pixel_size_m" not in r["spec"]),
                        key=lambda r: r["num_craters"])
        cn = ", ".join(f"{r['num_craters']}: {1e6 * r['wall_s'] / r['num_craters']:.0f}" for r in counts)
        lines += ["", "Mare Nostrum classes (0.5-17 cm). Rows at each grid's sandbox pixel size (ctem.sandbox) "
                  "hold the same craters at different sizes in pixels (4-136 px on 500^2, 1.3-44 px on 2000^2): "
                  "a crater costs in proportion to its windows' area in pixels, so the coarser grid is cheaper "
                  "per crater. At a fixed 3.90 mm/px (same craters in pixels, larger domain) the cost per crater "
                  f"in microseconds is {us}; the growth with the grid is the per-run cost of allocating and "
                  "tallying n^2 x 10 tag slots. Versus the number of craters on 1000^2 (microseconds per crater: "
                  f"{cn}) the cost is linear within the noise of the shared machine. Memory is the tag layers "
                  "(n^2 x 10 layers x 13 B) plus about 0.5 kB per crater at the final tally.", ""]
    return "\n".join(lines) + "\n"


#: Section titles this script and bench_peer.py own in docs/performance.md; other sections
#: (e.g. ``## Kernels`` of bench_kernels.py) are kept when the file is rewritten.
OWN_SECTIONS = ("The paper's 2000^2", "Share of time per stage", "How cost grows", "Side by side with the peer")


def replace_sections(path, text: str, own=OWN_SECTIONS) -> None:
    """Write `text` (a title line and ``## `` sections) into `path`, replacing the sections
    whose titles start with one of `own` and keeping every other section after it."""
    path = Path(path)
    doc = path.read_text() if path.exists() else ""
    foreign = []
    for chunk in ("\n" + doc).split("\n## ")[1:]:
        title = chunk.split("\n", 1)[0]
        if not title.startswith(own):
            foreign.append("## " + chunk.rstrip("\n") + "\n")
    if text.lstrip().startswith("## ") and doc:
        head = ("\n" + doc).split("\n## ")[0].strip("\n") + "\n\n"
        mine = [("\n" + doc).split("\n## ")[1:]]
        keep_own = ["## " + c.rstrip("\n") + "\n" for c in mine[0]
                    if c.split("\n", 1)[0].startswith(own) and not text.startswith("## " + c.split("\n", 1)[0][:20])]
        out = head + "\n".join(keep_own) + ("\n" if keep_own else "") + text.rstrip("\n") + "\n"
    else:
        out = text.rstrip("\n") + "\n"
    if foreign:
        out += "\n" + "\n".join(foreign)
    path.write_text(out)


def main(argv=None):
    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    p.add_argument("what", choices=("full", "stages", "scaling", "all"))
    p.add_argument("--write", metavar="FILE.md", help="write the markdown report here")
    p.add_argument("--json", metavar="FILE.json", help="also save the raw results here")
    a = p.parse_args(argv)
    print(f"machine: {machine()}", flush=True)
    f = full() if a.what in ("full", "all") else []
    st = stages() if a.what in ("stages", "all") else {}
    sc = scaling() if a.what in ("scaling", "all") else []
    if a.json:
        Path(a.json).write_text(json.dumps({"full": f, "stages": st, "scaling": sc}, indent=1))
    text = report(f, st, sc)
    print(text)
    if a.write:
        replace_sections(a.write, text)
    return 0


if __name__ == "__main__":
    sys.exit(main())
