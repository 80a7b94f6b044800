"""Shared test harness: the installed ``sim`` node started by the package's test kit
(``gear_dyn_ros.testing``: :class:`SimProcess`, :func:`run_sim`), a test rclpy node.

The test node subscribes to every topic of contract.TOPICS with ``raw=True`` (bytes kept
as they arrive, deserialised later with rclpy), and talks to the node through the real
rcl_interfaces SetParameters / GetParameters services.
"""

from __future__ import annotations

import os
from pathlib import Path
import signal
import subprocess
import time
from typing import Any, Callable, Dict, List, Optional

from gear_dyn_ros import contract
from gear_dyn_ros.model import GearParams, PARAM_NAMES
from gear_dyn_ros.ros.node.sim_node import message_class
from gear_dyn_ros.testing.processes import find_executable
import rclpy
from rcl_interfaces.msg import Parameter as ParameterMsg
from rcl_interfaces.srv import GetParameters, SetParameters
from rclpy.executors import SingleThreadedExecutor
from rclpy.parameter import Parameter
from rclpy.qos import HistoryPolicy, QoSProfile, ReliabilityPolicy
from rclpy.serialization import deserialize_message

ROOT = Path(__file__).resolve().parents[2]
PREFIX = Path(os.environ.get('GEAR_DYN_ROS_PREFIX', ROOT / 'install' / 'gear_dyn_ros'))
# Where colcon installs the node (checked by test_installed_executable_exists); nodes are
# started through the kit, whose find_executable('sim') looks it up as ``ros2 run`` does.
SIM_EXE = PREFIX / 'lib' / 'gear_dyn_ros' / 'sim'
NODE = '/' + contract.NODE_NAME
# First start after a build compiles the numba kernel: be generous, this is not a timing.
START_TIMEOUT = 300.0
# Upper bound of every wait on a count or a stamp: it only turns a hang into a failure.
HANG_TIMEOUT = 600.0
HOLDING = 'holding at stop_time'


class SimProcess:
    """The installed node started by the package's own test kit, in this session's domain.

    A thin wrapper over ``gear_dyn_ros.testing``: ``TestDomain(workdir, domain=<this
    session's ROS_DOMAIN_ID>).sim(...)`` starts the node (the installed executable as the kit
    finds it, a process group of its own, SIGTERM when this process dies) and returns once its
    parameter services are up and its first /diagnostics arrived; the :class:`Harness` on the
    default rclpy context, created before (so that it is matched before the node sends
    anything), talks to it in the same domain.  The domain is the one test/conftest.py
    claimed for the session: given to the kit, which neither claims nor releases it.

    ``args`` are the node's ROS arguments (``-p name:=value``, ``--params-file``); they come
    after the kit's parameter files and win.  The kit's own start values (paused, as fast as
    possible, no status line) are replaced by the node's defaults, so a test that sets none of
    them gets the node as ``ros2 run`` starts it.  ``workdir``: the kit's folder for this node
    (its parameter files and ``sim-N/sim.log``).  ``domain``: instead, a TestDomain of the
    caller's (``gear_dyn_domain``) to start the node in, for a test without a Harness; the
    caller closes it.
    """

    def __init__(self, args: List[str], workdir: Optional[Path] = None, *, domain=None,
                 start_timeout: float = START_TIMEOUT) -> None:
        from gear_dyn_ros.testing import TestDomain
        if (workdir is None) == (domain is None):
            raise TypeError('SimProcess: a workdir (the session domain) or a domain')
        self._own = domain is None
        self.domain = TestDomain(Path(workdir), domain=session_domain()) if self._own \
            else domain
        try:
            self.sim = self.domain.sim(node_start_values(), ros_args=list(args),
                                       start_timeout=start_timeout)
        except BaseException:
            self._close_domain()
            raise
        self.proc = self.sim.child.proc
        self.log_path = self.sim.child.log_path

    def log(self) -> str:
        return self.sim.log()

    def stop(self, sig: int = signal.SIGINT, timeout: float = 30.0) -> Optional[int]:
        """Send ``sig`` to the node; return its exit code (None if it had to be killed after
        ``timeout``).  Then the kit stops what is left of its process group and closes the
        test-kit session of this node."""
        try:
            if self.proc.poll() is None:
                self.proc.send_signal(sig)
                try:
                    self.proc.wait(timeout)
                except subprocess.TimeoutExpired:
                    self.sim.child.kill()
                    return None
            return self.proc.returncode
        finally:
            self.close()

    def close(self) -> None:
        """Stop the node if it still runs (kit: SIGINT, SIGTERM, SIGKILL), close the log and
        the kit's session (idempotent)."""
        try:
            self.sim.child.stop()
        finally:
            self._close_domain()

    def _close_domain(self) -> None:
        if self._own:
            self.domain.close()


