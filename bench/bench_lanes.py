"""Benchmark: lane-batched kernel vs scalar kernel, trajectory-steps per second per core.

Full model, section points on, splitting on, events off (as in sweeps): the same L
trajectories (omega_h spread over [0.2, 2.3], the range of Fig. 2(a)) advanced by the scalar
``kernel.integrate`` one after the other, and by ``lanes.advance`` all at once, on one thread.
The ratio is measured in this run; CPU time (process_time) makes it robust to other load,
and each side is timed ``--repeat`` times, alternating, keeping the best (the timeit rule: on
a shared machine other work only ever adds time).
Inputs and output buffers are made before the clocks start (the lanes' section buffers are
NaN-filled, which once cost them 20 % at 256 lanes).  Also checks that both give the same end
states bit for bit.

    eval "$(./run env)"; python bench/bench_lanes.py [--lanes 8 16 32 64 128] [--periods 40]
        [--settle 300] [--repeat 3]
"""

import argparse
import os
import time

import numba
import numpy as np

from gear_dyn_ros.model import GearParams, kernel, lanes
from gear_dyn_ros.model.derived import derive, pack, static_equilibrium
from gear_dyn_ros.model.layout import EVENT_ROW, N_COUNTS, N_STATE, PHI, ROW
from machine import cpu_model


def scalar_inputs(plist, y0, n):
    """Per trajectory: carry, outputs (room for its section points) and run, made untimed."""
    cap = n // 100 + 4              # section points: one per mesh period (>= 100 steps)
    return [(kernel.Carry(y.copy(), np.zeros(N_STATE),
                          np.array([np.cos(y[PHI]), np.sin(y[PHI]), 0.0]), np.zeros(1)),
             kernel.Outputs(np.empty((1, ROW)), np.empty((cap, ROW)), np.empty((1, EVENT_ROW)),
                            np.zeros(N_COUNTS, dtype=np.int64)),
             pack(p), kernel.Run(derive(p).step, n, 0.0, 0.0, False, 1e3))
            for p, y in zip(plist, y0)]


def scalar_run(inputs):
    for carry, out, packed, run in inputs:
        kernel.integrate(carry, packed, run, out)
    return np.stack([c.y for c, _, _, _ in inputs])


def lane_inputs(plist, y0, n):
    """Carry, packed parameters, run and outputs of all lanes, made untimed."""
    P = np.stack([pack(p) for p in plist])
    h = np.array([derive(p).step for p in plist])
    return (lanes.new_carry(y0), P, lanes.LaneRun(h, n, False, False, 1e3),
            lanes.new_outputs(len(plist), n // 100 + 4))


def lane_run(inputs):
    carry, P, run, out = inputs
    lanes.advance(carry, P, run, out)
    return carry.y.T.copy()


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument('--lanes', type=int, nargs='+', default=[8, 16, 32, 64, 128])
    ap.add_argument('--periods', type=int, default=40)
    ap.add_argument('--settle', type=int, default=0, metavar='P',
                    help='first run every trajectory P mesh periods untimed (300: the Fig. '
                    '2(a) operating points, as a sweep point after its transient)')
    ap.add_argument('--repeat', type=int, default=3, metavar='N',
                    help='time each side N times, alternating, and keep the best')
    args = ap.parse_args()
    numba.set_num_threads(1)
    print(f'CPU: {cpu_model()}; numba {numba.__version__}; one thread; {time.strftime("%F %T")}'
          f'; load average {os.getloadavg()[0]:.2f}; settle {args.settle} periods; best of '
          f'{args.repeat}')
    base = GearParams()
    plist0 = [base.with_changes(omega_h=w) for w in (0.5, 1.0)]
    y0 = np.stack([static_equilibrium(p) for p in plist0])
    scalar_run(scalar_inputs(plist0, y0, 300))      # compile / load caches
    lane_run(lane_inputs(plist0, y0, 300))
    n = args.periods * base.steps_per_period
    for L in args.lanes:
        plist = [base.with_changes(omega_h=float(w)) for w in np.linspace(0.2, 2.3, L)]
        y0 = np.stack([static_equilibrium(p) for p in plist])
        if args.settle:
            y0 = lane_run(lane_inputs(plist, y0, args.settle * base.steps_per_period))
        t_s = t_l = np.inf
        same = True
        for _ in range(max(1, args.repeat)):
            inputs = scalar_inputs(plist, y0, n)
            t0 = time.process_time()
            ys = scalar_run(inputs)
            t_s = min(t_s, time.process_time() - t0)
            inputs = lane_inputs(plist, y0, n)
            t0 = time.process_time()
            yl = lane_run(inputs)
            t_l = min(t_l, time.process_time() - t0)
            same &= np.array_equal(ys, yl)
        steps = L * n
        print(f'L = {L:4d}: scalar {steps / t_s / 1e6:6.2f} M traj-steps/s, lanes '
              f'{steps / t_l / 1e6:6.2f} M traj-steps/s per core, ratio {t_s / t_l:5.2f}x, '
              f'bit-identical end states: {same}')


if __name__ == '__main__':
    main()
