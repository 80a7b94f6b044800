"""CPU cost of driving the node with a scenario (and of its shaft stream), as ratios.

In-process SimNode at real_time_factor 0 integrating the same simulated span three ways: no
scenario (omega_h held), a ramp re-applied every 1 ms (run_up.yaml's update interval) and
every 10 ms.  Every scripted change is a set_parameters_atomically through the router plus a
/parameter_events message.  Prints CPU seconds per simulated second and the ratio to the
baseline of the same run (no wall-time assertions anywhere).

    python bench/bench_scenario_node.py [simulated seconds, default 0.5]
"""

from __future__ import annotations

import os
import sys
import tempfile
import time

import rclpy
from rclpy.parameter import Parameter

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
from machine import cpu_model  # noqa: E402

RAMP = """\
name: bench_ramp
duration: {d}
update_interval: {dt}
initial: {{omega_h: 0.9}}
timeline:
  omega_h:
    - {{t: 0.0, ramp_to: 1.1, over: {d}}}
"""


def run(span: float, scenario: str = '') -> float:
    from gear_dyn_ros.ros.node.sim_node import SimNode
    extra = [Parameter('scenario', value=scenario)] if scenario else \
        [Parameter('omega_h', value=1.0)]
    node = SimNode(parameter_overrides=[
        Parameter('real_time_factor', value=0.0), Parameter('stop_time', value=span),
        Parameter('status_period', value=0.0)] + extra)
    try:
        c0 = time.process_time()
        while node.simulator.t < span - 1e-9:
            rclpy.spin_once(node, timeout_sec=0.01)
        return time.process_time() - c0
    finally:
        node.destroy_node()


def main() -> None:
    span = float(sys.argv[1]) if len(sys.argv) > 1 else 0.5
    rclpy.init()
    print(f'CPU: {cpu_model()}; {span:g} s simulated per case, real_time_factor 0')
    with tempfile.TemporaryDirectory() as tmp:
        files = {}
        for dt in (0.001, 0.01):
            path = os.path.join(tmp, f'ramp_{dt:g}.yaml')
            with open(path, 'w', encoding='utf-8') as f:
                f.write(RAMP.format(d=span, dt=dt))
            files[dt] = path
        run(0.02)                                   # warm-up (kernel load)
        base = run(span)
        print(f'no scenario        {base / span:7.3f} CPU s per sim s   1.000')
        for dt, path in files.items():
            cpu = run(span, path)
            print(f'ramp every {dt * 1e3:4g} ms {cpu / span:7.3f} CPU s per sim s   '
                  f'{cpu / base:.3f}')
    rclpy.shutdown()


if __name__ == '__main__':
    main()
