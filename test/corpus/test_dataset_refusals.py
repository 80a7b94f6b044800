"""``dataset`` refuses a bad design with one line naming the file and line, exit 2, before any
work: nothing is written to the output folder."""

import socket
import textwrap

from gear_dyn_ros.cli.dataset import main
import pytest

GOOD = """\
name: tiny
duration: 0.1
replicates: 1
factors:
  speed: [0.8]
  fault: [none, pinion_crack]
  severity: [0.2]
"""


def refuse(tmp_path, capsys, text, *extra):
    """(line number named, message) of the refusal; asserts exit 2, one line, no output."""
    design = tmp_path / 'design.yaml'
    design.write_text(textwrap.dedent(text))
    out = tmp_path / 'corpus'
    code = main([str(design), '--out', str(out), '--no-progress', *extra])
    err = capsys.readouterr().err.strip()
    assert code == 2, err
    assert len(err.splitlines()) == 1 and 'Traceback' not in err, err
    assert not out.exists()
    prefix = f'dataset: {design}:'
    assert err.startswith(prefix), err
    line, _, message = err[len(prefix):].partition(': ')
    return int(line), message


def test_the_good_design_passes_a_dry_run(tmp_path, capsys):
    design = tmp_path / 'design.yaml'
    design.write_text(GOOD)
    assert main([str(design), '--out', str(tmp_path / 'c'), '--dry-run']) == 0
    out = capsys.readouterr().out
    assert '2 runs (2 conditions x 1)' in out and 'fault=pinion_crack' in out


def test_unknown_factor(tmp_path, capsys):
    line, msg = refuse(tmp_path, capsys, GOOD + '  zetta: [0.1, 0.2]\n')
    assert line == 8 and "unknown factor 'zetta'" in msg


def test_read_only_parameter(tmp_path, capsys):
    line, msg = refuse(tmp_path, capsys, GOOD + 'parameters:\n  mesh_stiffness: 1.0e9\n')
    assert line == 9 and 'mesh_stiffness is read-only' in msg


def test_empty_factor(tmp_path, capsys):
    line, msg = refuse(tmp_path, capsys, GOOD.replace('speed: [0.8]', 'speed: []'))
    assert line == 5 and 'empty' in msg


def test_bad_range_of_a_speed_ramp(tmp_path, capsys):
    line, msg = refuse(tmp_path, capsys,
                       GOOD.replace('speed: [0.8]', 'speed:\n    - 0.8\n    - {ramp: [0.8, 25]}'))
    assert line == 7 and 'omega_h: 25.0 outside' in msg


def test_bad_range_of_a_severity(tmp_path, capsys):
    line, msg = refuse(tmp_path, capsys, GOOD.replace('severity: [0.2]',
                                                      'severity:\n    - 0.2\n    - 1.0'))
    assert line == 9 and 'pinion_fault_severity: 1.0 outside [0, 1)' in msg


def test_bad_range_of_the_onset(tmp_path, capsys):
    line, msg = refuse(tmp_path, capsys, GOOD + 'fault_onset: 0.5\n')
    assert line == 8 and 'fault_onset' in msg


def test_duplicate_condition(tmp_path, capsys):
    line, msg = refuse(tmp_path, capsys, GOOD.replace(
        'speed: [0.8]', 'speed:\n    - 0.8\n    - {steps: [0.8]}'))
    assert line == 7 and 'duplicate condition' in msg and 'line 6' in msg


def test_the_same_fault_under_two_names_is_a_duplicate(tmp_path, capsys):
    line, msg = refuse(tmp_path, capsys, GOOD.replace(
        'fault: [none, pinion_crack]', 'fault: [none, pinion_crack, pinion_fault]'))
    assert line == 6 and 'duplicate condition' in msg


def test_unknown_fault(tmp_path, capsys):
    line, msg = refuse(tmp_path, capsys, GOOD.replace('pinion_crack', 'pinion_wobble'))
    assert line == 6 and "unknown fault 'pinion_wobble'" in msg


def test_missing_file(tmp_path, capsys):
    line, msg = refuse(tmp_path, capsys, GOOD + 'parameters_file: nowhere.yaml\n')
    assert line == 8 and 'no such file' in msg


def test_too_large_for_the_disk(tmp_path, capsys):
    line, msg = refuse(tmp_path, capsys, GOOD.replace('replicates: 1', 'replicates: 20000')
                       .replace('duration: 0.1', 'duration: 3600'))
    assert line == 3 and 'GB free' in msg


def test_unknown_sensor_setting_and_channel(tmp_path, capsys):
    line, msg = refuse(tmp_path, capsys, GOOD + 'sensors:\n  daq_rat: 1000\n')
    assert line == 9 and "unknown sensor setting 'daq_rat'" in msg
    line, msg = refuse(tmp_path, capsys, GOOD + 'sensors:\n  channels: [tacho]\n')
    assert line == 9 and "unknown channel 'tacho'" in msg


def test_a_key_given_twice(tmp_path, capsys):
    line, msg = refuse(tmp_path, capsys, GOOD + 'duration: 0.2\n')
    assert line == 8 and "duplicate key 'duration'" in msg


@pytest.mark.parametrize('split, why', [('{by: run}', 'split by seed or condition'),
                                        ('{train: 0.5, test: 0.4}', 'sum to 0.9')])
def test_bad_split(tmp_path, capsys, split, why):
    line, msg = refuse(tmp_path, capsys, GOOD + f'split: {split}\n')
    assert line == 8 and why in msg


def test_unreachable_scheduler(tmp_path, capsys):
    with socket.socket() as s:                 # a loopback port nobody listens on
        s.bind(('127.0.0.1', 0))
        port = s.getsockname()[1]
    design = tmp_path / 'design.yaml'
    design.write_text(GOOD)
    code = main([str(design), '--out', str(tmp_path / 'c'), '--no-progress',
                 '--scheduler', f'tcp://127.0.0.1:{port}', '--timeout', '2'])
    err = capsys.readouterr().err.strip().splitlines()
    assert code == 2 and len(err) == 1, err
    assert err[0].startswith('dataset: cannot reach the Dask scheduler'), err
    assert not any((tmp_path / 'c').iterdir()) if (tmp_path / 'c').exists() else True
