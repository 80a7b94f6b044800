"""The installed node with its Foxglove server on, a spec-written ws client, and DDS side by side.

One node process (``sim -p foxglove_port:=<free port>``); the client subscribes to every
advertised channel and decodes every message with the advertised ``ros2msg`` schema through
mcap_ros2 (independent of rclpy and of foxglove-sdk), and the bytes are compared with what a
DDS subscriber received for the same stamps.  Parameters and recording control go through the
protocol and are checked against GetParameters / SetParameters / Trigger over DDS.
"""

import ipaddress
import signal
import socket
import time

from foxglove_client import WsClient
from gear_dyn_ros import contract
from gear_dyn_ros.recording.reader import RunReader
from gear_dyn_ros.ros.node.sim_node import message_class
from mcap.reader import make_reader
from mcap_ros2._dynamic import generate_dynamic
import psutil
import pytest
import rclpy
from rclpy.serialization import deserialize_message, serialize_message
from sim_harness import HANG_TIMEOUT, Harness, NODE, SimProcess, START_TIMEOUT, stamp_ns
from std_msgs.msg import Float64MultiArray
from std_srvs.srv import Trigger

PREFIX = NODE            # protocol names are '/gear_dyn.<param>' as foxglove_bridge names them


def free_port() -> int:
    with socket.socket() as s:
        s.bind(('127.0.0.1', 0))
        return s.getsockname()[1]


def connect(port: int, timeout: float = START_TIMEOUT) -> WsClient:
    """The first start after a build compiles the kernel: wait, this is not a timing."""
    end = time.monotonic() + timeout
    while True:
        try:
            client = WsClient(f'ws://127.0.0.1:{port}')
            break
        except OSError:
            if time.monotonic() > end:
                raise
            time.sleep(0.2)
    expected = {contract.resolve(t) for t, _, _ in contract.TOPICS.values()}
    assert client.wait(lambda: expected <= {c['topic'] for c in client.channels.values()},
                       HANG_TIMEOUT)
    return client


@pytest.fixture(scope='module')
def node(tmp_path_factory):
    rclpy.init()
    tmp = tmp_path_factory.mktemp('foxglove_node')
    port = free_port()
    h = Harness('gear_dyn_foxglove_test')
    spectra = []                # ~/spectrum is not in contract.TOPICS: its own raw reader
    h.node.create_subscription(Float64MultiArray, NODE + '/spectrum', spectra.append, 10,
                               raw=True)
    h.spectra = spectra
    proc = client = None
    try:
        # 1/20 of real time: the Python DDS reader of the comparison keeps up with the events
        proc = SimProcess(['-p', f'foxglove_port:={port}', '-p', f'record_path:={tmp}/',
                           '-p', 'real_time_factor:=0.05'],
                          tmp_path_factory.mktemp('foxglove_node_sim'))
        h.wait_ready()
        client = connect(port)
        yield proc, h, client, port
    finally:
        if client is not None:
            client.close()
        h.destroy()
        if proc is not None:
            proc.stop(signal.SIGINT)
        rclpy.shutdown()


def same_cdr(dds: bytes, ws: bytes) -> bool:
    """True if the DDS bytes are the ws bytes, up to the wire padding of Fast DDS.

    The node hands one bytes object to rmw and to its sinks; rmw_fastrtps pads the serialized
    payload with zeros to a multiple of 4 bytes on the wire (what a raw DDS reader then gets).
    """
    pad = len(dds) - len(ws)
    return dds[:len(ws)] == ws and 0 <= pad < 4 and dds[len(ws):] == bytes(pad) \
        and (pad == 0 or len(dds) % 4 == 0)


def _dds_stamp(key: str, data: bytes) -> int:
    msg = deserialize_message(data, message_class(contract.TOPICS[key][1]))
    return stamp_ns(msg.clock if key == 'clock' else msg.header.stamp)


def test_every_channel_carries_the_dds_bytes_and_decodes_with_its_schema(node):
    _, h, client, _ = node
    topics = client.subscribe_all()
    by_topic = {contract.resolve(t): k for k, (t, _, _) in contract.TOPICS.items()}
    for ch in client.channels.values():
        assert ch['encoding'] == 'cdr' and ch['schemaEncoding'] == 'ros2msg', ch
    # Until every channel has carried a message (a count: the events and Poincare clouds are
    # the sparse ones), the DDS side spun meanwhile.
    assert h.spin_until(lambda: all(client.received.get(topics[t]) for t in by_topic),
                        HANG_TIMEOUT), \
        {t: len(client.received.get(topics[t], ())) for t in by_topic}
    client.unsubscribe_all()
    ws_first = {key: client.received[topics[t]][0][0] for t, key in by_topic.items()}

    def overlap() -> bool:            # the Python DDS reader lags behind the event stream
        return all(h.received[k] and _dds_stamp(k, h.received[k][-1]) >= ws_first[k]
                   for k in ws_first)
    assert h.spin_until(overlap, HANG_TIMEOUT), [
        (k, ws_first[k], h.received[k] and _dds_stamp(k, h.received[k][-1]))
        for k in ws_first]
    assert not client.errors, client.errors
    for topic, key in by_topic.items():
        ch = client.channels[topics[topic]]
        decode = generate_dynamic(ch['schemaName'], ch['schema'])[ch['schemaName']]
        ws = list(client.received[topics[topic]])
        for log_time, payload in ws:             # every message decodes; stamps agree
            msg = decode(payload)
            stamp = msg.clock if key == 'clock' else msg.header.stamp
            assert stamp.sec * 10**9 + stamp.nanosec == log_time, (topic, log_time)
        dds = {}
        for data in h.received[key]:
            dds.setdefault(_dds_stamp(key, data), []).append(bytes(data))
        wsd = {}
        for log_time, payload in ws:
            wsd.setdefault(log_time, []).append(payload)
        common = sorted(set(dds) & set(wsd))
        assert common, (f'{topic}: no stamp seen by both DDS and Foxglove', len(dds),
                        len(wsd), min(dds, default=0), max(dds, default=0), min(wsd), max(wsd))
        for stamp in common:
            a, b = sorted(dds[stamp]), sorted(wsd[stamp])
            assert len(a) == len(b) and all(map(same_cdr, a, b)), (topic, stamp)


