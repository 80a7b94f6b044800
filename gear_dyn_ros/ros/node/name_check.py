"""A warning when another node in the ROS graph has this node's fully qualified name.

Why: DDS lets two nodes named ``/gear_dyn`` run side by side in one domain without an error,
and then nothing that addresses the node by name is unambiguous any more: ``ros2 param set``,
the parameter services, ``~/start_recording`` and ``~/stop_recording`` reach either (or both),
and the two streams interleave on the same topics.  Discovery takes a moment, so the graph is
read a few times shortly after start (steady clock) and the first duplicate seen is named in
one WARN; a node that starts later than that warns on its own side.
"""

from __future__ import annotations

from typing import Any

from rclpy.clock import Clock, ClockType

CHECK_PERIOD_S = 1.0
CHECKS = 10             # seconds after start during which the graph is read


class DuplicateNameCheck:
    """Reads ``get_node_names_and_namespaces()`` once a second for the first few seconds."""

    def __init__(self, node: Any) -> None:
        self._node = node
        self._left = CHECKS
        self.duplicates = 0              # other nodes seen with this name (0 = none so far)
        self._timer = node.create_timer(CHECK_PERIOD_S, self._check,
                                        clock=Clock(clock_type=ClockType.STEADY_TIME))

    def _check(self) -> None:
        node = self._node
        me = (node.get_name(), node.get_namespace())
        others = sum(1 for entry in node.get_node_names_and_namespaces()
                     if tuple(entry) == me) - 1
        self._left -= 1
        if others > 0:
            self.duplicates = others
            name = node.get_fully_qualified_name()
            node.get_logger().warn(
                f'{others} other node(s) in this ROS domain are also named {name}: parameter '
                'and recording services, record_path and the topics of the two cannot be told '
                'apart; give one another name (--ros-args -r __node:=<name>) or another '
                'ROS_DOMAIN_ID')
        if others > 0 or self._left <= 0:
            self.close()

    def close(self) -> None:
        """Stop reading the graph (idempotent; also runs on shutdown paths)."""
        timer, self._timer = self._timer, None
        if timer is not None:
            try:
                timer.cancel()
                self._node.destroy_timer(timer)
            except Exception:  # noqa: BLE001 - the context may already be shut down
                pass
