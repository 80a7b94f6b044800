"""Figures (matplotlib, Agg): the paper's dimensionless plots and the compact-recording figure."""
