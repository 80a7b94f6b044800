"""Achieved real-time factor and CPU of the in-process node at several chunk durations.

A long ``chunk_duration`` must reach the requested factor whenever the default one does: the
pacing's timer period follows the chunk, and a tick that ends behind is followed at once.
Each setting runs a settling second, then ``--window`` wall seconds; the node's process CPU
time over the window is the cost.

    eval "$(./run env)" && python bench/bench_pacing.py [--rtf 1.0] [--chunks 0.01 0.3 1.0]
"""

from __future__ import annotations

import argparse
import os
import time

from machine import cpu_model
from ros_env import ros_on_loopback


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument('--rtf', type=float, default=1.0, help='requested real_time_factor')
    parser.add_argument('--chunks', type=float, nargs='+', default=[0.01, 0.3, 1.0],
                        help='chunk_duration values [s]')
    parser.add_argument('--window', type=float, default=6.0, help='wall seconds per setting')
    args = parser.parse_args()
    domain = ros_on_loopback()
    import rclpy
    from rclpy.parameter import Parameter
    from gear_dyn_ros.ros.node.sim_node import SimNode
    print(f'# {cpu_model()}, load {os.getloadavg()[0]:.2f}, ROS_DOMAIN_ID {domain}')
    rclpy.init(args=['bench_pacing', '--ros-args', '--log-level', 'warn'])
    node = SimNode(parameter_overrides=[Parameter('status_period', value=0.0),
                                        Parameter('real_time_factor', value=args.rtf)])
    for chunk in args.chunks:
        node.set_parameters([Parameter('chunk_duration', value=chunk)])
        for span in (1.0, args.window):         # the last span is the measurement
            w0, c0, s0 = time.monotonic(), time.process_time(), node.simulator.t
            resets = node.pacing.totals['lag_resets']
            while time.monotonic() < w0 + span:
                rclpy.spin_once(node, timeout_sec=0.01)
        wall = time.monotonic() - w0
        print(f'chunk_duration {chunk:g} s at real_time_factor {args.rtf:g}: achieved '
              f'{(node.simulator.t - s0) / wall:.3f}, {(time.process_time() - c0) / wall:.2f} '
              f'core, {node.pacing.totals["lag_resets"] - resets} lag resets', flush=True)
    print(f'# load {os.getloadavg()[0]:.2f} at the end')
    node.destroy_node()
    rclpy.shutdown()


if __name__ == '__main__':
    main()
