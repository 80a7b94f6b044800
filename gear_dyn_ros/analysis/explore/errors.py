"""The exploration tools' error root (sweeps, atlases, tiles on Dask)."""

from ..errors import AnalysisError


class ExploreError(AnalysisError):
    """A sweep or atlas that cannot run as asked: refused before any work starts where
    possible, or a cluster lost mid-run (one line for the user)."""
