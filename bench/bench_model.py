#!/usr/bin/env python3
"""Benchmark of the model core: kernel speed, and time-to-accuracy against scipy and numpy RK4.

Run: ``./run shell`` then ``python bench/bench_model.py`` (or ``--quick``).  Every number is
measured in this run; ratios are against the baselines measured here, never against constants.

1. RK4 steps per second of the numba kernel on the full model (one core).
2. Wall time to simulate 1000 mesh periods at omega_h = 1 with max |error of D| <= 1e-6 (at the
   1000 section points, against the kernel at 16384 steps/period, which agrees with DOP853 at
   rtol 1e-11 to ~1e-10, see test_model_numerics.py): kernel (smallest steps/period that
   reaches it), scipy RK45 and DOP853 (rtol tightened until they reach it), plain numpy RK4.
3. Real-time factor: simulated seconds per wall second at the node's defaults.
"""

import argparse
import math
import os
import sys
import time
from typing import Callable, Optional, Tuple

import numpy as np
from scipy.integrate import solve_ivp

sys.path.insert(0, os.path.join(os.path.dirname(os.path.abspath(__file__)), '..', 'test',
                                'model'))
from matrix_reference import MatrixModel  # noqa: E402

from gear_dyn_ros.model import GearParams, Simulator  # noqa: E402

TARGET = 1e-6


def timed(fn: Callable[[], np.ndarray]) -> Tuple[float, np.ndarray]:
    t0 = time.perf_counter()
    out = fn()
    return time.perf_counter() - t0, out


def kernel_sections(p: GearParams, steps: int, periods: int) -> np.ndarray:
    sim = Simulator(p.with_changes(steps_per_period=steps), sample_rate=0.0, events=False)
    return sim.advance_periods(periods + 0.5).poincare.coords[:periods, 6]


def scipy_sections(p: GearParams, method: str, rtol: float, periods: int) -> np.ndarray:
    y0 = Simulator(p).state[:14]
    taus = 2 * math.pi / p.omega_h * np.arange(1, periods + 1)
    sol = solve_ivp(MatrixModel(p), (0.0, taus[-1]), y0, method=method, rtol=rtol,
                    atol=rtol * 1e-2, t_eval=taus)
    return sol.y[6]


def numpy_rk4_sections(p: GearParams, steps: int, periods: int) -> np.ndarray:
    f = MatrixModel(p)
    y = Simulator(p).state[:14].copy()
    h = 2 * math.pi / (p.omega_h * steps)
    out = np.empty(periods)
    tau = 0.0
    for k in range(periods):
        for _ in range(steps):
            k1 = f(tau, y)
            k2 = f(tau + h / 2, y + h / 2 * k1)
            k3 = f(tau + h / 2, y + h / 2 * k2)
            k4 = f(tau + h, y + h * k3)
            y = y + h / 6 * (k1 + 2 * k2 + 2 * k3 + k4)
            tau += h
        out[k] = y[6]
    return out


def steps_per_second(p: GearParams, seconds: float) -> float:
    sim = Simulator(p, sample_rate=0.0, events=True)
    sim.advance(1e-3)                        # compile / load the cache outside the timing
    cpu = time.process_time()                # CPU time: robust to other load on the machine
    chunk = sim.advance(seconds)
    return chunk.steps / (time.process_time() - cpu)


def main(argv: Optional[list] = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument('--quick', action='store_true', help='fewer periods (smoke run)')
    args = parser.parse_args(argv)
    periods = 100 if args.quick else 1000
    slow_periods = 20 if args.quick else 100       # for the slow baselines, then scaled
    p = GearParams(omega_h=1.0)
    print(f'# bench_model  periods={periods}  target max|dD| <= {TARGET:g}')

    rate = steps_per_second(p, 0.5 if args.quick else 2.0)
    print(f'kernel RK4 steps/s (full model, events on, one core, CPU time): {rate:.3e}')

    ref = kernel_sections(p, 16384, periods)
    rows = []

    def err(d: np.ndarray) -> float:
        return float(np.max(np.abs(d - ref[:len(d)])))

    for steps in (32, 48, 64, 96, 128, 192, 256, 384, 512):
        kernel_sections(p, steps, 2)            # warm
        wall, d = timed(lambda: kernel_sections(p, steps, periods))
        if err(d) <= TARGET:
            rows.append(('numba kernel RK4', f'{steps} steps/period', wall, err(d), 1.0))
            kernel_steps = steps
            break
    kernel_wall = rows[0][2]

    for method, rtols in (('DOP853', (1e-7, 1e-8, 1e-9, 1e-10, 1e-11)),
                          ('RK45', (1e-7, 1e-8, 1e-9, 1e-10))):
        for rtol in rtols:
            n = periods if method == 'DOP853' else slow_periods
            wall, d = timed(lambda: scipy_sections(p, method, rtol, n))
            if err(d) <= TARGET:
                rows.append((f'scipy {method}', f'rtol={rtol:g}' + (
                    f' (timed {n} periods, scaled)' if n != periods else ''),
                    wall * periods / n, err(d), 1.0))
                break
        else:
            rows.append((f'scipy {method}', f'did not reach target by rtol={rtols[-1]:g}',
                         float('nan'), err(d), 1.0))

    n = max(2, slow_periods // 10)
    wall, d = timed(lambda: numpy_rk4_sections(p, kernel_steps, n))
    rows.append(('numpy RK4 (no kink splitting)', f'{kernel_steps} steps/period (timed {n} '
                 'periods, scaled)', wall * periods / n, err(d), 1.0))

    print(f'\n{"method":32s} {"setting":44s} {"wall [s]":>10s} {"max|dD|":>10s} '
          f'{"x kernel":>9s}')
    for name, setting, wall, e, _ in rows:
        print(f'{name:32s} {setting:44s} {wall:10.3f} {e:10.2e} {wall / kernel_wall:9.1f}')
    best_scipy = min((r[2] for r in rows if r[0].startswith('scipy') and r[2] == r[2]),
                     default=float('nan'))
    print(f'\nkernel vs best scipy at equal accuracy: {best_scipy / kernel_wall:.0f}x faster')

    sim = Simulator(p, sample_rate=51200.0, events=True)
    sim.advance(1e-3)
    wall, _ = timed(lambda: sim.advance(0.5 if args.quick else 2.0))
    sim_s = 0.5 if args.quick else 2.0
    print(f'real-time factor at the node defaults (256 steps/period, 51.2 kHz samples, events): '
          f'{sim_s / wall:.2f}')
    return 0


if __name__ == '__main__':
    sys.exit(main())
