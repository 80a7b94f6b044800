"""Files a parameter names, attacked in-process: the node's scenario loader and the start-up
check of ``--params-file`` refuse every hostile file with one line naming ``file:line``, in
bounded time and without blocking; numbers are typed and parameter files merged exactly as
rcl and rclpy do it (checked against a real rclpy node).

The same files against the running ``sim`` executable: test_hostile_node.py.
"""

from __future__ import annotations

import math
import time

from gear_dyn_ros.model import GearParams
from gear_dyn_ros.model.params_file import read_ros_parameters
from gear_dyn_ros.model.yaml_file import parse
from gear_dyn_ros.ros.node import scenario_driver, startup
from gear_dyn_ros.scenario.errors import ScenarioError
from hostile_files import cases, check_refusal, materialize, PARAMS_HEAD, SCENARIO_HEAD
from hypothesis import given, HealthCheck, settings, strategies as st
import pytest
import rclpy
from rclpy.context import Context
from rclpy.impl.implementation_singleton import rclpy_implementation as _rclpy
from rclpy.node import Node
import yaml

RCLError = _rclpy.RCLError
SLOW_OK = [HealthCheck.function_scoped_fixture, HealthCheck.too_slow,
           HealthCheck.data_too_large, HealthCheck.large_base_example]
DEADLINE_S = 1.0
# A refusal may take the reader's deadline, plus what a busy 2-core machine adds.
BOUND_S = DEADLINE_S + 3.0


@settings(max_examples=120, deadline=None, suppress_health_check=SLOW_OK)
@given(case=cases(SCENARIO_HEAD))
def test_every_hostile_scenario_is_refused_naming_the_file_and_line(tmp_path_factory, case):
    path = materialize(tmp_path_factory.mktemp('scenario'), case)
    start = time.monotonic()
    with pytest.raises(ScenarioError) as err:
        scenario_driver.load(path, GearParams(), start + DEADLINE_S)
    assert time.monotonic() - start < BOUND_S
    check_refusal(str(err.value), path, case)


@settings(max_examples=120, deadline=None, suppress_health_check=SLOW_OK)
@given(case=cases(PARAMS_HEAD))
def test_every_hostile_parameter_file_is_refused_naming_the_file_and_line(tmp_path_factory,
                                                                          case):
    path = materialize(tmp_path_factory.mktemp('params'), case)
    start = time.monotonic()
    out = startup.collect(['sim', '--ros-args', '--params-file', path], 'gear_dyn')
    assert time.monotonic() - start < BOUND_S
    assert len(out.errors) == 1, out.errors
    check_refusal(out.errors[0], path, case)
    with pytest.raises(ValueError) as err:          # the offline tools' reader
        read_ros_parameters(path)
    check_refusal(str(err.value), path, case)


def test_a_live_load_that_takes_too_long_is_refused_within_its_wait(tmp_path):
    """Valid entries up to the size limit, one bad at the end: refused, never blocking the
    caller much beyond the wait (here deliberately shorter than the file needs)."""
    path = tmp_path / 'long.yaml'
    rows = ''.join(f'    - {{t: {i * 0.01:.2f}, set: 1.{i % 9}}}\n' for i in range(3500))
    path.write_text('duration: 100.0\ntimeline:\n  omega_h:\n' + rows +
                    '    - {t: 99.0, set: fast}\n')
    reader = scenario_driver._Reader()
    start = time.monotonic()
    with pytest.raises(ScenarioError) as err:
        reader.load(str(path), GearParams(), wait=0.05)
    assert time.monotonic() - start < 0.05 + 0.5
    assert str(err.value).startswith(f'{path}:'), err.value
    # the worker stops at its own deadline: the next read is not refused as 'still reading'
    deadline = time.monotonic() + 5.0
    while reader._busy.is_alive() and time.monotonic() < deadline:
        time.sleep(0.01)
    assert not reader._busy.is_alive()
    with pytest.raises(ScenarioError, match=r':3\d\d\d: omega_h: expected a finite number'):
        reader.load(str(path), GearParams(), wait=30.0)


# -- scalars typed as rcl types them ---------------------------------------------------------
_TOKENS = st.sampled_from(['0', '1', '7', '8', '9', '00', '010', '0x', '1F', '.', 'e', 'E',
                           '-', '+', 'p', '5', 'inf', 'INF', 'nan', 'NaN', 'inity', '_', ':',
                           'y', 'Y', 'n', 'N', 'yes', 'No', 'ON', 'off', 'true', 'TRUE',
                           'null', '~', 'x', '3', 'e-3', '1e400', '(1)', 'b'])


