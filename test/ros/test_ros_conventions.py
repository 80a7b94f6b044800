"""The ROS conventions a user meets with the ros2 CLI, through real DDS and the installed node.

* A remapped, renamed, namespaced node records the names its publishers resolved: the MCAP
  file, read by the independent ``mcap`` reader, holds exactly the topics the ROS graph shows
  for the node, and a replay of it publishes on exactly those names (the graph again).
* /diagnostics statuses carry the node's fully qualified name.
* A ``ros2 param dump`` file (written here exactly as ros2param's dump verb writes it) loads
  back with ``--params-file`` bit for bit, every parameter, f_m included; and ``ros2 param
  load`` (rclpy's own YAML -> Parameter parsing and SetParameters, what the CLI calls) sets
  every parameter that is not read-only, with no type error, changing nothing.
"""

import struct

from gear_dyn_ros.ros import qos_overrides
from gear_dyn_ros.ros.encoders.frames import tf2_msgs_available
from gear_dyn_ros.ros.node import startup
from gear_dyn_ros.testing.plugin import TestDomain
from gear_dyn_ros.testing.processes import find_executable
from mcap.reader import make_reader
from rcl_interfaces.msg import ParameterType
from rclpy.impl.implementation_singleton import rclpy_implementation as _rclpy
from rclpy.parameter import PARAMETER_SEPARATOR_STRING, parameter_dict_from_yaml_file
from rclpy.parameter import parameter_value_to_python
from rclpy.qos import DurabilityPolicy
import yaml

SERVICE_S = 60.0
GRAPH_S = 120.0
NodeNameNonExistentError = _rclpy.NodeNameNonExistentError
DURABLE = 'qos_overrides./rig1/mesh.publisher.durability'
REMAPS = ['-r', '/rig1/gd2/mesh_state:=/rig1/mesh', '-r', '/clock:=/rig1/clock']
# Values other than the shipped ones, so that a file that did not load would show; f_m stays
# at its 0.1, the value that used to come back as 0.09999999999999999.  bearing_damping_ratios
# stays [] and half_backlash a float whose repr has no dot: what `ros2 param load` refused.
NON_DEFAULTS = {'omega_h': 1.37, 'lambda_e': 0.21, 'half_backlash': 5e-05,
                'bearing_half_clearance': [1.2e-05, 1.1e-05, 1e-05, 9e-06, 8e-06, 1.3e-05],
                'live_rate': 400.0, 'epsilon': 0.123456789}


def published_by(session, name, namespace):
    """What the graph shows node ``namespace/name`` publishing (nothing before it shows)."""
    try:
        found = session.node.get_publisher_names_and_types_by_node(name, namespace)
    except NodeNameNonExistentError:
        return set()
    return {t for t, _ in found}


def graph_names(session, name, namespace, want):
    """The topics the graph shows node ``namespace/name`` publishing, once they are ``want``
    (or after GRAPH_S, whatever they are then: the assertion shows the difference)."""
    try:
        session.wait(lambda: published_by(session, name, namespace) == want, GRAPH_S,
                     f'the graph to show the publishers of {namespace}/{name}')
    except TimeoutError:
        pass
    return published_by(session, name, namespace)


