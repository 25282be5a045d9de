"""Replay the peer benchmark list (../shared/bench/peer-2000-craters.csv) on our engine.

2000 craters given by final diameter (5-144 px) on a 1000 x 1000 periodic grid at 1 m/px,
centred on the grid, with the peer's two ejecta settings: truncated at 4 crater radii, and
our default reach (v1.1: 3 continuous-blanket radii, about 6.9 R). Prints milliseconds per
crater (all stages: form, ejecta with blanketing diffusion, tagging, slope collapse) and
the time of one tally of every tracked crater, beside the peer's figures from the list's
README (Cratermaker 2026.5.0a0 on a 2-core machine of the same kind).

Usage: ``.venv/bin/python benchmarks/bench_peer.py [--csv PATH] [--num N]``

With ``--peer-python PATH`` (the Python of a virtual environment holding Cratermaker, see
``benchmarks/README.md``) it measures the peer in the same run instead of quoting it: for
``--repeat K`` rounds it runs our engine and ``peer_cratermaker.py`` (under the peer's
Python) one after the other on the first ``--num N`` craters of the list with ejecta cut at
4 R, each in its own process (which goes first alternates from round to round), and prints
per-crater milliseconds for each, their ratio per round and the median ratio, one tally,
the peer's grid set-up, the peak memory of each process (``os.wait4``'s rusage of the
child) and the machine::

    .venv/bin/python benchmarks/bench_peer.py --peer-python /work/peer-venv/bin/python \
        --num 200 --repeat 2 --append docs/performance.md
"""

from __future__ import annotations

import argparse
import json
import os
import resource
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path


ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))
DEFAULT_CSV = ROOT.parent / "shared" / "bench" / "peer-2000-craters.csv"
PEER_SCRIPT = Path(__file__).resolve().parent / "peer_cratermaker.py"
#: Where the peer keeps its grid between runs (outside the repository).
DEFAULT_PEER_SIMDIR = Path(tempfile.gettempdir()) / "ctem-bench-peer-cratermaker"
#: Start of the ``###`` part of the peer section that ``--peer-python`` writes.
SAME_RUN_TITLE = "### Cratermaker measured in the same run"
#: The peer's figures (README of the list): ms per crater, tally seconds.
PEER = {"truncated at 4 R": "105.6 ms (77 ms without tallies)", "default reach": "852 ms (first 200 craters)",
        "tally": "29.2 s for 1118 observed craters", "setup": "85 s (43 s reloaded)"}


def config(craters, truncation):
    from ctem.config import (CountabilityConfig, CraterSpec, EjectaConfig, RunSection, SimulationConfig,
                             SurfaceConfig, TallyConfig, TargetConfig)

    return SimulationConfig(
        surface=SurfaceConfig(grid_size=1000, pixel_size_m=1.0),
        target=TargetConfig(preset="ctem-lunar"),
        # centred on the grid; the list's disk (radius 564 m) reaches past the square, so
        # centres beyond an edge wrap onto the periodic grid
        craters=tuple(CraterSpec(x_m=float((500.0 + x) % 1000.0), y_m=float((500.0 + y) % 1000.0),
                                 diameter_m=float(d)) for x, y, d in craters),
        ejecta=EjectaConfig(truncation_radii=truncation),
        tally=TallyConfig(cadence=10**9, adaptive=False),
        countability=CountabilityConfig(mode="remove"),
        run=RunSection(seed=42, progress=False, batch_size=2000))