def _plain(text: str) -> bool:
    """Is ``text`` one plain scalar as a value (so rcl and we both see exactly it)?"""
    try:
        events = list(yaml.parse(f'v: {text}\n', Loader=yaml.SafeLoader))
    except yaml.YAMLError:
        return False
    scalars = [e for e in events if isinstance(e, yaml.ScalarEvent)]
    return len(scalars) == 2 and scalars[1].value == text and scalars[1].style is None \
        and len(events) == 8


def _same(a, b) -> bool:
    if isinstance(a, float) and isinstance(b, float) and math.isnan(a) and math.isnan(b):
        return True
    return type(a) is type(b) and a == b


@settings(max_examples=12, deadline=None, suppress_health_check=SLOW_OK)
@given(st.lists(st.lists(_TOKENS, min_size=1, max_size=4).map(''.join).filter(_plain),
                min_size=1, max_size=25, unique=True))
def test_numbers_booleans_and_text_are_typed_as_rcl_types_them(tmp_path_factory, scalars):
    path = tmp_path_factory.mktemp('typing') / 'p.yaml'
    path.write_text('/**:\n  ros__parameters:\n' +
                    ''.join(f'    p{i}: {s}\n' for i, s in enumerate(scalars)))
    ours = parse(path.read_text(), str(path))['/**']['ros__parameters']
    theirs = _rclpy_values(['--params-file', str(path)], [f'p{i}' for i in range(len(scalars))])
    for i, s in enumerate(scalars):
        assert _same(ours[f'p{i}'], theirs[f'p{i}']), (s, ours[f'p{i}'], theirs[f'p{i}'])


def _rclpy_values(ros_args, names, node_name='gear_dyn'):
    """What a real rclpy node gets from these arguments (its own context)."""
    context = Context()
    rclpy.init(args=['sim', '--ros-args', *ros_args], context=context)
    try:
        node = Node(node_name, context=context,
                    automatically_declare_parameters_from_overrides=True)
        try:
            return {n: node.get_parameter(n).value for n in names if node.has_parameter(n)}
        finally:
            node.destroy_node()
    finally:
        rclpy.shutdown(context=context)


# -- parameter files merged as rcl merges them -------------------------------------------------
SECTIONS = ['/**', 'gear_dyn', '/gear_dyn', '/*', 'other', 'ns/gear_dyn']
NAMES = ['a', 'b', 'c']


def _file(sections) -> str:
    """A parameter file with these sections in this order (``ns/gear_dyn`` nested)."""
    doc = {}
    for name, v in sections.items():
        if '/' in name.strip('/'):
            ns, node = name.split('/')
            doc.setdefault(ns, {})[node] = {'ros__parameters': v}
        else:
            doc[name] = {'ros__parameters': v}
    return yaml.safe_dump(doc, sort_keys=False)


values = st.dictionaries(st.sampled_from(NAMES), st.floats(-9, 9).map(lambda v: round(v, 3)),
                         min_size=1, max_size=3)
files = st.lists(st.dictionaries(st.sampled_from(SECTIONS), values, min_size=1, max_size=4),
                 min_size=1, max_size=3)
rules = st.lists(st.tuples(st.sampled_from(['', 'gear_dyn:', 'other:']), st.sampled_from(NAMES),
                           st.floats(-9, 9).map(lambda v: round(v, 3))), max_size=3)


@settings(max_examples=25, deadline=None, suppress_health_check=SLOW_OK)
@given(files, rules, st.randoms(use_true_random=False))
def test_the_check_sees_the_values_rclpy_gives_the_node(tmp_path_factory, docs, ps, rnd):
    tmp = tmp_path_factory.mktemp('merge')
    args = []
    for i, doc in enumerate(docs):
        path = tmp / f'f{i}.yaml'
        path.write_text(_file(doc))
        args.append(('--params-file', str(path)))
    args += [('-p', f'{prefix}{name}:={value!r}') for prefix, name, value in ps]
    rnd.shuffle(args)
    ros_args = [x for pair in args for x in pair]
    out = startup.collect(['sim', '--ros-args', *ros_args], 'gear_dyn')
    assert not out.errors, out.errors
    assert out.values == _rclpy_values(ros_args, NAMES)
    for w in out.warnings:
        assert '\n' not in w


def test_a_section_for_another_node_is_named_once(tmp_path):
    path = tmp_path / 'p.yaml'
    path.write_text('gear_dyn_2:\n  ros__parameters:\n    omega_h: 1.5\n'
                    'gear_dyn:\n  ros__parameters:\n    zeta: 0.05\n'
                    'gear_dyn_2:\n  ros__parameters:\n    omega_h: 1.6\n')
    out = startup.collect(['sim', '--ros-args', '--params-file', str(path)], 'gear_dyn')
    named = [w for w in out.warnings if "'gear_dyn_2'" in w]
    assert len(named) == 1 and str(path) in named[0] and 'ignored' in named[0], out.warnings
    assert out.values == {'zeta': 0.05}