def test_a_remapped_renamed_nodes_recording_and_replay_carry_the_dds_names(
        gear_dyn_replay, gear_dyn_domain, tmp_path):
    out = tmp_path / 'rig1.mcap'
    # the live run in a domain of its own: the replay's /diagnostics must not meet the live
    # node's in one subscription
    with TestDomain(tmp_path / 'live') as live:
        sim = live.sim({'record_path': str(out)}, namespace='rig1', name='gd2',
                       ros_args=REMAPS + ['-p', DURABLE + ':=transient_local'])
        sim.advance_to(0.3)             # past the live streams' anti-alias delay
        session = sim.session
        # the node's own DDS names (the graph): remapped, not the contract's templates
        dds = published_by(session, 'gd2', '/rig1')
        assert {'/rig1/mesh', '/rig1/clock', '/rig1/gd2/daq', '/diagnostics'} <= dds, dds
        assert not {'/rig1/gd2/mesh_state', '/clock'} & dds, dds
        assert '/rig1/mesh' in {t for t, _ in session.node.get_topic_names_and_types()}
        # a durability override names the remapped topic, reaches it, and warns of nothing
        durability = {t: {i.qos_profile.durability
                          for i in session.node.get_publishers_info_by_topic(t)}
                      for t in ('/rig1/mesh', '/rig1/gd2/daq')}
        assert durability == {'/rig1/mesh': {DurabilityPolicy.TRANSIENT_LOCAL},
                              '/rig1/gd2/daq': {DurabilityPolicy.VOLATILE}}
        assert 'unknown parameter' not in sim.log(), sim.log()[-3000:]
        # /diagnostics: '<fully qualified name without its slash>: <what>', hardware_id the
        # fully qualified name
        timing = live.statuses('rig1/gd2: timing')
        assert timing and {st.hardware_id for _, st in timing} == {'/rig1/gd2'}
        assert live.statuses('rig1/gd2: dynamics')
        assert not live.statuses('gear_dyn: timing')
        assert sim.stop() == 0

    with open(out, 'rb') as f:
        summary = make_reader(f).get_summary()
    recorded = {ch.topic for ch in summary.channels.values()}
    counts = {summary.channels[cid].topic: n
              for cid, n in summary.statistics.channel_message_counts.items()}
    on_dds = dds - {'/rosout'}
    if not tf2_msgs_available():        # recorded, but on DDS only where tf2_msgs imports
        on_dds |= {'/tf_static'}
    assert recorded == on_dds
    assert counts['/rig1/mesh'] > 0 and counts['/rig1/clock'] > 0

    # the replay: every message, on the recorded names (its own clock: no /clock of its own)
    replayable = recorded - (set() if tf2_msgs_available() else {'/tf_static'})
    run = gear_dyn_replay(out, rate=0)
    assert set(run.topics) == replayable
    for topic in ('/rig1/mesh', '/rig1/clock', '/rig1/gd2/daq'):
        assert len(run.streams[topic]) == counts[topic]
    # and on DDS, asked of the graph while a looping replay runs
    loop = gear_dyn_domain.spawn(find_executable('replay') + [
        str(out), '--loop', '--rate', '0.05', '--discovery-wait', '0'], name='loop')
    names = graph_names(gear_dyn_domain.session, 'gear_dyn_replay', '/',
                        replayable | {'/rosout'})
    assert loop.poll() is None, loop.log_tail()
    assert names - {'/rosout'} == replayable
    assert '/clock' not in names
    assert loop.stop() == 0, loop.log_tail()


def test_qos_override_names_follow_the_remaps(tmp_path):
    args = REMAPS + ['-r', 'gd2:~/daq:=/rig1/daq2', '-r', 'other:/rig1/gd2/events:=/x',
                     '-r', '__ns:=/rig1', '-r', '__node:=gd2']
    topics = qos_overrides.publisher_topics('gd2', '/rig1', args)
    assert {'/rig1/mesh', '/rig1/clock', '/rig1/daq2', '/rig1/gd2/events'} <= set(topics)
    assert not {'/rig1/gd2/mesh_state', '/clock', '/rig1/gd2/daq', '/x'} & set(topics)
    # the start-up check knows them: a good value is no warning, a bad one an error
    argv = ['sim', '--ros-args', *args, '-p', DURABLE.replace('mesh', 'daq2') + ':=volatile',
            '-p', DURABLE + ':=sometimes']
    checked = startup.check(argv, 'gd2', (), ('use_sim_time',))
    assert checked.unknown == [] and len(checked.errors) == 1
    assert DURABLE in checked.errors[0] and 'sometimes' in checked.errors[0]


# -- ros2 param dump / --params-file / ros2 param load ----------------------------------------
def _insert(tree, key, value):
    """ros2param's DumpVerb.insert_dict: 'a.b.c' -> {'a': {'b': {'c': value}}}."""
    head, *rest = key.split(PARAMETER_SEPARATOR_STRING, 1)
    if rest:
        _insert(tree.setdefault(head, {}), rest[0], value)
    else:
        tree[key] = value


