"""The model room's one error root.

``ParameterError`` is a ``ValueError`` because every caller of the parameter checks (the node's
set-parameter callback, the offline tools, the tests) catches ``ValueError`` today; a CLI that
catches the root turns it into one line and exit 2.
"""


class ParameterError(ValueError):
    """A parameter value, name, override or parameter file the model cannot take."""
