"""How fast the node refuses the files a parameter names, at start-up and live.

Start-up: wall seconds from starting the installed ``sim`` to its exit (code 2 and the
refusal line expected) for a plain bad scenario (the baseline: imports and rcl's start-up) and
for each hostile file.  Live: the node runs a scenario at real_time_factor 0.2; for each
hostile file, the SetParameters round trip of ``scenario:=<file>`` and the /clock messages
received in the 2 s after it.  Wall times on a shared machine: upper bounds.

    python bench/bench_hostile_files.py
"""

from __future__ import annotations

import os
from pathlib import Path
import signal
import subprocess
import sys
import tempfile
import time

HERE = os.path.dirname(os.path.abspath(__file__))
sys.path.insert(0, HERE)
sys.path.insert(0, os.path.join(HERE, '..', 'test', 'ros'))
from machine import cpu_model  # noqa: E402
from ros_env import claim_domain  # noqa: E402

HEAD = 'duration: 2.0\ntimeline:\n  omega_h:\n    - {t: 0.1, ramp_to: 1.2, over: 1.0}\n'
RUNNING = ('duration: 1000.0\nupdate_interval: 0.01\ntimeline:\n  omega_h:\n'
           '    - {t: 0.0, ramp_to: 0.7, over: 1000.0}\n')


def files(tmp: Path) -> dict:
    """{name: path} of the attacks (the issue's list)."""
    out = {}
    plain = tmp / 'plain.yaml'
    plain.write_text('duration: 1\ntimeline:\n  omega_x: []\n')
    out['plain bad file (baseline)'] = plain
    os.mkfifo(tmp / 'fifo')
    out['FIFO'] = tmp / 'fifo'
    out['/dev/zero'] = Path('/dev/zero')
    bomb = HEAD + 'name: &l0 [' + ', '.join(['lol'] * 9) + ']\n'
    bomb += ''.join(f'l{k}: &l{k} [' + ', '.join([f'*l{k - 1}'] * 9) + ']\n'
                    for k in range(1, 10))
    out['alias bomb (9^9)'] = tmp / 'bomb.yaml'
    out['alias bomb (9^9)'].write_text(bomb)
    out['nested 3000 deep'] = tmp / 'deep.yaml'
    out['nested 3000 deep'].write_text(HEAD + 'name: ' + '[' * 3000 + ']' * 3000 + '\n')
    out['50 MB'] = tmp / 'big.yaml'
    with open(out['50 MB'], 'wb') as f:
        f.write(HEAD.encode() + b'#' * (50 << 20) + b'\n')
    out['not UTF-8'] = tmp / 'latin1.yaml'
    out['not UTF-8'].write_bytes((HEAD + 'name: Grüße\n').encode('latin-1'))
    out['update_interval 1e-9'] = tmp / 'tiny.yaml'
    out['update_interval 1e-9'].write_text('duration: 10\nupdate_interval: 1e-9\n')
    rows = ''.join(f'    - {{t: 0, random: {{std: 0.1, correlation_time: 1e-4, seed: {i}}}}}\n'
                   for i in range(20))
    out['1.5 kB of random knots'] = tmp / 'knots.yaml'
    out['1.5 kB of random knots'].write_text('duration: 1e4\nupdate_interval: 1e-4\ntimeline:\n'
                                             '  load_torque:\n' + rows)
    rows = ''.join(f'    - {{t: {i * 0.01:.2f}, set: 1.{i % 9}}}\n' for i in range(3500))
    out['100 KiB, bad last line'] = tmp / 'slow.yaml'
    out['100 KiB, bad last line'].write_text('duration: 100.0\ntimeline:\n  omega_h:\n' + rows
                                             + '    - {t: 99.0, set: fast}\n')
    return out


def startup(sim: Path, cases: dict) -> None:
    print('\nstart-up: exit code, wall s, refusal')
    for name, path in cases.items():
        start = time.monotonic()
        res = subprocess.run([str(sim), '--ros-args', '-p', f'scenario:={path}',
                              '-p', 'stop_time:=0.001'], capture_output=True, text=True,
                             timeout=120)
        line = (res.stderr.strip().splitlines() or [''])[-1]
        print(f'  {name:28s} {res.returncode:3d} {time.monotonic() - start:6.2f}  '
              f'{line[:110]}')


def live(sim: Path, tmp: Path, cases: dict) -> None:
    import rclpy
    from sim_harness import Harness, SimProcess
    running = tmp / 'running.yaml'
    running.write_text(RUNNING)
    proc = SimProcess(['-p', 'omega_h:=0.5', '-p', 'real_time_factor:=0.2',
                       '-p', f'scenario:={running}'], tmp / 'sim.log')
    rclpy.init()
    h = Harness('bench_hostile', keys=('clock',))
    try:
        h.wait_ready()
        print('\nlive: refused, round trip s, /clock messages in the next 2 s, reason')
        start = time.monotonic()
        h.set(omega_h=1e9)
        print(f'  {"omega_h 1e9 (baseline)":28s}       {time.monotonic() - start:6.3f}')
        for name, path in cases.items():
            before = len(h.received['clock'])
            start = time.monotonic()
            (result,) = h.set(scenario=str(path))
            took = time.monotonic() - start
            h.spin_for(2.0)
            ticks = len(h.received['clock']) - before
            print(f'  {name:28s} {not result.successful!s:5s} {took:6.3f} {ticks:5d}  '
                  f'{result.reason[:90]}')
        assert h.get(['scenario']) == {'scenario': str(running)}
    finally:
        h.destroy()
        rclpy.shutdown()
        proc.stop(signal.SIGINT)


def main() -> None:
    claim_domain()
    from sim_harness import SIM_EXE
    print(f'CPU: {cpu_model()}; load average {os.getloadavg()[0]:.1f}')
    with tempfile.TemporaryDirectory() as d:
        tmp = Path(d)
        cases = files(tmp)
        startup(SIM_EXE, cases)
        live(SIM_EXE, tmp, cases)
    print(f'load average {os.getloadavg()[0]:.1f}')


if __name__ == '__main__':
    main()