def main(argv=None):
    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    p.add_argument("--csv", default=str(DEFAULT_CSV))
    p.add_argument("--num", type=int, default=None, help="replay only the first N craters")
    p.add_argument("--append", metavar="FILE.md",
                   help="write the tables as this file's peer section (other sections are kept)")
    p.add_argument("--peer-python", metavar="PATH",
                   help="measure Cratermaker under this Python in the same run (see benchmarks/README.md)")
    p.add_argument("--repeat", type=int, default=2, help="with --peer-python: rounds of ours + peer")
    p.add_argument("--peer-simdir", default=str(DEFAULT_PEER_SIMDIR),
                   help="with --peer-python: the peer's simulation folder, its grid kept between runs")
    p.add_argument("--json", metavar="OUT.json",
                   help="with --peer-python: where to keep the measurements (default: in the temp folder)")
    p.add_argument("--from-json", metavar="IN.json",
                   help="print (and --append) the same-run table of earlier --json measurements, running nothing")
    p.add_argument("--inner", type=int, default=3,
                   help="with --peer-python: our timed runs per round after an untimed one (median reported)")
    p.add_argument("--child", choices=("ours",), help=argparse.SUPPRESS)
    a = p.parse_args(argv)
    if a.child:
        return ours_child(a.csv, a.num, a.inner)
    if a.from_json:
        return render_same_run(json.loads(Path(a.from_json).read_text()), a.append)
    if a.peer_python:
        return same_run(a)
    import pandas as pd

    from bench_runs import machine
    from ctem import tally
    from ctem.run import simulate

    t = pd.read_csv(a.csv)
    rows = list(zip(t["x_px"], t["y_px"], t["d_px"]))[: a.num]
    print(f"machine: {machine()}")
    simulate(config(rows[:5], 4.0))  # compile / load the numba cache
    out = []
    for label, trunc in (("truncated at 4 R", 4.0), ("default reach", None)):
        t0 = time.perf_counter()
        res = simulate(config(rows, trunc))
        wall = time.perf_counter() - t0
        form_s = res.timings_s["form_tag"]
        t1 = time.perf_counter()
        again = tally.tally(res.state.layers, res.state.surface.elevation_m, mode="measure")
        tally_s = time.perf_counter() - t1
        out.append((label, len(rows), 1e3 * form_s / len(rows), 1e3 * wall / len(rows), tally_s,
                    int(again.countable.sum()), PEER[label]))
    lines = ["## Side by side with the peer (Cratermaker) on ../shared/bench/peer-2000-craters.csv", "",
             f"Machine: {machine()}. 1000^2 periodic grid at 1 m/px, the 2000 craters given by final diameter "
             "(impactors by the inverse scaling at 18.3 km/s, vertical), target ctem-lunar, all stages on; "
             "'ms/crater (loop)' is the compiled impact loop, the whole-run figure adds drawing, scaling, "
             "ejecta tables and the final tally. The peer's figures are from the list's README.", ""]
    print("\n| ejecta | craters | ms/crater (loop) | ms/crater (whole run incl. set-up, final tally, I/O-free) "
          "| one tally [s] | countable | peer (Cratermaker) |")
    print("|---|---|---|---|---|---|---|")
    lines += ["| ejecta | craters | ms/crater (loop) | ms/crater (whole run) | one tally [s] | countable | "
              "peer (Cratermaker) |", "|---|---|---|---|---|---|---|"]
    for r in out:
        row = f"| {r[0]} | {r[1]} | {r[2]:.2f} | {r[3]:.2f} | {r[4]:.2f} | {r[5]} | {r[6]} |"
        print(row)
        lines.append(row)
    print(f"\npeer: one tally {PEER['tally']}; grid set-up {PEER['setup']}")
    lines += ["", f"Peer: one tally {PEER['tally']}; grid set-up {PEER['setup']}. Ours needs no set-up beyond "
              "numba's cached compilation (excluded above).", "",
              "| stages on (ejecta at 4 R) | ms/crater (loop) | stage increment [ms/crater] |", "|---|---|---|"]
    from ctem.config import DegradationConfig, EjectaConfig

    base = config(rows, 4.0)
    variants = {"form + tagging": base.replace(ejecta=EjectaConfig(enabled=False),
                                               degradation=DegradationConfig(slope_collapse=False)),
                "+ ejecta": base.replace(ejecta=EjectaConfig(truncation_radii=4.0, blanketing=False),
                                         degradation=DegradationConfig(slope_collapse=False)),
                "+ blanketing diffusion": base.replace(degradation=DegradationConfig(slope_collapse=False)),
                "+ slope collapse (all)": base}
    print("\n| stages on (ejecta at 4 R) | ms/crater (loop) | stage increment [ms/crater] |")
    print("|---|---|---|")
    prev = 0.0
    increments = {}
    for label, c in variants.items():
        ms = 1e3 * simulate(c).timings_s["form_tag"] / len(rows)
        print(f"| {label} | {ms:.2f} | {ms - prev:+.2f} |")
        lines.append(f"| {label} | {ms:.2f} | {ms - prev:+.2f} |")
        increments[label] = ms - prev
        prev = ms
    top = max(increments, key=increments.get)
    lines += ["", f"The largest increment on this list is '{top.lstrip('+ ')}' ({increments[top]:.2f} ms of "
              f"{prev:.2f} ms per crater). Every fresh bowl is steeper than the critical slope near its rim "
              "(the parabola's rim slope 2d/R = 0.76 > 0.7), so slope collapse works on every crater of more "
              "than about 20 px (`ctem/_kernels/collapse.py` says how many passes it needs).", ""]
    if a.append:
        write_peer_section(a.append, ours="\n".join(lines) + "\n")
    return 0


