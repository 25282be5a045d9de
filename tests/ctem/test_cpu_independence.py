"""A seed gives the same ``dem.tif`` and ``truth.csv`` whatever the CPU's features (issue 13).

One small run (lunar-mba speeds, isotropic angles, a target with strength, ejecta, remove
mode: every path of the run's data) is made twice in subprocesses: once as this machine
runs it, once with the CPU features switched off that numpy, the C library and numba
choose code by at run time:

* ``NPY_DISABLE_CPU_FEATURES``: numpy's dispatch groups that this CPU has (numpy 2.x:
  ``X86_V3``, ``X86_V4``, ``AVX512_ICL``, ``AVX512_SPR``; naming one the CPU lacks is an error);
* ``GLIBC_TUNABLES=glibc.cpu.hwcaps=-AVX2,-FMA,...``: glibc's libm then uses its plain
  SSE2 variants of ``exp``, ``log``, ``pow``, ``sin`` ... instead of the FMA ones;
* ``NUMBA_CPU_NAME=generic``: the kernels are compiled for a generic x86-64 (no AVX, no
  FMA), each configuration with its own ``NUMBA_CACHE_DIR``.

The files must be the same bytes, and the final float64 surface the same bits (``dem.tif``
is float32). Before issue 13 this seed gave a ``truth.csv`` that differed in one R_sigma.
The generic run compiles every kernel (1-3 min on a 2-core machine), hence ``slow``.
"""

import hashlib
import os
import platform
import subprocess
import sys

import numpy as np
import pytest

CONFIG = """\
[surface]
grid_size = 96
pixel_size_m = 3.6

[target]
preset = "dry-soil"

[impactors]
population = "power-law"
slope = 3.25
min_diameter_m = 0.3
max_diameter_m = 6.0
num_impacts = 8000
velocity = "lunar-mba"
angle = "isotropic"

[countability]
mode = "remove"

[run]
seed = 1
progress = false
"""


def _numpy_dispatch_groups():
    """numpy's dispatch targets that this CPU supports (those it may switch off)."""
    from numpy._core._multiarray_umath import __cpu_dispatch__, __cpu_features__  # noqa: PLC0415

    return [name for name in __cpu_dispatch__ if __cpu_features__.get(name, False)]


def _glibc_hwcaps_off():
    """``-AVX2,-FMA`` (and ``-AVX512F`` where present): glibc's libm variants chosen by these."""
    from numpy._core._multiarray_umath import __cpu_features__  # noqa: PLC0415

    caps = [name for name, feature in (("AVX2", "AVX2"), ("FMA", "FMA3"), ("AVX512F", "AVX512F"))
            if __cpu_features__.get(feature, False)]
    return ",".join("-" + c for c in caps)


RUN = """
import sys
import numpy as np
from ctem.config import load_config
from ctem.run import run_config
res = run_config(load_config(sys.argv[1]), sys.argv[2], progress=False)
np.save(sys.argv[2] + "/../" + sys.argv[3] + "-elevation.npy", res.elevation_m)
"""


def _run(tmp_path, name, extra_env, cache_dir=None):
    """Run CONFIG into ``tmp_path/name`` in a subprocess with `extra_env`; return the
    hashes of dem.tif and truth.csv and the float64 final surface (dem.tif is float32)."""
    cfg = tmp_path / "cfg.toml"
    cfg.write_text(CONFIG)
    out = tmp_path / name
    env = {k: v for k, v in os.environ.items() if not k.startswith(("NUMBA_CPU", "NPY_", "GLIBC_TUNABLES"))}
    env.update(extra_env)
    if cache_dir is not None:
        env["NUMBA_CACHE_DIR"] = str(cache_dir)
    proc = subprocess.run([sys.executable, "-c", RUN, str(cfg), str(out), name], env=env, capture_output=True,
                          text=True, timeout=3000)
    assert proc.returncode == 0, proc.stderr[-2000:]
    hashes = {f: hashlib.sha256((out / f).read_bytes()).hexdigest() for f in ("dem.tif", "truth.csv")}
    return hashes, out, np.load(tmp_path / f"{name}-elevation.npy")


@pytest.mark.slow
@pytest.mark.timeout(3600)  # the generic run compiles every kernel
@pytest.mark.skipif(platform.machine() not in ("x86_64", "AMD64"), reason="the switches are x86-64 ones")
def test_a_seed_gives_the_same_bytes_without_the_cpu_features(tmp_path):
    # the default run uses the suite's numba cache; the generic one compiles every kernel
    plain, plain_dir, z_plain = _run(tmp_path, "default", {})
    off = {"NUMBA_CPU_NAME": "generic", "GLIBC_TUNABLES": f"glibc.cpu.hwcaps={_glibc_hwcaps_off()}"}
    groups = _numpy_dispatch_groups()
    if groups:
        off["NPY_DISABLE_CPU_FEATURES"] = " ".join(groups)
    generic, generic_dir, z_generic = _run(tmp_path, "generic", off, cache_dir=tmp_path / "numba-generic")
    truth = np.genfromtxt(plain_dir / "truth.csv", delimiter=",", names=True)
    assert truth.size > 100  # the run formed and tallied craters
    assert generic["truth.csv"] == plain["truth.csv"]
    assert generic["dem.tif"] == plain["dem.tif"]
    assert z_plain.dtype == np.float64 and z_plain.tobytes() == z_generic.tobytes()