def session_domain() -> int:
    """This test session's ROS_DOMAIN_ID (claimed by test/conftest.py; 0 is rmw's default)."""
    return int(os.environ.get('ROS_DOMAIN_ID') or 0)


def node_start_values() -> Dict[str, Any]:
    """The node's own start values of what the kit's Sim starts differently (paused, as fast
    as possible, no status line): the installed parameter file's, else the declared default."""
    from gear_dyn_ros.model.params_file import default_params_file, read_ros_parameters
    from gear_dyn_ros.testing.sim import DEFAULTS, START_DEFAULTS
    names = ('paused',) + tuple(START_DEFAULTS)
    shipped = read_ros_parameters(default_params_file())
    return {n: shipped.get(n, DEFAULTS[n]) for n in names}


def sim_command(*ros_args: str) -> List[str]:
    """The installed node's command as the kit finds it (``find_executable('sim')``), with
    ``ros_args`` after ``--ros-args``.  Run it with a TestDomain's ``env()``."""
    return find_executable('sim') + ['--ros-args', *ros_args]


def run_sim(domain, *ros_args: str, timeout: float, cwd=None) -> subprocess.CompletedProcess:
    """Run the installed node to its exit in ``domain`` (a TestDomain such as the
    ``gear_dyn_domain`` fixture: its environment), stdout and stderr captured as text; for a
    start that must fail.  ``timeout`` only ends a hang."""
    return subprocess.run(sim_command(*ros_args), env=domain.env(), capture_output=True,
                          text=True, timeout=timeout, cwd=cwd)


