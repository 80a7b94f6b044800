"""Vectorised CDR encoders for the node's messages (no per-sample rclpy objects)."""
