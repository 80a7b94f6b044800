"""A plain rclpy reliable subscriber on ~/samples, as its own process (the test pauses it).

    python history_subscriber.py DEPTH

Prints 'ready' once matched (its reader matched with the node's writer, and a /diagnostics
report of the node received: the reverse match shown by a message, not a delay), then one
JSON line (blocks received and the first sample index of each, so the test can check that
nothing is missing or repeated) on SIGINT, or once told the number of blocks sent (a line on
stdin): after that many arrived and SETTLE_S more (a repeat would then show), or after
REPAIR_TIMEOUT_S without them (the missing ones stay missing).
"""

import json
import select
import signal
import sys
import time

from gear_dyn_ros import contract
from gear_dyn_ros.recording import cloud_decode
import rclpy
from rclpy.qos import HistoryPolicy, QoSProfile, ReliabilityPolicy
from diagnostic_msgs.msg import DiagnosticArray
from sensor_msgs.msg import PointCloud2

RATE = 51200.0
SETTLE_S = 0.5
REPAIR_TIMEOUT_S = 300.0        # an upper bound only: it reports as soon as all arrived


def main() -> None:
    depth = int(sys.argv[1])
    stop = []
    signal.signal(signal.SIGINT, lambda *a: stop.append(1))
    rclpy.init(signal_handler_options=rclpy.signals.SignalHandlerOptions.NO)
    node = rclpy.create_node('gear_dyn_history_subscriber')
    blocks, reports = [], []
    sub = node.create_subscription(
        PointCloud2, contract.absolute('samples'), blocks.append,
        QoSProfile(history=HistoryPolicy.KEEP_LAST, depth=depth,
                   reliability=ReliabilityPolicy.RELIABLE), raw=True)
    node.create_subscription(DiagnosticArray, '/diagnostics', reports.append, 10, raw=True)
    while (sub.get_publisher_count() < 1 or not reports) and not stop:
        rclpy.spin_once(node, timeout_sec=0.1)
    print('ready', flush=True)
    want, deadline = None, None
    while not stop:
        rclpy.spin_once(node, timeout_sec=0.05)
        if want is None and select.select([sys.stdin], [], [], 0.0)[0]:
            want = int(sys.stdin.readline())
            deadline = time.monotonic() + REPAIR_TIMEOUT_S
        if want is not None:
            if len(blocks) >= want:
                deadline = min(deadline, time.monotonic() + SETTLE_S)
            if time.monotonic() >= deadline:
                break
    first, count = [], []
    for data in blocks:
        t = cloud_decode.decode(data).columns()['t']
        first.append(int(round(float(t[0]) * RATE)) if len(t) else -1)
        count.append(int(len(t)))
    print(json.dumps({'blocks': len(blocks), 'first': first, 'count': count}), flush=True)
    node.destroy_node()
    rclpy.try_shutdown()


if __name__ == '__main__':
    main()
