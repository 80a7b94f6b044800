"""Parameter-space exploration on the lane kernel: sweeps, atlases, tiles on Dask, files."""