class Harness:
    """A test node with raw subscriptions to every topic and parameter service clients."""

    def __init__(self, name: str = 'gear_dyn_test', keys=None, depth: int = 0) -> None:
        self.node = rclpy.create_node(name)
        self.executor = SingleThreadedExecutor()
        self.executor.add_node(self.node)
        self.received: Dict[str, List[bytes]] = {k: [] for k in contract.TOPICS}
        self.arrival: Dict[str, List[float]] = {k: [] for k in contract.TOPICS}
        self._decoded: Dict[str, List[Any]] = {}
        self._subs = []
        self._keys = []
        for key, (topic, type_name, spec) in contract.TOPICS.items():
            if keys is not None and key not in keys:
                continue
            self._keys.append(key)
            qos = QoSProfile(
                history=HistoryPolicy.KEEP_LAST if depth else HistoryPolicy.KEEP_ALL,
                depth=depth or 1,
                reliability=(ReliabilityPolicy.RELIABLE if spec[0] == 'reliable'
                             else ReliabilityPolicy.BEST_EFFORT))
            self._subs.append(self.node.create_subscription(
                message_class(type_name), contract.resolve(topic), self._callback(key), qos,
                raw=True))
        self.set_client = self.node.create_client(SetParameters, NODE + '/set_parameters')
        self.get_client = self.node.create_client(GetParameters, NODE + '/get_parameters')

    def _callback(self, key: str) -> Callable[[bytes], None]:
        def cb(data: bytes) -> None:
            self.received[key].append(data)
            self.arrival[key].append(time.monotonic())
        return cb

    def spin_until(self, predicate: Callable[[], bool], timeout: float) -> bool:
        end = time.monotonic() + timeout
        while time.monotonic() < end:
            if predicate():
                return True
            self.executor.spin_once(timeout_sec=0.05)
        return predicate()

    def spin_for(self, seconds: float) -> None:
        self.spin_until(lambda: False, seconds)

    def wait_ready(self, timeout: float = START_TIMEOUT) -> None:
        """Node up (services), and our subscriptions matched to its publishers."""
        assert self.set_client.wait_for_service(timeout_sec=timeout), 'node never came up'
        assert self.get_client.wait_for_service(timeout_sec=timeout)
        topics = [contract.resolve(t) for t, _, _ in contract.TOPICS.values()]  # all up
        # The parameter services exist from the node's first moment; its publishers only after
        # the kernels are loaded, which on a cold numba cache is a compilation: same time-out.
        ok = self.spin_until(lambda: all(self.node.count_publishers(t) >= 1 for t in topics),
                             timeout)
        assert ok, 'node publishers not discovered'
        # Every reader matched with its writer (counts), then the reverse match shown by a
        # message: the first /diagnostics (1 Hz of wall time, paused or not) that arrives.
        # The node's writers were matched with all of this node's readers in one discovery
        # exchange, so from here on nothing it sends is missed.
        subs = [(sub, sub.topic_name) for sub in self._subs]
        ok = self.spin_until(lambda: all(sub.get_publisher_count() >= 1 for sub, _ in subs),
                             timeout)
        assert ok, [name for sub, name in subs if sub.get_publisher_count() < 1]
        if 'diagnostics' in self._keys:
            n = len(self.received['diagnostics'])
            assert self.spin_until(lambda: len(self.received['diagnostics']) > n, timeout), \
                'no /diagnostics from the node'

    def hold(self, stop: float, timeout: float = HANG_TIMEOUT) -> Dict[str, str]:
        """Run the node to simulation time ``stop`` (``stop_time``, unpaused) and return the
        totals of the first /diagnostics report that says it holds there (``messages_<key>``:
        what it sent per topic).  Stepping in simulation time: nothing here depends on how
        fast the machine is, the time-out only ends a hang."""
        n = len(self.received['diagnostics'])
        self.set_ok(stop_time=float(stop), paused=False)
        return self.wait_held(stop, n, timeout)

    def wait_held(self, stop: float, start: int = 0,
                  timeout: float = HANG_TIMEOUT) -> Dict[str, str]:
        """The totals of the first /diagnostics report from message ``start`` on that says
        the node holds at ``stop`` [s] of simulation time or later (see :meth:`hold`)."""
        n = start
        stop_ns = round(stop * 1e9)
        found: List[Dict[str, str]] = []

        def held() -> bool:
            for msg in self.messages('diagnostics', n):
                if stamp_ns(msg.header.stamp) < stop_ns - 2:
                    continue
                for st in msg.status:
                    if st.message == HOLDING:
                        found.append({kv.key: kv.value for kv in st.values})
                        return True
            return False
        assert self.spin_until(held, timeout), f'the node never held at {stop} s'
        return found[0]

    def wait_sent(self, totals: Dict[str, str], keys, timeout: float = HANG_TIMEOUT) -> None:
        """Until every topic of ``keys`` holds as many messages as the node reports sent."""
        want = {k: int(totals[f'messages_{k}']) for k in keys}
        ok = self.spin_until(lambda: all(len(self.received[k]) >= n for k, n in want.items()),
                             timeout)
        assert ok, {k: (len(self.received[k]), n) for k, n in want.items()}

    def messages(self, key: str, start: int = 0) -> List[Any]:
        """Received messages deserialised by rclpy (each one once, then cached)."""
        cls = message_class(contract.TOPICS[key][1])
        done = self._decoded.setdefault(key, [])
        raw = self.received[key]
        done.extend(deserialize_message(b, cls) for b in raw[len(done):])
        return done[start:]

    def call(self, client, request, timeout: float = HANG_TIMEOUT):
        future = client.call_async(request)
        assert self.spin_until(future.done, timeout), 'service call timed out'
        return future.result()

    def set(self, **values: Any) -> List[Any]:
        """SetParameters with one entry per value; returns the SetParametersResult list."""
        req = SetParameters.Request()
        for name, value in values.items():
            if isinstance(value, ParameterMsg):
                req.parameters.append(value)
            else:
                req.parameters.append(Parameter(name, value=value).to_parameter_msg())
        return self.call(self.set_client, req).results

    def set_ok(self, **values: Any) -> None:
        results = self.set(**values)
        assert all(r.successful for r in results), [r.reason for r in results]

    def get(self, names: List[str]) -> Dict[str, Any]:
        req = GetParameters.Request(names=list(names))
        res = self.call(self.get_client, req)
        return {n: Parameter.from_parameter_msg(ParameterMsg(name=n, value=v)).value
                for n, v in zip(names, res.values)}

    def gear_params(self) -> GearParams:
        """The node's model parameters, read back through GetParameters."""
        values = self.get(list(PARAM_NAMES))
        kw = {}
        for name, value in values.items():
            if value is None:
                value = []
            if not isinstance(value, (str, bool, int, float)):
                value = [float(v) for v in value]
            kw[name] = value
        return GearParams().with_changes(**kw)

    def destroy(self) -> None:
        self.executor.remove_node(self.node)
        self.executor.shutdown()
        self.node.destroy_node()


