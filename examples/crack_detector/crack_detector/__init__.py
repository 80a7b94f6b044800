"""crack_detector: a small condition monitor for gear_dyn_ros (an example to copy)."""
