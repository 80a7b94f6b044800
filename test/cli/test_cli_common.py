"""The one exit-2 convention: an error root or bad-input error is one line and 2."""

import argparse

import pytest
import yaml

from gear_dyn_ros.analysis.errors import AnalysisError
from gear_dyn_ros.analysis.explore.errors import ExploreError
from gear_dyn_ros.analysis.explore.tiles import SchedulerUnreachable
from gear_dyn_ros.cli.common import (error_roots, exits_2, float_in, int_in, load_params,
                                     Parser)
from gear_dyn_ros.model.errors import ParameterError
from gear_dyn_ros.model.params import GearParams
from gear_dyn_ros.recording.errors import RecordingError
from gear_dyn_ros.recording.reader import McapReadError
from gear_dyn_ros.scenario.format import ScenarioError


def _raising(exc):
    @exits_2('tool')
    def main(argv=None):
        raise exc
    return main


@pytest.mark.parametrize('exc', [
    ParameterError('omega_h: 50.0 outside [0.01, 20]'), ScenarioError('s.yaml:3: bad'),
    AnalysisError('no samples'), ExploreError('axis x: empty'), McapReadError('x: bad magic'),
    ValueError('plain'), FileNotFoundError(2, 'No such file or directory', '/nope'),
    SchedulerUnreachable('cannot reach'), MemoryError('Unable to allocate 7 TiB'),
])
def test_an_error_root_is_one_line_and_exit_2(exc, capsys):
    assert _raising(exc)() == 2
    err = capsys.readouterr().err
    assert err.startswith('tool: ') and err.count('\n') == 1, err
    assert 'Traceback' not in err


def test_an_oserror_names_its_file(capsys):
    assert _raising(PermissionError(13, 'Permission denied', '/root/x'))() == 2
    assert capsys.readouterr().err == 'tool: /root/x: Permission denied\n'


def test_a_multi_line_yaml_error_becomes_one_line(tmp_path, capsys):
    bad = tmp_path / 'p.yaml'
    bad.write_text('gear_dyn:\n  ros__parameters: [\n')
    with pytest.raises(yaml.YAMLError) as info:
        load_params(argparse.Namespace(params_file=str(bad), set=[]))
    assert '\n' in str(info.value)
    assert _raising(info.value)() == 2
    err = capsys.readouterr().err
    assert err.count('\n') == 1 and 'p.yaml' in err


def test_the_roots_subclass_what_callers_caught_before():
    for cls in (ParameterError, ScenarioError, AnalysisError, ExploreError):
        assert issubclass(cls, ValueError)
    assert issubclass(ExploreError, AnalysisError)
    assert issubclass(SchedulerUnreachable, ExploreError)
    assert issubclass(SchedulerUnreachable, ConnectionError)
    with pytest.raises(ParameterError):
        GearParams(omega_h=50.0).validate()
    assert ParameterError in error_roots() and RecordingError in error_roots()
    assert issubclass(McapReadError, RecordingError)


def test_a_bug_keeps_its_traceback():
    with pytest.raises(ZeroDivisionError):
        _raising(ZeroDivisionError('a bug'))()


def test_ctrl_c_is_one_line_and_130(capsys):
    assert _raising(KeyboardInterrupt())() == 130
    assert capsys.readouterr().err.strip() == 'tool: interrupted'


def test_argparse_refusals_are_one_line(capsys):
    ap = Parser(prog='tool')
    ap.add_argument('--n', type=int_in(1, 9))
    ap.add_argument('--x', type=float_in(0.0, lo_open=True))
    for argv, words in ((['--n', '0'], 'in 1..9'), (['--n', 'z'], 'expected an integer'),
                        (['--x', 'nan'], 'finite'), (['--x', '0'], '> 0'),
                        (['--x=-inf'], 'finite'), (['--bogus'], 'unrecognized')):
        with pytest.raises(SystemExit) as info:
            ap.parse_args(argv)
        assert info.value.code == 2
        err = capsys.readouterr().err
        assert err.startswith('tool: ') and err.count('\n') == 1 and words in err, err
    assert ap.parse_args(['--n', '9', '--x', '1e-3']).x == 1e-3
