"""End to end against the ground truth: the node grows a crack (config/scenarios/
crack_growth.yaml), records a compact file (DAQ + tacho pulses, what a monitoring system
would log), and the NVH analysis of each 0.5 s window is printed next to the true severity
read back from the recording's /parameter_events.

    python tools/crack_monitoring_demo.py [simulated seconds, default 5.5] [out folder]
"""

from __future__ import annotations

import os
import sys
import tempfile

import numpy as np


def main() -> int:
    from gear_dyn_ros.model import PARAM_NAMES
    if 'pinion_fault_severity' not in PARAM_NAMES:
        print('the fault model is not in this checkout', file=sys.stderr)
        return 2
    import rclpy
    from rclpy.parameter import Parameter
    from gear_dyn_ros.analysis.nvh import report as nvh
    from gear_dyn_ros.recording.reader import RunReader
    from gear_dyn_ros.ros.node.sim_node import SimNode
    span = float(sys.argv[1]) if len(sys.argv) > 1 else 5.5
    folder = sys.argv[2] if len(sys.argv) > 2 else tempfile.mkdtemp()
    path = os.path.join(folder, 'crack.mcap')
    rclpy.init()
    node = SimNode(parameter_overrides=[
        Parameter('real_time_factor', value=0.0), Parameter('status_period', value=0.0),
        Parameter('scenario', value='crack_growth.yaml'), Parameter('stop_time', value=span),
        Parameter('record_topics', value='compact'), Parameter('record_path', value=path)])
    try:
        while node.simulator.t < span - 1e-9:
            rclpy.spin_once(node, timeout_sec=0.01)
    finally:
        node.destroy_node()
        rclpy.shutdown()
    rec = nvh.from_recording(path)
    with RunReader(path) as run:
        truth = [(t, c['pinion_fault_severity']) for t, c in run.parameter_changes()
                 if 'pinion_fault_severity' in c]
    tt = np.array([0.0] + [t for t, _ in truth])
    tv = np.array([0.0] + [v for _, v in truth])
    print(f'{path}: {rec.signal_name}; angle from {rec.angle_source}')
    print('window [s]  severity  FM4    SLF      A(z-1)  A(z+1) [m/s^2]  |d| peak tooth')
    for a in np.arange(0.0, span - 0.49, 0.5):
        k = (rec.t >= a) & (rec.t < a + 0.5)
        part = nvh.NvhInput(t=rec.t[k], signal=rec.signal[k], pinion_angle=rec.pinion_angle[k],
                            gear_angle=rec.gear_angle[k], omega_h=rec.omega_h[k],
                            omega_n=rec.omega_n, source=path, angle_source=rec.angle_source)
        s = nvh.nvh_analysis(part)['shafts']['pinion']
        ind, sb = s['indicators'], s['order_spectrum']['mesh_sidebands']
        sev = float(tv[np.searchsorted(tt, a + 0.25, side='right') - 1])
        print(f'{a:4.1f}-{a + 0.5:4.1f}  {sev:8.3f}  {ind["fm4"]:5.2f}  '
              f'{ind["sideband_level_factor"]:.2e}  {sb[-1]:6.3g}  {sb[1]:6.3g}  '
              f'{s["difference_peak_tooth"]:8d}')
    return 0


if __name__ == '__main__':
    raise SystemExit(main())
