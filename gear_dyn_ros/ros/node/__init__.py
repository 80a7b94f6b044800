"""The ``gear_dyn`` node: a small :class:`~.sim_node.SimNode` composed of its parts."""
