"""Benchmark: healthy lanes against the lane kernel of a baseline revision, and faulty lanes.

Healthy lanes must not pay for the fault terms and readings: the same L healthy trajectories
(omega_h spread over [0.2, 2.3], settled first) are advanced by ``lanes.advance`` of this
checkout and of a baseline revision (``git archive`` of its ``gear_dyn_ros`` into a temporary
folder, its own numba cache), each in its own process, alternating, ``--rounds`` times; each
process keeps the best of ``--repeat`` timings (CPU time, process_time: other load only ever
adds). The ratio of the two bests is printed, and the end states' SHA-256 of both (healthy
lanes bit-identical to the baseline). Faulty lanes (a crack, pitting, run-out per lane) are
timed against the scalar kernel on the same sets, in this checkout, and checked bit-identical.

    eval "$(./run env)"; python bench/bench_lane_faults.py [--baseline REV] [--lanes 64]
        [--periods 40] [--repeat 3] [--rounds 3]
"""

import argparse
import hashlib
import json
import os
import subprocess
import sys
import tempfile
import time

import numpy as np

from machine import cpu_model

HERE = os.path.dirname(os.path.abspath(__file__))
ROOT = os.path.dirname(HERE)


def _healthy(L):
    from gear_dyn_ros.model import GearParams
    return [GearParams(omega_h=float(w)) for w in np.linspace(0.2, 2.3, L)]


def _faulty(L):
    from gear_dyn_ros.model import GearParams
    kinds = (dict(pinion_fault_severity=0.3), dict(gear_fault_severity=0.5, gear_fault_tooth=7),
             dict(pinion_pitting_amplitude=3e-6), dict(gear_runout=2e-5))
    return [GearParams(omega_h=float(w), **kinds[k % len(kinds)])
            for k, w in enumerate(np.linspace(0.2, 2.3, L))]


