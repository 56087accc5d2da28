"""Parameter sweeps: the sweep definition, distributions, and the Dask driver."""
