"""Stimulus sets: parameter sweeps built on Dask, with a manifest."""
