"""MCAP recording (rosbag2 ros2 profile), reading, recovery and replay of gear_dyn runs.

* :class:`writer.McapRecorder` - in-process sink writing the node's published CDR bytes.
* :class:`node_control.RecordingControl` - the node's record_* parameters and services.
* :class:`reader.RunReader` - typed messages and numpy arrays from a recording.
* :func:`recover.recover` - rewrite a truncated file into a complete, indexed one.
* :mod:`replay_node` - ``ros2 run gear_dyn_ros replay FILE.mcap``.

Submodules import rclpy lazily so the reader works in analysis-only environments.
"""
