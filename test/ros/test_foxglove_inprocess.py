"""The Foxglove path of an in-process node, read by the spec-written client (real websocket).

The node runs as fast as possible and is stepped by this thread (its executor), so the tests
wait on message counts and simulation time, not on the wall clock.  Checked here: every
channel's payload is exact CDR (every padding byte zero, nothing after the last field: rosbags
re-serialises it to the same bytes), service responses too; ``/tf_static`` is advertised and
reaches every subscriber, also one that comes late, stamped with the simulation time of the
subscription; the first ``~/spectrum`` after a
resubscription is stamped after it.
"""

import threading
import time

from foxglove_client import WsClient
from gear_dyn_ros import contract
from gear_dyn_ros.recording import schemas
from mcap_ros2._dynamic import generate_dynamic
import pytest
import rclpy
from rclpy.parameter import Parameter
from rclpy.serialization import deserialize_message, serialize_message
from sim_harness import fast_node
from std_srvs.srv import Trigger
from test_foxglove_node import free_port
from cdr_check import assert_exact_cdr

NODE = '/' + contract.NODE_NAME
SPECTRUM = NODE + '/spectrum'
# A small stream: the client's reader is Python, the node runs as fast as it can.
RATES = dict(sample_rate=3200.0, daq_rate=3200.0, live_rate=400.0)
WAIT_S = 120.0                  # a bound for a busy machine, not a timing


def pump(node, until, timeout: float = WAIT_S) -> bool:
    """Spin the node (its timers integrate, the bridge's hand-offs run) until ``until()``."""
    end = time.monotonic() + timeout
    while not until():
        if time.monotonic() > end:
            return until()
        rclpy.spin_once(node, timeout_sec=0.005)
    return True


@pytest.fixture(scope='module')
def served():
    rclpy.init()
    port = free_port()
    node = fast_node(foxglove_port=port, **RATES)
    clients = []

    def client() -> WsClient:
        c = WsClient(f'ws://127.0.0.1:{port}')
        clients.append(c)
        assert pump(node, lambda: SPECTRUM in {ch['topic'] for ch in c.channels.values()}), \
            c.channels
        return c
    try:
        yield node, client
    finally:
        for c in clients:
            c.close()
        node.destroy_node()
        rclpy.shutdown()


def _subscribe(client: WsClient, topics, first_id: int = 1):
    """Subscribe to ``topics``; channel id by topic."""
    ids = {ch['topic']: cid for cid, ch in client.channels.items() if ch['topic'] in topics}
    subs = []
    for i, (topic, cid) in enumerate(sorted(ids.items())):
        client._sub_to_channel[first_id + i] = cid
        subs.append({'id': first_id + i, 'channelId': cid})
    client.send({'op': 'subscribe', 'subscriptions': subs})
    return ids


def _unsubscribe(client: WsClient, sub_ids) -> None:
    client.send({'op': 'unsubscribe', 'subscriptionIds': list(sub_ids)})


def test_every_channel_is_exact_cdr_and_decodes_with_its_schema(served):
    node, new_client = served
    client = new_client()
    topics = client.subscribe_all()
    assert contract.TF_STATIC in topics and contract.PARAMETER_EVENTS in topics
    got = client.received

    def have(t):
        return len(got.get(topics[t], ())) > 0
    assert pump(node, lambda: have(SPECTRUM) and have('/diagnostics'))
    node.set_parameters([Parameter('omega_h', value=0.93)])       # one /parameter_events
    assert pump(node, lambda: all(have(t) for t in topics)), \
        sorted(t for t in topics if not have(t))
    client.unsubscribe_all()
    assert not client.errors, client.errors
    for topic, cid in sorted(topics.items()):
        ch = client.channels[cid]
        decode = generate_dynamic(ch['schemaName'], ch['schema'])[ch['schemaName']]
        payloads = [p for _, p in got[cid]]
        for data in payloads[:25] + payloads[-25:]:
            assert_exact_cdr(data, ch['schemaName'])
            decode(data)


class _Collect:
    """A sink of the node (as the recorder is): every message it is handed, by topic."""

    def __init__(self) -> None:
        self.got = {}

    def write_many(self, topic, type_name, qos, datas, stamps) -> None:
        self.got.setdefault(topic, (type_name, []))[1].extend(bytes(d) for d in datas)