def write_peer_section(path, ours=None, same_run=None):
    """Write the peer section of `path`: `ours` (the ``## `` title and our tables) and/or
    `same_run` (the ``### `` part with Cratermaker measured in the same run); the part not
    given is kept from the file, and so are all other sections."""
    from bench_runs import replace_sections

    doc = Path(path).read_text() if Path(path).exists() else ""
    old = next(("## " + c for c in ("\n" + doc).split("\n## ")[1:] if c.startswith("Side by side with the peer")), "")
    old_ours, _, old_same = old.partition(SAME_RUN_TITLE)
    ours = (ours if ours is not None else old_ours).rstrip("\n")
    same_run = same_run if same_run is not None else (SAME_RUN_TITLE + old_same if old_same else "")
    if not ours:
        ours = "## Side by side with the peer (Cratermaker) on ../shared/bench/peer-2000-craters.csv"
    replace_sections(path, ours + "\n\n" + same_run.rstrip("\n") + "\n" if same_run else ours + "\n")


def ours_child(csv, num, inner=3):
    """Our side of a same-run round (in its own process): ejecta at 4 R, prints ``RESULT {json}``.

    After numba's cached kernels are loaded (5 craters), one untimed run of the whole list
    (``first_run``) is made, then `inner` timed runs give the medians reported, each run's
    result dropped before the next. Measured on the 2-core virtual machine (first 200
    craters): a first touch of fresh memory costs 1.5-10 us a 4 KiB page there (the machine's
    kernel reclaims idle memory, `kdamond`). Until 2026-12-23 the 10 tag layers (130 MB on
    1000^2) were first touched inside the loop, which made a run's loop 2-3x slower on fresh
    memory; they are now written at set-up (``ctem.tags.TagLayers.empty``). The first run of a
    process still loads the wave kernel from numba's cache inside its loop (the 5-crater
    warm-up runs on one core) and maps its per-run arrays afresh. So ``first_run`` is near
    what one run in a fresh process costs; the medians are the cost per crater once the
    kernels and grids are in place, as the peer's figure is after its grid set-up.
    """
    import pandas as pd

    from ctem import tally
    from ctem.run import simulate

    t = pd.read_csv(csv)
    rows = list(zip(t["x_px"], t["y_px"], t["d_px"]))[:num]
    n = len(rows)
    simulate(config(rows[:5], 4.0))  # compile / load the numba cache

    def one_run():
        w, c = time.perf_counter(), time.process_time()
        res = simulate(config(rows, 4.0))
        return res, {"loop": 1e3 * res.timings_s["form_tag"] / n, "wall": 1e3 * (time.perf_counter() - w) / n,
                     "cpu": 1e3 * (time.process_time() - c) / n}

    res, first = one_run()
    runs = []
    for _ in range(max(1, int(inner))):
        del res  # its grids' memory is reused by the next run
        res, timing = one_run()
        runs.append(timing)
    w, c = time.perf_counter(), time.process_time()
    again = tally.tally(res.state.layers, res.state.surface.elevation_m, mode="measure")
    tally_wall_s, tally_cpu_s = time.perf_counter() - w, time.process_time() - c

    def median(key):
        return statistics.median(r[key] for r in runs)

    out = {"engine": "ctem", "num_craters": n, "ms_per_crater_loop": median("loop"),
           "timings_s": res.timings_s, "inner_runs": runs, "first_run": first,
           "ms_per_crater_run": {"wall": median("wall"), "cpu": median("cpu")},
           "one_tally_s": {"wall": tally_wall_s, "cpu": tally_cpu_s}, "num_countable": int(again.countable.sum()),
           "peak_rss_mb": resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024.0}
    print("RESULT " + json.dumps(out), flush=True)
    return 0