def test_a_value_overridden_by_an_earlier_placed_section_is_warned(tmp_path):
    """The case docs/node.md explains: the shipped file opens the ``gear_dyn`` entry, so a
    later file's ``gear_dyn: omega_h`` loses to its own ``/**: omega_h``."""
    shipped, mine = tmp_path / 'shipped.yaml', tmp_path / 'mine.yaml'
    shipped.write_text('gear_dyn:\n  ros__parameters:\n    omega_h: 1.0\n')
    mine.write_text('/**:\n  ros__parameters:\n    omega_h: 1.4\n'
                    'gear_dyn:\n  ros__parameters:\n    omega_h: 1.8\n')
    argv = ['sim', '--ros-args', '--params-file', str(shipped), '--params-file', str(mine)]
    out = startup.collect(argv, 'gear_dyn')
    assert out.values['omega_h'] == 1.4 == _rclpy_values(argv[2:], ['omega_h'])['omega_h']
    assert out.sources['omega_h'] == f'{mine}:3'
    assert any(w.startswith('omega_h: 1.8 (from ') and f'{mine}:6' in w for w in out.warnings)
    checked = startup.check(argv, 'gear_dyn', (GearParams,))
    assert not checked.errors


def test_the_check_validates_the_value_the_node_gets(tmp_path):
    """Out of range in the winning ``/**`` section, in range in the losing ``gear_dyn`` one:
    refused, naming the line that wins."""
    shipped, mine = tmp_path / 'shipped.yaml', tmp_path / 'mine.yaml'
    shipped.write_text('gear_dyn:\n  ros__parameters:\n    omega_h: 1.0\n')
    mine.write_text('/**:\n  ros__parameters:\n    omega_h: 99.0\n'
                    'gear_dyn:\n  ros__parameters:\n    omega_h: 1.8\n')
    argv = ['sim', '--ros-args', '--params-file', str(shipped), '--params-file', str(mine)]
    checked = startup.check(argv, 'gear_dyn', (GearParams,))
    assert len(checked.errors) == 1 and 'omega_h' in checked.errors[0]
    assert f'(from {mine}:3)' in checked.errors[0], checked.errors


@pytest.mark.parametrize('text, line, words', [
    ('/**:\n  ros__parameters:\n    a: [1, 2.0]\n', 3, 'same type'),
    ('/**:\n  ros__parameters:\n    a: [[1], [2]]\n', 3, 'scalars only'),
    ('/**:\n  ros__parameters:\n    a: 1.0\n  other: 2\n', 4, 'ros__parameters'),
    ('ros__parameters:\n  a: 1.0\n', 1, 'no node name'),
])
def test_what_rcl_refuses_is_refused_before_rcl_sees_it(tmp_path, text, line, words):
    """Else rclpy.init ends in an RCLError traceback."""
    path = tmp_path / 'p.yaml'
    path.write_text(text)
    out = startup.collect(['sim', '--ros-args', '--params-file', str(path)], 'gear_dyn')
    assert len(out.errors) == 1 and out.errors[0].startswith(f'parameter file {path}:{line}: ')
    assert words in out.errors[0], out.errors
    with pytest.raises(RCLError):
        _rclpy_values(['--params-file', str(path)], ['a'])


@pytest.mark.parametrize('args, expected', [
    (['--params-file', '{a}'], 1.4),
    (['-p', 'omega_h:=1.6', '--params-file', '{a}'], 1.6),
    (['--params-file', '{b}'], 1.2),
    (['-p', 'omega_h:=1.6', '-p', 'gear_dyn:omega_h:=1.8'], 1.6),
])
def test_the_precedence_table_of_node_md_holds(tmp_path, args, expected):
    """docs/node.md "Which value wins", with the shipped file in front as the node puts it."""
    from gear_dyn_ros.ros.node.sim_node import with_default_params_file
    a, b = tmp_path / 'a.yaml', tmp_path / 'b.yaml'
    a.write_text('gear_dyn:\n  ros__parameters:\n    omega_h: 1.4\n')
    b.write_text('/**:\n  ros__parameters:\n    omega_h: 1.2\n'
                 'gear_dyn:\n  ros__parameters:\n    omega_h: 1.8\n')
    argv = with_default_params_file(['sim', '--ros-args'] +
                                    [x.format(a=a, b=b) for x in args])
    assert startup.collect(argv, 'gear_dyn').values['omega_h'] == expected
    assert _rclpy_values(argv[2:], ['omega_h'])['omega_h'] == expected
