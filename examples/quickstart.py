# %% [markdown]
# # Quickstart: the whole loop from Python
#
# Simulate a small Gault-style sandbox, look at its DEM and its true craters, make the
# counting package a person would count, count it with the image counter (which sees
# only the DEM), match the marks to the truth, fit the countability curves, and run the
# engine again with the fitted file. Every step uses the public API (`ctem`, and the
# image counter of `calibration.synthetic`). Run it as a script
# (`.venv/bin/python examples/quickstart.py [OUT_DIR]`) or cell by cell in a notebook;
# it takes about a minute on 2 cores.

# %%
import sys
import tempfile
from pathlib import Path

import ctem
from calibration.synthetic import count_package

out = Path(sys.argv[1]) if len(sys.argv) > 1 else Path(tempfile.mkdtemp(prefix="ctem-quickstart-"))

# %% [markdown]
# ## 1. A sandbox surface
# Mare Nostrum (Gault's 16:1 step population) on 300^2 pixels of 1.25 mm, in
# `mode = "measure"`: tallies only measure, so every crater stays in the truth.

# %%
cfg = ctem.sandbox_config("mare-nostrum", 300, seed=11, pixel_size_m=1.25e-3)
run = ctem.simulate(cfg, out / "run")
print(run)
dem = run.dem                               # xarray.DataArray, metres
print(dem.dims, dem.attrs["pixel_size_m"], float(dem.min()), float(dem.max()))
print(run.truth[["x_m", "y_m", "diameter_m", "r_d", "r_sigma", "countable"]].head())
print(run.rplot().tail(3))                  # the R-plot of the countable craters

# %% [markdown]
# ## 2. The same run, read back from its folder

# %%
again = ctem.open_run(out / "run")
assert len(again.truth) == len(run.truth) and again.dem.shape == run.dem.shape

# %% [markdown]
# ## 3. Count it blind: the package holds the DEM and no truth

# %%
pkg = ctem.package(run, out / "package")
marks = count_package(pkg, out / "counts-image-counter.csv")
print(f"{len(marks)} marks")

# %% [markdown]
# ## 4. Match the marks to the truth and fit the countability curves
# The image counter marks craters of 16 px and larger, so only those are in the
# counted population.

# %%
smallest_m = 16 * cfg.surface.pixel_size_m
matches = ctem.match(run, out / "counts-image-counter.csv", min_diameter_m=smallest_m)
fit = ctem.fit(matches, out / "countability.toml", num_bootstrap=20, seed=1)
print(fit.params)

# %% [markdown]
# ## 5. Close the loop: the engine erases what the fitted curves call uncountable

# %%
remove = cfg.replace(countability=ctem.CountabilityConfig(mode="remove"))
removed = ctem.simulate(remove, out / "run-fitted", countability=out / "countability.toml")
print(f"countable with the fitted curves: {len(removed.countable)} of {len(removed.truth)}")