def _lane_inputs(plist, y0, n):
    from gear_dyn_ros.model import lanes
    from gear_dyn_ros.model.derived import derive, pack
    P = np.stack([pack(p) for p in plist])
    h = np.array([derive(p).step for p in plist])
    return (lanes.new_carry(y0), P, lanes.LaneRun(h, n, False, False, 1e3),
            lanes.new_outputs(len(plist), n // 100 + 4))


def _lane_run(inputs):
    from gear_dyn_ros.model import lanes
    carry, P, run, out = inputs
    lanes.advance(carry, P, run, out)
    return carry.y.T.copy()


def _scalar_run(plist, y0, n):
    from gear_dyn_ros.model import kernel
    from gear_dyn_ros.model.derived import derive, pack
    from gear_dyn_ros.model.layout import EVENT_ROW, N_COUNTS, N_STATE, PHI, ROW
    inputs = [(kernel.Carry(y.copy(), np.zeros(N_STATE),
                            np.array([np.cos(y[PHI]), np.sin(y[PHI]), 0.0]), np.zeros(1)),
               kernel.Outputs(np.empty((1, ROW)), np.empty((n // 100 + 4, ROW)),
                              np.empty((1, EVENT_ROW)), np.zeros(N_COUNTS, dtype=np.int64)),
               pack(p), kernel.Run(derive(p).step, n, 0.0, 0.0, False, 1e3))
              for p, y in zip(plist, y0)]
    t0 = time.process_time()
    for carry, out, packed, run in inputs:
        kernel.integrate(carry, packed, run, out)
    return time.process_time() - t0, np.stack([c.y for c, _, _, _ in inputs])


def _settled(plist, periods=300):
    from gear_dyn_ros.model.derived import static_equilibrium
    y0 = np.stack([static_equilibrium(p) for p in plist])
    return _lane_run(_lane_inputs(plist, y0, periods * plist[0].steps_per_period))


def worker(L: int, periods: int, repeat: int) -> None:
    """One process: best CPU time of the healthy lanes (JSON on stdout)."""
    import numba
    numba.set_num_threads(1)
    plist = _healthy(L)
    y0 = _settled(plist)
    n = periods * plist[0].steps_per_period
    best, end = np.inf, None
    for _ in range(repeat):
        inputs = _lane_inputs(plist, y0, n)
        t0 = time.process_time()
        end = _lane_run(inputs)
        best = min(best, time.process_time() - t0)
    print(json.dumps({'seconds': best, 'steps': L * n,
                      'sha256': hashlib.sha256(end.tobytes()).hexdigest()}))


def _run_worker(pythonpath, args):
    env = dict(os.environ, PYTHONPATH=pythonpath + os.pathsep + HERE)
    out = subprocess.run([sys.executable, os.path.abspath(__file__), '--worker', '--lanes',
                          str(args.lanes), '--periods', str(args.periods), '--repeat',
                          str(args.repeat)], env=env, capture_output=True, text=True,
                         check=True, cwd=tempfile.gettempdir())
    return json.loads(out.stdout.strip().splitlines()[-1])


def _faulty_report(args):
    import numba
    numba.set_num_threads(1)
    plist = _faulty(args.lanes)
    y0 = _settled(plist)
    n = args.periods * plist[0].steps_per_period
    t_s = t_l = np.inf
    same = True
    for _ in range(args.repeat):
        ts, ys = _scalar_run(plist, y0, n)
        t_s = min(t_s, ts)
        inputs = _lane_inputs(plist, y0, n)
        t0 = time.process_time()
        yl = _lane_run(inputs)
        t_l = min(t_l, time.process_time() - t0)
        same &= np.array_equal(ys, yl)
    steps = args.lanes * n
    print(f'faulty L = {args.lanes}: scalar {steps / t_s / 1e6:.2f} M traj-steps/s, lanes '
          f'{steps / t_l / 1e6:.2f} M traj-steps/s, ratio {t_s / t_l:.2f}x, bit-identical: '
          f'{same}')


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument('--baseline', default='13c70a3^', help='git revision (default 13c70a3^)')
    ap.add_argument('--lanes', type=int, default=64)
    ap.add_argument('--periods', type=int, default=40)
    ap.add_argument('--repeat', type=int, default=3)
    ap.add_argument('--rounds', type=int, default=3)
    ap.add_argument('--worker', action='store_true', help=argparse.SUPPRESS)
    args = ap.parse_args()
    if args.worker:
        worker(args.lanes, args.periods, args.repeat)
        return
    import gear_dyn_ros
    current = os.path.dirname(os.path.dirname(os.path.abspath(gear_dyn_ros.__file__)))
    print(f'CPU: {cpu_model()}; {time.strftime("%F %T")}; load average '
          f'{os.getloadavg()[0]:.2f}; L = {args.lanes}, {args.periods} periods, best of '
          f'{args.repeat} per process, {args.rounds} rounds; baseline {args.baseline}')
    with tempfile.TemporaryDirectory() as tmp:
        archive = subprocess.run(['git', '-C', ROOT, 'archive', args.baseline, 'gear_dyn_ros'],
                                 capture_output=True, check=True).stdout
        subprocess.run(['tar', '-x', '-C', tmp], input=archive, check=True)
        _run_worker(tmp, args)                  # compile both caches before timing
        _run_worker(current, args)
        base, new = [], []
        for _ in range(args.rounds):
            base.append(_run_worker(tmp, args))
            new.append(_run_worker(current, args))
    tb = min(r['seconds'] for r in base)
    tn = min(r['seconds'] for r in new)
    steps = new[0]['steps']
    same = len({r['sha256'] for r in base + new}) == 1
    print(f'healthy L = {args.lanes}: baseline {steps / tb / 1e6:.2f} M traj-steps/s, this '
          f'checkout {steps / tn / 1e6:.2f} M traj-steps/s, time ratio (this / baseline) '
          f'{tn / tb:.3f}, bit-identical end states: {same}')
    _faulty_report(args)


if __name__ == '__main__':
    main()
