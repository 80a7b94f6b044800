"""Benchmark: order tracking and TSA of a recorded housing acceleration, against baselines.

A 10 s record at 51.2 kHz (512 000 samples, pinion at 100 rev/s +- 5 %): angular resampling to
256 samples per revolution with the default Kaiser-windowed sinc and with Keys' cubic, then the
TSA and all condition indicators.  Ratios are against ``np.interp`` (linear resampling) measured
in the same run, so they compare across machines; the CPU model is printed.

    eval "$(./run env)"; python bench/bench_orders.py [--seconds 10] [--repeat 3]
"""

import argparse
import math
import time

import numpy as np

from gear_dyn_ros.analysis.nvh import condition as cd
from gear_dyn_ros.analysis.nvh import orders as od
from machine import cpu_model as _cpu

FS = 51200.0


def _best(fn, repeat: int) -> float:
    best = math.inf
    for _ in range(repeat):
        t0 = time.perf_counter()
        fn()
        best = min(best, time.perf_counter() - t0)
    return best


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument('--seconds', type=float, default=10.0)
    ap.add_argument('--repeat', type=int, default=3)
    args = ap.parse_args()
    t = np.arange(int(args.seconds * FS)) / FS
    theta = 2 * math.pi * 100.0 * t + 5.0 / 3.0 * np.sin(2 * math.pi * 3.0 * t) + 1e-9
    x = np.cos(8 * theta) + 0.3 * np.random.default_rng(0).standard_normal(t.size)
    spr = 256

    def linear():
        first = math.ceil(theta[0] / (2 * math.pi))
        last = math.floor(theta[-1] / (2 * math.pi))
        grid = np.arange((last - first) * spr) * (2 * math.pi / spr) + first * 2 * math.pi
        return np.interp(grid, theta, x)

    base = _best(linear, args.repeat)
    sinc = _best(lambda: od.resample_to_angle(x, theta, spr), args.repeat)
    cubic = _best(lambda: od.resample_to_angle(x, theta, spr, 'cubic'), args.repeat)
    sig = od.resample_to_angle(x, theta, spr)
    ind = _best(lambda: cd.indicators(od.synchronous_average(sig), 8), args.repeat)
    print(f'CPU: {_cpu()}')
    print(f'record: {t.size} samples ({args.seconds:g} s at {FS:g} Hz), '
          f'{sig.revolutions} revolutions x {spr}')
    print(f'baseline np.interp linear resampling: {base * 1e3:8.1f} ms')
    print(f'resample_to_angle sinc (default):     {sinc * 1e3:8.1f} ms  ratio {sinc / base:6.1f}'
          f'  ({t.size / sinc / FS:6.1f} x real time)')
    print(f'resample_to_angle cubic:              {cubic * 1e3:8.1f} ms  '
          f'ratio {cubic / base:6.1f}')
    print(f'TSA + all indicators:                 {ind * 1e3:8.2f} ms  ratio {ind / base:6.3f}')


if __name__ == '__main__':
    main()
