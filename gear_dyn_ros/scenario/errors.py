"""The scenario room's one error root.

Why its own module: the YAML reader, the builder and the node's driver all raise it, and every
caller (the node's parameter callback, the offline CLIs) turns it into one line.
"""


class ScenarioError(ValueError):
    """A bad scenario file: the message starts with ``file:line:``."""
