"""CTEM: the cratered-terrain engine of the crater-count calibration toolkit.

Import order inside the package (a module imports only from modules to its left):
``errors, _numba, catalog, config, surface, io, hillshade -> production, scaling -> morphology,
ejecta -> degradation -> tags, countability, tally -> run -> sandbox, rplot, demo``;
``commands/*`` and ``cli`` sit on top. ``import ctem`` is light: it imports no
numba kernels, matplotlib, napari or Qt.
"""

__version__ = "0.1.0"

__all__ = ["__version__"]