def run_child(cmd, log_path):
    """Run `cmd` in its own process; its ``RESULT`` dict with the child's own rusage
    (``os.wait4``: peak resident set, CPU seconds) and wall seconds added."""
    with tempfile.TemporaryFile("w+") as out, open(log_path, "a") as err:
        err.write(f"\n$ {' '.join(map(str, cmd))}\n")
        err.flush()
        t0 = time.perf_counter()
        proc = subprocess.Popen(cmd, cwd=ROOT, stdout=out, stderr=err, env={**os.environ, "PYTHONPATH": str(ROOT)})
        _, status, usage = os.wait4(proc.pid, 0)
        proc.returncode = os.waitstatus_to_exitcode(status)
        wall_s = time.perf_counter() - t0
        out.seek(0)
        text = out.read()
    for line in text.splitlines():
        if line.startswith("RESULT "):
            r = json.loads(line[7:])
            r["process"] = {"wall_s": wall_s, "cpu_s": usage.ru_utime + usage.ru_stime,
                            "peak_rss_mb": usage.ru_maxrss / 1024.0}
            return r
    raise SystemExit(f"{cmd[1]} exited {proc.returncode} without a result; its output is in {log_path}")


def same_run(a):
    """``--peer-python``: alternate ours and the peer on the same list; print and write the table."""
    from bench_runs import machine

    if a.repeat < 1 or (a.num is not None and a.num < 2):
        raise SystemExit("bench_peer: --repeat must be >= 1 and --num >= 2")
    log = Path(tempfile.gettempdir()) / "ctem-bench-peer.log"
    ours_cmd = [sys.executable, __file__, "--child", "ours", "--csv", a.csv, "--inner", str(a.inner)] + (
        ["--num", str(a.num)] if a.num else [])
    peer_cmd = [a.peer_python, str(PEER_SCRIPT), "--csv", a.csv, "--truncation", "4", "--simdir", a.peer_simdir] + (
        ["--num", str(a.num)] if a.num else [])
    measured = {"machine": machine(), "rounds": []}
    print(f"machine: {measured['machine']}\nchildren's output: {log}")
    for k in range(a.repeat):
        order = (("ours", ours_cmd), ("peer", peer_cmd)) if k % 2 == 0 else (("peer", peer_cmd), ("ours", ours_cmd))
        got = {"first": order[0][0]}
        for name, cmd in order:
            measured.setdefault("load_1min", []).append(os.getloadavg()[0])
            got[name] = run_child(cmd, log)
            print(f"round {k + 1}: {name} done in {got[name]['process']['wall_s']:.0f} s", flush=True)
        measured["rounds"].append(got)
    measured["load_1min"].append(os.getloadavg()[0])
    json_path = Path(a.json or Path(tempfile.gettempdir()) / "ctem-bench-peer.json")
    json_path.write_text(json.dumps(measured, indent=1))
    print(f"measurements: {json_path}")
    return render_same_run(measured, a.append)


