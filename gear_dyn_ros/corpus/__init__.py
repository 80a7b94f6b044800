"""Labelled corpora: a YAML design expanded into runs, each run a compact MCAP with exact
ground truth, an index table and a README card; the runs spread over Dask as the atlas tiles."""
