"""Monte Carlo campaigns: specs, the runner (local or Dask) and the report."""
