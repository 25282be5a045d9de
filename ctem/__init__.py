"""CTEM: the cratered-terrain engine of the crater-count calibration toolkit.

From Python (the names below are loaded from :mod:`ctem.api` on first use, so that
``import ctem`` stays light: no numba kernels, matplotlib, napari or Qt)::

    import ctem
    run = ctem.simulate(ctem.sandbox_config("mare-nostrum", 200), out_dir="runs/mn")
    run.dem, run.truth, run.countable, run.rplot()
    ctem.open_run("runs/mn")

``simulate``, ``open_run``, ``load_config``, ``SimulationConfig``, ``CountabilityConfig``, ``sandbox_config``,
``sinus_medii_config``, ``package``, ``match``, ``fit``, ``RunResult``.

Import order inside the package (a module imports only from modules to its left):
``errors, _numba, portable, catalog, config, surface, io, hillshade -> production, scaling ->
morphology, ejecta -> degradation -> tags, countability, tally -> run -> sandbox, rplot,
packaging -> api``; ``commands/*`` and ``cli`` sit on top.
"""

__version__ = "0.1.0"

#: The public names and the module that holds each (imported on first use).
_PUBLIC = {
    "simulate": "ctem.api", "open_run": "ctem.api", "package": "ctem.api", "match": "ctem.api",
    "fit": "ctem.api", "load_config": "ctem.api", "SimulationConfig": "ctem.api",
    "sandbox_config": "ctem.api", "CountabilityConfig": "ctem.api", "sinus_medii_config": "ctem.api", "RunResult": "ctem.api",
}


def __getattr__(name):
    """Load a public name from its module on first use (PEP 562)."""
    if name in _PUBLIC:
        import importlib

        value = getattr(importlib.import_module(_PUBLIC[name]), name)
        globals()[name] = value
        return value
    raise AttributeError(f"module 'ctem' has no attribute {name!r}")


def __dir__():
    return sorted([*globals(), *_PUBLIC])


__all__ = ["__version__", *_PUBLIC]
