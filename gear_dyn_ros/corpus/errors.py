"""The corpus room's error root: a design or a corpus folder that cannot be used.

A ValueError, so every executable's one-line exit-2 convention (cli/common.py) covers it.
"""


class CorpusError(ValueError):
    """``file:line: reason`` of a design, or what is wrong with a corpus folder."""