def fast_node(**params: Any):
    """An in-process SimNode as fast as possible and without its status line, plus ``params``
    (in order: a ``record_path`` given last starts recording with the others set)."""
    from gear_dyn_ros.ros.node.sim_node import SimNode
    values = {'real_time_factor': 0.0, 'status_period': 0.0, **params}
    return SimNode(parameter_overrides=[Parameter(k, value=v) for k, v in values.items()])


def spin_to(node, t: float) -> None:
    """Spin an in-process node until its simulation time reaches ``t`` [s]."""
    while node.simulator.t < t - 1e-9:
        rclpy.spin_once(node, timeout_sec=0.01)


def spin_to_hold(node, timeout: float = HANG_TIMEOUT) -> None:
    """Spin an in-process node until it holds at its ``stop_time``.

    The node says so in the work loop's pass after the last chunk: when the chunk that
    reached ``stop_time`` used up the tick's budget (a loaded machine), that pass comes in the
    next tick, so reaching the time (:func:`spin_to`) is not yet holding.  The time-out only
    ends a hang."""
    end = time.monotonic() + timeout
    while not node.pacing.holding:
        assert time.monotonic() < end, f'the node never held (t = {node.simulator.t} s)'
        rclpy.spin_once(node, timeout_sec=0.01)


def stamp_ns(stamp) -> int:
    return stamp.sec * 1_000_000_000 + stamp.nanosec


def raw_param(name: str, type_: int, **fields: Any) -> ParameterMsg:
    """A Parameter message of any (possibly wrong) type, for rejection tests."""
    from rcl_interfaces.msg import ParameterValue
    return ParameterMsg(name=name, value=ParameterValue(type=type_, **fields))


def wait_exit(proc: SimProcess, sig: int) -> float:
    t0 = time.monotonic()
    code = proc.stop(sig)
    assert code == 0, f'exit code {code}\n{proc.log()[-3000:]}'
    return time.monotonic() - t0


def subscribe_all(seconds: float) -> Dict[str, int]:
    """Be 'a subscriber on every topic' for ``seconds``; message counts per topic.

    The DDS readers (C++ threads) receive everything; Python only takes what is left in the
    10-deep queues at the end, so this listener costs the machine little CPU.
    """
    rclpy.init()
    h = Harness('gear_dyn_listener', depth=10)
    time.sleep(seconds)
    # A listener that started late on a busy machine stays until it has had something on
    # the blocks, the Poincare points and a live stream (counts; the bound ends a hang).
    h.spin_until(lambda: all(h.received[k] for k in ('samples', 'poincare', 'mesh_state')),
                 HANG_TIMEOUT)
    counts = {k: len(v) for k, v in h.received.items()}
    h.destroy()
    rclpy.shutdown()
    return counts


def start_listener(seconds: float) -> subprocess.Popen:
    """subscribe_all in a separate process (prints the counts as JSON on stdout)."""
    import sys
    return subprocess.Popen([sys.executable, __file__, str(seconds)], stdout=subprocess.PIPE,
                            text=True)


if __name__ == '__main__':
    import json
    import sys
    print(json.dumps(subscribe_all(float(sys.argv[1]))))


__all__ = ['Harness', 'SimProcess', 'SIM_EXE', 'raw_param', 'run_sim', 'sim_command',
           'stamp_ns', 'wait_exit', 'signal']
