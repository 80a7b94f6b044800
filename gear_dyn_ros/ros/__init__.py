"""Everything that speaks ROS: the node, the Foxglove server, encoders, replay, parameters.

Thin adapters over the model: no physics here.
"""
