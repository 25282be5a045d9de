"""The lunar highlands study of MRF15 Sec. 3 (``ctem study``): configs, the impact sequence
and its replay, the terrain-free basin statistics, the Dask driver and the results."""