def test_spectrum_channel_carries_the_dds_bytes(node):
    _, h, client, _ = node
    topics = client.subscribe_all()
    cid = topics[NODE + '/spectrum']
    ch = client.channels[cid]
    assert ch['schemaName'] == 'std_msgs/msg/Float64MultiArray'
    decode = generate_dynamic(ch['schemaName'], ch['schema'])[ch['schemaName']]

    def common() -> bool:
        ws = [p for _, p in client.received.get(cid, ())]
        return any(same_cdr(d, w) for d in map(bytes, h.spectra) for w in ws)
    assert h.spin_until(common, HANG_TIMEOUT), (len(h.spectra),
                                                len(client.received.get(cid, ())))
    client.unsubscribe_all()
    msg = decode(client.received[cid][-1][1])
    assert [d.size for d in msg.layout.dim] == [7, 2049]
    assert len(msg.data) == 7 * 2049 and msg.data[0] == 0.0


def test_parameter_updates_reach_subscribed_clients(node):
    _, h, client, _ = node
    name = PREFIX + '.f_m'
    client.send({'op': 'subscribeParameterUpdates', 'parameterNames': [name]})
    # The server handles one client's requests in order: once a later request is answered,
    # the subscription is in place (a barrier, not a delay).
    client.get_parameters([name], 'after-subscribe')
    value = 0.12 if h.get(['f_m'])['f_m'] != 0.12 else 0.11
    n = len(client.parameter_values)
    h.set_ok(f_m=value)                          # over DDS, not through the protocol

    def pushed() -> bool:
        return any(p['name'] == name and p['value'] == value
                   for m in client.parameter_values[n:] for p in m['parameters'])
    assert client.wait(pushed, HANG_TIMEOUT), client.parameter_values[n:]
    client.send({'op': 'unsubscribeParameterUpdates', 'parameterNames': [name]})


def test_unknown_parameter_is_refused_with_a_status(node):
    _, _, client, _ = node
    n = len(client.statuses)
    reply = client.set_parameters([{'name': PREFIX + '.no_such_parameter', 'value': 1.0,
                                    'type': 'float64'}], 'unknown')
    assert reply == {}
    assert client.wait(lambda: len(client.statuses) > n, HANG_TIMEOUT)
    assert 'no_such_parameter' in client.statuses[-1]['message']


def test_simulation_time_is_the_server_time(node):
    _, h, client, _ = node
    topics = client.subscribe_all()
    n = len(client.times)
    # Six server times after the subscription (counts; the DDS side spun meanwhile), and the
    # /clock messages up to the last of them (stamps): then the two can be compared.
    assert h.spin_until(lambda: len(client.times) > n + 5, HANG_TIMEOUT)
    times = client.times[n:]
    assert h.spin_until(lambda: client.received.get(topics['/clock']) and
                        client.received[topics['/clock']][-1][0] >= times[-1], HANG_TIMEOUT)
    assert times == sorted(times)
    clock = client.received[topics['/clock']]
    assert times[-1] in {t for t, _ in clock} or abs(times[-1] - clock[-1][0]) < 10**9
    client.unsubscribe_all()


