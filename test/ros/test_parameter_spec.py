"""One parameter specification: the node's declared descriptors, config/gear_params.yaml and
docs/parameters.md all agree with it, and parameter events are encoded as DDS sends them.

The node is the installed ``sim`` executable in its own process; its descriptors are read
through the real ``describe_parameters`` service.
"""

import math
from pathlib import Path
import signal

from gear_dyn_ros import contract
from gear_dyn_ros.cli import parameter_table
from gear_dyn_ros.model import GearParams, spec
from gear_dyn_ros.model.params_file import default_params_file, read_ros_parameters
from gear_dyn_ros.ros.encoders.messages import encode_parameter_event
from gear_dyn_ros.ros.settings import FoxgloveParameters, NodeSettings, RecordingSettings
import pytest
import rclpy
from rcl_interfaces.msg import ParameterEvent, ParameterType
from rcl_interfaces.srv import DescribeParameters
from rclpy.context import Context
from rclpy.executors import SingleThreadedExecutor
from rclpy.parameter import Parameter
from rclpy.qos import qos_profile_parameter_events
from rclpy.serialization import deserialize_message
from rosbags.typesys import get_typestore, Stores

from sim_harness import Harness, SimProcess, wait_exit

ROOT = Path(__file__).resolve().parents[2]
OVERRIDES = {'paused': True}          # the node is started with these (-p)
CLASSES = (GearParams, NodeSettings, RecordingSettings, FoxgloveParameters)
ROS_TYPES = {'bool': ParameterType.PARAMETER_BOOL, 'int': ParameterType.PARAMETER_INTEGER,
             'float': ParameterType.PARAMETER_DOUBLE, 'str': ParameterType.PARAMETER_STRING,
             'float_array': ParameterType.PARAMETER_DOUBLE_ARRAY}


def test_config_file_holds_the_specified_defaults():
    values = read_ros_parameters(default_params_file())
    known = {name: (default, s) for name, default, s in spec.iter_specs(CLASSES)}
    assert set(values) <= set(known), sorted(set(values) - set(known))
    # An empty array has no type in a ROS parameter file (rcl cannot parse `[]`): left out.
    typed = {n for n, v in spec.defaults(GearParams).items() if v != []}
    assert typed <= set(values), sorted(typed - set(values))
    for name, value in values.items():
        default, s = known[name]
        kind = spec.kind_of(default)
        value = spec.coerce(name, value, kind)
        assert value == default, (name, value, default)
        assert spec.kind_of(value) == kind, name
        spec.check_value(name, value, kind, s)


def test_parameter_table_is_generated_from_the_specification():
    committed = (ROOT / 'docs' / 'parameters.md').read_text(encoding='utf-8')
    assert committed == parameter_table.markdown(), \
        'regenerate: python -m gear_dyn_ros.cli.parameter_table > docs/parameters.md'
    for name, _, _ in spec.iter_specs(CLASSES):
        assert f'| `{name}` |' in committed


@pytest.fixture(scope='module')
def node_process(tmp_path_factory):
    rclpy.init()
    h = Harness('gear_dyn_spec_test', keys=())
    proc = None
    try:
        proc = SimProcess(['-p', f'paused:={OVERRIDES["paused"]}'.lower()],
                          tmp_path_factory.mktemp('spec'))
        h.wait_ready()
        yield h
    finally:
        h.destroy()
        rclpy.shutdown()
        if proc is not None:
            wait_exit(proc, signal.SIGINT)


def test_declared_descriptors_match_the_specification(node_process):
    h = node_process
    client = h.node.create_client(DescribeParameters, contract.NODE + '/describe_parameters')
    assert client.wait_for_service(timeout_sec=600.0)
    entries = list(spec.iter_specs(CLASSES))
    res = h.call(client, DescribeParameters.Request(names=[n for n, _, _ in entries]))
    assert len(res.descriptors) == len(entries)
    for (name, default, s), d in zip(entries, res.descriptors):
        assert d.name == name
        assert d.type == ROS_TYPES[spec.kind_of(default)], name
        assert d.read_only == s.read_only, name
        assert s.description in d.description, name
        if s.lo is not None and s.hi is not None and spec.kind_of(default) != 'str':
            rng = d.integer_range if spec.kind_of(default) == 'int' else d.floating_point_range
            assert len(rng) == 1, name
            # closed ROS range: an open end is the nearest accepted double
            want = (math.nextafter(s.lo, s.hi) if s.lo_open else s.lo,
                    math.nextafter(s.hi, s.lo) if s.hi_open else s.hi)
            assert (rng[0].from_value, rng[0].to_value) == want, name
        else:
            assert not d.integer_range and not d.floating_point_range, name
    values = h.get([n for n, _, _ in entries])
    for name, default, _ in entries:
        got = values[name]
        default = OVERRIDES.get(name, default)
        if isinstance(default, list):
            got = [float(v) for v in (got if got is not None else [])]
        assert got == default, (name, got, default)