def test_every_topic_the_sinks_get_is_exact_cdr(served):
    """The node's own encoders, as the recorder (and DDS) get their bytes."""
    node, _ = served
    sink = _Collect()
    node.add_sink(sink)
    try:
        want = {node.topic_name(k) for k in contract.TOPICS} | {SPECTRUM, contract.TF_STATIC}
        assert pump(node, lambda: want <= set(sink.got)), sorted(want - set(sink.got))
        node.set_parameters([Parameter('omega_h', value=0.95)])
        assert pump(node, lambda: contract.PARAMETER_EVENTS in sink.got)
    finally:
        node.remove_sink(sink)
    for topic, (type_name, datas) in sorted(sink.got.items()):
        for data in datas[:25] + datas[-25:]:
            assert_exact_cdr(data, type_name)


def test_tf_static_reaches_every_subscriber_also_a_late_one(served):
    node, new_client = served
    first, late = new_client(), new_client()
    a = _subscribe(first, {contract.TF_STATIC, '/clock'})
    assert pump(node, lambda: first.received.get(a[contract.TF_STATIC]))
    assert pump(node, lambda: len(first.received.get(a['/clock'], ())) > 10)
    assert len(first.received[a[contract.TF_STATIC]]) == 1   # once per subscription ...
    clock_seen = first.received[a['/clock']][10][0]
    b = _subscribe(late, {contract.TF_STATIC})                      # the server is a sink now
    assert pump(node, lambda: late.received.get(b[contract.TF_STATIC]))
    ch = late.channels[b[contract.TF_STATIC]]
    assert ch['schemaName'] == contract.TF_MESSAGE_TYPE and ch['encoding'] == 'cdr'
    assert ch['schema'] == schemas.message_definition(contract.TF_MESSAGE_TYPE)
    assert pump(node, lambda: len(first.received[a[contract.TF_STATIC]]) == 2)   # ... to all
    for client, ids in ((first, a), (late, b)):
        stamp, data = client.received[ids[contract.TF_STATIC]][-1]
        # stamped when it reached the subscriber (the simulation time of the subscription)
        assert stamp >= clock_seen and data == node.tf_static_data
        assert_exact_cdr(data, contract.TF_MESSAGE_TYPE)
        msg = generate_dynamic(ch['schemaName'], ch['schema'])[ch['schemaName']](data)
        assert sorted(t.child_frame_id for t in msg.transforms) == ['gear_bearing',
                                                                    'pinion_bearing']
    _unsubscribe(first, [1, 2])
    _unsubscribe(late, [1])


def test_first_spectrum_after_a_resubscription_is_stamped_after_it(served):
    node, new_client = served
    client = new_client()
    ids = _subscribe(client, {SPECTRUM})
    cid = ids[SPECTRUM]
    assert pump(node, lambda: len(client.received.get(cid, ())) >= 2)
    _unsubscribe(client, [1])
    pump(node, lambda: False, timeout=0.5)          # the unsubscription reaches the node
    n = len(client.received[cid])
    t_off = node.simulator.t
    assert pump(node, lambda: node.simulator.t > t_off + 1.0)       # 4 periods unwatched
    t_sub = node.simulator.t
    _subscribe(client, {SPECTRUM}, first_id=2)
    assert pump(node, lambda: len(client.received[cid]) > n)
    stamp, data = client.received[cid][n]
    assert stamp > t_sub * 1e9, (stamp / 1e9, t_sub)
    assert_exact_cdr(data, 'std_msgs/msg/Float64MultiArray')
    _unsubscribe(client, [2])


def test_service_responses_are_exact_cdr(served):
    node, new_client = served
    client = new_client()
    assert pump(node, lambda: NODE + '/stop_recording' in client.services)
    out = {}

    def call():
        out['data'] = client.call_service(NODE + '/stop_recording',
                                          serialize_message(Trigger.Request()))
    caller = threading.Thread(target=call)
    caller.start()
    assert pump(node, lambda: not caller.is_alive())
    caller.join()
    assert_exact_cdr(out['data'], 'std_srvs/srv/Trigger_Response')
    reply = deserialize_message(out['data'], Trigger.Response)
    assert reply.success is False and reply.message == 'not recording'


@pytest.mark.xfail(strict=True, reason='foxglove-sdk 0.30.3 drops an empty '
                   'subscribeParameterUpdates before the server listener sees it, and filters '
                   'parameterValues by its own per-client name table (docs/foxglove.md)')
def test_an_empty_parameter_subscription_means_every_parameter(served):
    node, new_client = served
    client = new_client()
    client.send({'op': 'subscribeParameterUpdates', 'parameterNames': []})
    pump(node, lambda: False, timeout=0.5)
    n = len(client.parameter_values)
    node.set_parameters([Parameter('f_m', value=0.104)])

    def pushed() -> bool:
        return any(p['name'] == NODE + '.f_m' for m in client.parameter_values[n:]
                   for p in m['parameters'])
    assert pump(node, pushed, timeout=5.0)
