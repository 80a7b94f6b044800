"""The analysis room's one error root.

``AnalysisError`` is a ``ValueError``: the CLIs and tests caught ``ValueError`` from the analysis
before there was a root, so the behaviour of every caller stays the same.  The exploration tools
(sweeps, atlases, tiles) subclass it as
:class:`~gear_dyn_ros.analysis.explore.errors.ExploreError`.
"""


class AnalysisError(ValueError):
    """An input the analysis cannot use (one line for the user)."""