def render_same_run(measured, append=None):
    """Print the same-run table of `measured` (``{"machine", "rounds": [{"first", "ours",
    "peer"}]}``, as ``--json`` writes it) and write it into `append`'s peer section."""
    rows, ratios = [], []
    rounds = measured["rounds"]
    for k, r in enumerate(rounds, 1):
        o, q = r["ours"], r["peer"]
        ratio = q["ms_per_crater"]["wall"] / o["ms_per_crater_loop"]
        ratio_run = q["ms_per_crater"]["wall"] / o["ms_per_crater_run"]["wall"]
        ratio_cpu = q["ms_per_crater"]["cpu"] / o["ms_per_crater_run"]["cpu"]
        ratios.append((ratio, ratio_run, ratio_cpu))
        cold = o.get("first_run", {}).get("loop")
        rows.append(f"| {k} ({r['first']} first) | {o['ms_per_crater_loop']:.2f} | "
                    f"{'-' if cold is None else f'{cold:.2f}'} | "
                    f"{o['ms_per_crater_run']['wall']:.1f} / {o['ms_per_crater_run']['cpu']:.1f} | "
                    f"{q['ms_per_crater']['wall']:.0f} / {q['ms_per_crater']['cpu']:.0f} | "
                    f"{q['ms_per_crater_incl_tallies']['wall']:.0f} / {q['ms_per_crater_incl_tallies']['cpu']:.0f} | "
                    f"**{ratio:.0f}x** | {ratio_run:.0f}x / {ratio_cpu:.0f}x | "
                    f"{o['one_tally_s']['wall']:.2f} / {q['one_tally_s']['wall']:.1f} | "
                    f"{q['setup_s']['wall']:.0f} ({'reloaded' if q['grid_reused'] else 'built'}) | "
                    f"{q['warmup_first_crater_s']['wall']:.0f} / {q['warmup_first_crater_s']['cpu']:.0f} | "
                    f"{o['process']['peak_rss_mb']:.0f} / {q['process']['peak_rss_mb']:.0f} |")
    med = [statistics.median(x[i] for x in ratios) for i in range(3)]
    loop_share = statistics.median(100 * r["ours"]["ms_per_crater_loop"] / r["ours"]["ms_per_crater_run"]["wall"]
                                   for r in rounds)
    loads = measured.get("load_1min")
    load = f"1-minute load average {min(loads):.0f}-{max(loads):.0f}" if loads else "load not recorded"
    if loads and max(loads) < 2:
        load_text = f"The machine was otherwise quiet ({load}): wall and CPU times agree."
    else:
        load_text = (f"The machine's cores were shared with other work ({load}), so wall times are upper bounds, "
                     "up to several times the CPU times; both sides ran under the same load.")
    q0 = rounds[0]["peer"]
    n = q0["num_craters"]
    k_inner = len(rounds[0]["ours"].get("inner_runs", [None]))
    inner_text = (f"each figure is the median of {k_inner} runs in a row after one untimed run of the list, "
                  "whose loop figure is the column 'first run': the first run of a process also loads the "
                  "wave kernel from numba's cache inside its loop and maps its arrays afresh, later runs reuse "
                  "them (`ours_child`)." if "first_run" in rounds[0]["ours"] else
                  "one run after 5 craters of warm-up.")
    lines = [SAME_RUN_TITLE + f" (first {n} craters, ejecta cut at 4 R, {len(rounds)} rounds)", "",
             f"Machine: {measured['machine']}. Generated by `benchmarks/bench_peer.py --peer-python PATH --num {n} "
             f"--repeat {len(rounds)}`: each round runs our engine and Cratermaker {q0['version']} (Python "
             f"{q0['python']}, `benchmarks/peer_cratermaker.py`; hireslocal surface of {q0['n_face']} faces, "
             f"{q0['n_face_local']} of them 1 m inside the patch; basicmoon morphology, ejecta_truncation 4, "
             "counting on) one after the other, each in its own process, the first to go alternating. Ours: the "
             f"compiled loop ('loop', wall) and the whole run ('run': config check, scaling, ejecta tables, final "
             f"tally; wall / CPU) over all {n} craters, numba compilation excluded; " + inner_text
             + " Peer: one Simulation.emplace() "
             f"of craters 2-{n}, the tallies it runs inside timed apart ('excl. tallies') or not (wall / CPU); "
             "crater 1 is emplaced on its own before, as the warm-up ('first crater'). Ratios: peer excl. "
             "tallies over ours. Peak memory: each process's maximum resident set (os.wait4). " + load_text, "",
             "| round | ours ms/crater, loop | ours, loop, first run "
             "| ours ms/crater, run (wall / CPU) | peer ms/crater excl. tallies "
             "(wall / CPU) | peer ms/crater incl. tallies (wall / CPU) | ratio vs our loop (wall) | ratio vs our "
             "run (wall / CPU) | one tally, ours / peer [s] | peer grid set-up [s] | peer first crater (wall / "
             "CPU) [s] | peak, ours / peer [MB] |",
             "|" + "---|" * 12] + rows + [
             "", f"Median ratio over {len(rounds)} rounds: **{med[0]:.0f}x** per crater against our compiled loop; "
             f"{med[1]:.0f}x against our whole run ({med[2]:.0f}x in CPU time), of which our loop is only "
             f"{loop_share:.0f}% at {n} craters: the rest is the run's fixed cost. Tallies: the peer observes {q0['num_observed']} craters "
             f"after {n}, ours counts {rounds[0]['ours']['num_countable']} countable.", ""]
    print("\n".join(lines))
    if append:
        write_peer_section(append, same_run="\n".join(lines))
    return 0

if __name__ == "__main__":
    sys.exit(main())