def test_parameter_events_are_encoded_as_dds_sends_them():
    """Our ParameterEvent bytes are what rmw_fastrtps publishes, with zeroed padding."""
    ctx = Context()
    rclpy.init(context=ctx)
    try:
        source = rclpy.create_node('gear_dyn_event_source', context=ctx)
        listener = rclpy.create_node('gear_dyn_event_listener', context=ctx)
        got = []
        listener.create_subscription(ParameterEvent, contract.PARAMETER_EVENTS, got.append,
                                     qos_profile_parameter_events, raw=True)
        source.declare_parameter('omega_h', 1.0)
        source.declare_parameter('bearing_half_clearance', [1e-5] * 6)
        source.declare_parameter('record_path', '')
        source.declare_parameter('paused', False)
        source.declare_parameter('steps_per_period', 256)
        executor = SingleThreadedExecutor(context=ctx)
        executor.add_node(listener)
        assert _spin_until(executor, lambda: listener.count_publishers(
            contract.PARAMETER_EVENTS) > 1 and source.count_subscribers(
                contract.PARAMETER_EVENTS) > 0)
        # The reverse match (source's writer -> listener's reader) shown by a message, not a
        # delay: a harmless set, sent again until its event has arrived.
        for _ in range(300):
            if any(_is_change_of(d, source) for d in got):
                break
            assert source.set_parameters([Parameter('paused', value=False)])[0].successful
            _spin_until(executor, lambda: any(_is_change_of(d, source) for d in got), 2.0)
        assert any(_is_change_of(d, source) for d in got), 'no event reached the listener'
        got.clear()
        change = [Parameter('omega_h', value=1.6),
                  Parameter('bearing_half_clearance', value=[1e-5, 2e-5, 0.0, 1.0, 2.5, -3.0]),
                  Parameter('record_path', value='runs/x.mcap'),
                  Parameter('paused', value=True), Parameter('steps_per_period', value=512)]
        assert source.set_parameters_atomically(change).successful
        assert _spin_until(executor, lambda: any(_is_change_of(d, source) for d in got))
        wire = next(d for d in got if _is_change_of(d, source))
        msg = deserialize_message(wire, ParameterEvent)
        ours = _encode_like(msg)
        wire = bytes(wire)
        assert len(ours) == len(wire)                        # exact length, as on the wire
        assert deserialize_message(ours, ParameterEvent) == msg
        # Fast DDS leaves its padding bytes uninitialised too: where the bytes differ, ours are
        # the zeroed padding (every value byte is equal).
        differ = [i for i in range(len(ours)) if ours[i] != wire[i]]
        assert all(ours[i] == 0 for i in differ), differ
        again = _encode_like(msg)
        assert again == ours                                 # identical events, same bytes
        typed = get_typestore(Stores.ROS2_JAZZY).deserialize_cdr(
            ours, 'rcl_interfaces/msg/ParameterEvent')     # a strict, independent reader
        assert [p.name for p in typed.changed_parameters] == [p.name for p in change]
        assert typed.changed_parameters[0].value.double_value == 1.6
        assert list(typed.changed_parameters[1].value.double_array_value) == \
            [1e-5, 2e-5, 0.0, 1.0, 2.5, -3.0]
        assert typed.changed_parameters[2].value.string_value == 'runs/x.mcap'
        assert typed.changed_parameters[4].value.integer_value == 512
        executor.shutdown()
        listener.destroy_node()
        source.destroy_node()
    finally:
        rclpy.shutdown(context=ctx)


def _is_change_of(data: bytes, node) -> bool:
    msg = deserialize_message(data, ParameterEvent)
    return msg.node == node.get_fully_qualified_name() and bool(msg.changed_parameters)


def _encode_like(msg: ParameterEvent) -> bytes:
    """Re-encode a received event from its decoded fields with our encoder."""
    def triples(group):
        return [(p.name, p.value.type, Parameter.from_parameter_msg(p).value) for p in group]
    return encode_parameter_event(msg.stamp.sec * 10**9 + msg.stamp.nanosec, msg.node,
                                  new=triples(msg.new_parameters),
                                  changed=triples(msg.changed_parameters),
                                  deleted=triples(msg.deleted_parameters))


def _spin_until(executor, predicate, timeout: float = 600.0) -> bool:
    import time
    end = time.monotonic() + timeout
    while time.monotonic() < end:
        if predicate():
            return True
        executor.spin_once(timeout_sec=0.05)
    return predicate()