def list_and_get(sim):
    """(sorted names, ParameterValue messages): ListParameters then GetParameters, as the
    dump verb calls them."""
    s = sim.session
    listed = s.call(sim.params.list_parameters(), SERVICE_S, 'ListParameters')
    names = sorted(listed.result.names)
    got = s.call(sim.params.get_parameters(names), SERVICE_S, 'GetParameters')
    return names, list(got.values)


def ros2_param_dump(sim):
    """What `ros2 param dump <node>` prints (ros2param/verb/dump.py, jazzy)."""
    names, values = list_and_get(sim)
    out = {sim.fqn: {'ros__parameters': {}}}
    for name, value in zip(names, values):
        _insert(out[sim.fqn]['ros__parameters'], name, parameter_value_to_python(value))
    return yaml.dump(out, default_flow_style=False) + '\n'      # print() adds the newline


def exact(value):
    """A ParameterValue as (type, exact content): doubles by their IEEE 754 bits."""
    py = parameter_value_to_python(value)
    if value.type == ParameterType.PARAMETER_DOUBLE:
        return value.type, struct.pack('<d', py)
    if value.type == ParameterType.PARAMETER_DOUBLE_ARRAY:
        return value.type, tuple(struct.pack('<d', v) for v in py)
    return value.type, tuple(py) if isinstance(py, list) else py


def exact_values(sim):
    names, values = list_and_get(sim)
    return {n: exact(v) for n, v in zip(names, values)}


def test_a_dump_loads_back_bit_for_bit(gear_dyn_sim, tmp_path):
    first = gear_dyn_sim(NON_DEFAULTS, namespace='rig1', name='gd2')
    before = exact_values(first)
    assert before['f_m'] == (ParameterType.PARAMETER_DOUBLE, struct.pack('<d', 0.1))
    dump = tmp_path / 'gd2.yaml'
    dump.write_text(ros2_param_dump(first))
    assert '/rig1/gd2:' in dump.read_text()

    # `ros2 param load`: rclpy reads 4.0e-05 back as the string '4e-05' and [] as a bool
    # array (str() then a YAML 1.1 guess); the node takes them as the doubles they spell
    msgs = parameter_dict_from_yaml_file(str(dump))
    assert msgs['half_backlash'].value.type == ParameterType.PARAMETER_STRING
    assert msgs['bearing_damping_ratios'].value.type == ParameterType.PARAMETER_BOOL_ARRAY
    assert msgs['bearing_half_clearance'].value.type != ParameterType.PARAMETER_DOUBLE_ARRAY
    res = first.session.call(first.params.load_parameter_file(str(dump)), SERVICE_S,
                             'SetParameters (ros2 param load)')
    results = dict(zip(msgs, res.results))
    assert len(res.results) == len(msgs)
    refused = {n: r.reason for n, r in results.items() if not r.successful}
    assert all('read-only' in why for why in refused.values()), refused
    for name in ('half_backlash', 'bearing_half_clearance', 'bearing_damping_ratios', 'f_m',
                 'pinion_torque', 'omega_h', 'epsilon'):
        assert results[name].successful, (name, results[name].reason)
    assert exact_values(first) == before            # loaded onto itself: nothing moved
    assert first.stop() == 0

    # `--params-file` of the dump: every parameter bit for bit, the fixture's own files only
    # repeat what the dump says (paused, real_time_factor, status_period)
    second = gear_dyn_sim(params_file=str(dump), namespace='rig1', name='gd2')
    after = exact_values(second)
    assert set(after) == set(before)
    assert {n: v for n, v in after.items() if v != before[n]} == {}


def test_a_torque_that_agrees_keeps_f_m_and_one_that_does_not_sets_it(gear_dyn_sim):
    sim = gear_dyn_sim()
    torque = sim.get('pinion_torque')['pinion_torque']
    nudged = torque * (1 + 1e-12)           # the torque 0.1 stands for, rounded otherwise
    sim.set(pinion_torque=nudged)
    assert sim.get('f_m', 'pinion_torque') == {'f_m': 0.1, 'pinion_torque': nudged}
    sim.set(pinion_torque=2 * torque)
    got = sim.get('f_m', 'pinion_torque')
    assert got['pinion_torque'] == 2 * torque and abs(got['f_m'] - 0.2) < 1e-12
