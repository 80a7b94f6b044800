"""Every nonsense or hostile flag combination is refused: exit 2, one line, no traceback.

Each case runs the installed executable (the colcon install's ``lib/gear_dyn_ros/<exe>``, as
``ros2 run`` would) as a real process.  The line must start with ``<exe>: `` and name the
problem; nothing may be written where a refusal is due before any work.
"""

import os
from pathlib import Path
import subprocess

import pytest

ROOT = Path(__file__).resolve().parents[2]
PREFIX = Path(os.environ.get('GEAR_DYN_ROS_PREFIX', ROOT / 'install' / 'gear_dyn_ros')).resolve()
FIXTURE = ROOT / 'test' / 'fixtures' / 'periodic_omega1.mcap'
BIF = ['--start', '0.9', '--stop', '1.0', '--step', '0.05', '--transient', '10',
       '--record', '10', '--no-progress']
ATLAS = ['--x', 'omega_h:1.0:1.5:3', '--y', 'f_m:0.05:0.2:2', '--transient', '10',
         '--record', '8', '--no-progress', '--workers', '1']

# (executable, arguments, words the one line must hold); {fixture}, {blocked} (a path under a
# regular file: no folder can be made there) and {out} (a fresh folder) are filled in.
CASES = [
    ('atlas', [*ATLAS, '--out', '{blocked}'], 'cannot write in --out'),
    ('atlas', [*ATLAS, '--workers', '0', '--out', '{out}'], '--workers'),
    ('bifurcation', [*BIF, '--out', '{blocked}'], 'cannot write in --out'),
    ('bifurcation', [*BIF, '--step', '1e-12', '--out', '{out}'], 'larger --step'),
    ('bifurcation', [*BIF, '--threads', '10000', '--out', '{out}'], '--threads 10000'),
    ('bifurcation', [*BIF, '--record', '0', '--out', '{out}'], '--record'),
    ('bifurcation', [*BIF, '--start', '2', '--stop', '1', '--out', '{out}'], '--start 2'),
    ('bifurcation', [*BIF, '--threads', '0', '--out', '{out}'], '--threads'),
    ('bifurcation', [*BIF, '--segments', '0', '--out', '{out}'], '--segments'),
    ('bifurcation', [*BIF, '--overlap', '-3', '--out', '{out}'], '--overlap'),
    ('bifurcation', [*BIF, '--step', 'nan', '--out', '{out}'], '--step'),
    ('bifurcation', [*BIF, '-p', 'omega_h:=50.0', '--out', '{out}'], 'omega_h'),
    ('analyze', ['--direct', '-p', 'omega_h:=50.0', '--out', '{out}'], 'omega_h: 50'),
    ('analyze', ['--direct', '--periods', '0', '--out', '{out}'], '--periods'),
    ('analyze', ['--direct', '--periods', '1e12', '--out', '{out}'], '--periods'),
    ('analyze', ['--direct', '--periods', '1000000000000', '--out', '{out}'], 'GiB'),
    ('analyze', ['--direct', '--sample-rate', '0', '--out', '{out}'], '--sample-rate'),
    ('analyze', ['{fixture}', '--out', '{blocked}'], 'cannot write in --out'),
    ('analyze', ['{fixture}', '--transient', '-1', '--out', '{out}'], '--transient'),
    ('replay', ['{fixture}', '--rate', 'nan'], '--rate'),
    ('replay', ['{fixture}', '--rate', '-2'], '--rate'),
    ('replay', ['{fixture}', '--start', '1e9'], 'past the end'),
    ('replay', ['{fixture}', '--start', '-5'], '--start'),
    ('replay', ['{fixture}', '--topics', '/nope'], '/nope'),
    ('replay', ['{fixture}', '--clock-rate', 'inf'], '--clock-rate'),
    ('describe', ['-p', 'omega_h:=50.0'], 'omega_h: 50'),
    ('describe', ['-p', 'omega_h'], 'name:=value'),
    ('describe', ['--params-file', '{blocked}'], 'not a directory'),
    ('scenario', ['{blocked}'], 'cannot read the scenario'),
    ('reproduce', ['--quick', '--out', '{blocked}'], 'cannot write in --out'),
]


def _fill(args, tmp_path):
    blocker = tmp_path / 'blocker'
    blocker.write_text('a regular file\n')
    names = {'fixture': str(FIXTURE), 'blocked': str(blocker / 'sub'),
             'out': str(tmp_path / 'out')}
    return [a.format(**names) for a in args]


@pytest.mark.parametrize('exe,args,words', CASES,
                         ids=[f'{c[0]}-{"_".join(c[1])[:60]}' for c in CASES])
def test_refused_in_one_line_with_exit_2(exe, args, words, tmp_path):
    path = PREFIX / 'lib' / 'gear_dyn_ros' / exe
    assert path.is_file(), f'{path} missing: run ./run test (it colcon-builds first)'
    proc = subprocess.run([str(path), *_fill(args, tmp_path)], capture_output=True,
                          text=True, timeout=300, cwd=tmp_path)
    err = proc.stderr
    assert 'Traceback' not in err, err
    assert proc.returncode == 2, (proc.returncode, err)
    lines = err.splitlines()
    assert len(lines) == 1, err
    assert lines[0].startswith(f'{exe}: ') and words in lines[0], lines[0]
    if exe in ('bifurcation', 'atlas', 'analyze'):
        assert not (tmp_path / 'out').exists() or not any((tmp_path / 'out').iterdir())