def test_omega_h_good_and_bad_through_the_protocol(node):
    _, h, client, _ = node
    name = PREFIX + '.omega_h'
    before = h.get(['omega_h'])['omega_h']
    good = 1.25 if before != 1.25 else 1.3
    reply = client.set_parameters([{'name': name, 'value': good, 'type': 'float64'}], 'good')
    assert reply == {name: good}
    assert h.get(['omega_h'])['omega_h'] == good
    assert client.get_parameters([name], 'get1') == {name: good}

    for bad, field in ((-1.0, {'value': -1.0, 'type': 'float64'}),
                       ('fast', {'value': 'fast'})):
        dds_reason = h.set(omega_h=bad)[0]
        assert not dds_reason.successful
        n = len(client.statuses)
        reply = client.set_parameters([dict(field, name=name)], f'bad-{bad}')
        assert reply == {name: good}, 'a refused value must leave the parameter as it was'
        assert client.wait(lambda: len(client.statuses) > n, HANG_TIMEOUT)
        status = client.statuses[-1]
        assert status['level'] == 2 and dds_reason.reason in status['message'], \
            (status, dds_reason.reason)
        assert h.get(['omega_h'])['omega_h'] == good
    # the simulation runs with the good value: its diagnostics report it (DDS may lag a bit)

    def reported() -> float:
        msgs = h.messages('diagnostics')
        if not msgs:
            return float('nan')
        dyn = [s for s in msgs[-1].status if s.name == 'gear_dyn: dynamics']
        return float({kv.key: kv.value for kv in dyn[0].values}['omega_h'])
    assert h.spin_until(lambda: reported() == good, HANG_TIMEOUT), reported()


def test_all_parameters_listed_with_types(node):
    _, h, client, _ = node
    params = client.get_parameters([], 'all')
    assert PREFIX + '.omega_h' in params and PREFIX + '.foxglove_port' in params
    assert isinstance(params[PREFIX + '.sample_rate'], float)
    assert all(k.startswith(PREFIX + '.') for k in params)


def _trigger(client: WsClient, name: str):
    data = client.call_service(NODE + '/' + name, serialize_message(Trigger.Request()))
    r = deserialize_message(data, Trigger.Response)
    return r.success, r.message


def _dds_trigger(h: Harness, name: str):
    cli = h.node.create_client(Trigger, NODE + '/' + name)
    try:
        assert cli.wait_for_service(timeout_sec=HANG_TIMEOUT)
        r = h.call(cli, Trigger.Request())
        return r.success, r.message
    finally:
        h.node.destroy_client(cli)


def test_start_and_stop_recording_through_services(node):
    _, h, client, _ = node
    assert {NODE + '/start_recording', NODE + '/stop_recording'} <= set(client.services)
    srv = client.services[NODE + '/start_recording']
    assert srv['type'] == 'std_srvs/srv/Trigger'
    _trigger(client, 'stop_recording')          # the launch-time recording, if still on
    assert _trigger(client, 'stop_recording') == _dds_trigger(h, 'stop_recording') == \
        (False, 'not recording')
    # Run first in its module, the node may not be past the live filter's latency (350 ms of
    # simulation time, 7 s at this real_time_factor): wait until every live stream has begun.
    assert h.spin_until(lambda: all(h.received[k] for k in contract.TOPICS), HANG_TIMEOUT), \
        [k for k in contract.TOPICS if not h.received[k]]
    topics = client.subscribe_all()
    ok, path = _trigger(client, 'start_recording')
    assert ok and path.endswith('.mcap'), path
    dds = _dds_trigger(h, 'start_recording')
    assert dds == (False, f'already recording to {path}')
    assert _trigger(client, 'start_recording') == dds
    # Recording until every stream has carried two more messages to the client (counts): the
    # recorder takes the same bytes when they are sent.
    streams = {topics[contract.resolve(t)] for k, (t, _, _) in contract.TOPICS.items()
               if k != 'diagnostics'}
    since = {cid: len(client.received.get(cid, ())) for cid in streams}
    assert h.spin_until(lambda: all(len(client.received.get(cid, ())) >= since[cid] + 2
                                    for cid in streams), HANG_TIMEOUT)
    ok, message = _trigger(client, 'stop_recording')
    assert ok and message.startswith(f'closed {path}'), message
    client.unsubscribe_all()
    with RunReader(path) as run:
        assert len(run.samples().t) > 0
    # the recorder got the same bytes as the Foxglove client, message for message
    ws = {}
    for topic, cid in topics.items():
        for log_time, payload in client.received.get(cid, ()):
            ws.setdefault((topic, log_time), []).append(payload)
    with open(path, 'rb') as f:
        recorded = {}
        for _, channel, m in make_reader(f).iter_messages():
            recorded.setdefault((channel.topic, m.log_time), []).append(bytes(m.data))
    common = set(ws) & set(recorded)
    assert {t for t, _ in common} >= {contract.resolve(t) for t, _, _ in
                                      contract.TOPICS.values()} - {'/diagnostics'}
    for key in common:
        assert sorted(ws[key]) == sorted(recorded[key]), key


def _loopback(ip: str) -> bool:
    return ipaddress.ip_address(ip.split('%')[0]).is_loopback


def test_server_listens_on_loopback_only(node):
    proc, _, _, port = node
    conns = psutil.Process(proc.proc.pid).net_connections(kind='tcp')
    mine = [c for c in conns if c.laddr and c.laddr.port == port]
    assert mine, 'the server socket was not found'
    for c in conns:
        assert _loopback(c.laddr.ip), c
        if c.raddr:
            assert _loopback(c.raddr.ip), c
    for addrs in psutil.net_if_addrs().values():
        for a in addrs:
            if a.family != socket.AF_INET or _loopback(a.address):
                continue
            with socket.socket() as s:          # reachable only through loopback
                s.settimeout(2.0)
                assert s.connect_ex((a.address, port)) != 0, a.address
