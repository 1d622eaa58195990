"""Sweeps of runs over seeds and parameter grids, on Dask (``handeye sweep``)."""
