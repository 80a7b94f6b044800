"""A handle on the installed ``sim`` node started for one test: parameters, stepping in
simulation time, ground truth, collected streams, exit status.

Stepping (:meth:`Sim.advance_to`) rides on the node's own ``stop_time`` parameter: the handle
sets ``stop_time = t`` and ``paused = false`` through the node's SetParameters service and
waits for the node's ``/diagnostics`` to say ``holding at stop_time`` with a header stamp (the
simulation time) at or past ``t``.  The same message carries ``messages_<key>``, the number of
messages the node has sent per topic; the handle then waits until each subscribed stream holds
exactly that many, numbered 1..N by DDS (:meth:`~.session.Stream.check_complete`).  Nothing
here waits on a wall-clock duration: the wall-time limits only turn a hang into a failure.
"""

from __future__ import annotations

import math
from pathlib import Path
import signal
import time
from typing import Any, Dict, List, Mapping, Optional, Sequence, Tuple

from rcl_interfaces.srv import SetParameters
import rclpy.parameter
from rclpy.parameter import Parameter
from rclpy.parameter_client import AsyncParameterClient
import yaml

from .. import contract
from ..model import GearParams
from ..model import spec as model_spec
from ..ros.settings import FoxgloveParameters, NodeSettings, RecordingSettings
from .columns import check_spacing, Columns, decode, median_period
from .domain import DomainClaim
from .processes import Child, find_executable
from .reports import GroundTruth, level_of, Report, report  # noqa: F401 (re-exported)
from .session import RosSession, Stream

SETTINGS = (GearParams, NodeSettings, RecordingSettings, FoxgloveParameters)
DEFAULTS = {name: default for cls in SETTINGS
            for name, default in model_spec.defaults(cls).items()}
# Where the handle's start differs from the node's own defaults (the user's values win).
START_DEFAULTS = {'real_time_factor': 0.0, 'status_period': 0.0}
HOLDING = 'holding at stop_time'
# Which rate parameter spaces the samples of a stream (None: irregular, no spacing check).
PERIOD_PARAMETER = {'samples': 'sample_rate', 'daq': 'daq_rate', 'mesh_state': 'live_rate',
                    'mesh_force': 'live_rate', 'pinion_accel': 'live_rate',
                    'gear_accel': 'live_rate', 'joint_states': 'live_rate',
                    'clock': 'clock_rate', 'events': None, 'poincare': None}
START_TIMEOUT = 300.0       # first start after a build compiles the numba kernels
STALL_TIMEOUT = 120.0       # wall s without any progress of the simulation time
DELIVERY_TIMEOUT = 120.0    # wall s for the last messages to arrive after a hold
SERVICE_TIMEOUT = 60.0


class SimError(RuntimeError):
    """The node exited, stalled or refused what the test asked."""


class ParameterRefused(SimError):
    """The node refused a parameter change (the node's reason is the message)."""


def normalise_namespace(namespace: str) -> str:
    ns = '/' + namespace.strip('/') if namespace.strip('/') else '/'
    return ns


def plain_value(name: str, value: Any) -> Any:
    """``value`` in the type the node declares ``name`` with (an int for a double, a tuple
    for an array), so that a test may write ``omega_h=1``."""
    default = DEFAULTS.get(name)
    if isinstance(default, float) and isinstance(value, int) and not isinstance(value, bool):
        return float(value)
    if isinstance(default, list):
        return [float(v) for v in value]
    return value


def write_params_file(path: Path, values: Mapping[str, Any]) -> Path:
    """A ROS parameter file for any node name (``/**``)."""
    data = {'/**': {'ros__parameters': {k: plain_value(k, v) for k, v in values.items()}}}
    path.write_text(yaml.safe_dump(data, default_flow_style=False, sort_keys=False))
    return path


class Sim:
    """The node process, its parameter client and the streams subscribed for it."""

    def __init__(self, session: RosSession, domain: DomainClaim, workdir: Path, *,
                 parameters: Optional[Mapping[str, Any]] = None,
                 params_file: Optional[str] = None, scenario: Optional[str] = None,
                 namespace: str = '', name: Optional[str] = None,
                 topics: Sequence[str] = (), ros_args: Sequence[str] = (),
                 start_timeout: float = START_TIMEOUT, sole: bool = True) -> None:
        unknown = [k for k in topics if k not in contract.TOPICS]
        if unknown:
            raise ValueError(f'topics: unknown {unknown}; the keys are {sorted(contract.TOPICS)}')
        self.session = session
        self.domain = domain
        self.name = name or contract.NODE_NAME
        self.namespace = normalise_namespace(namespace)
        self.fqn = self.namespace.rstrip('/') + '/' + self.name
        self._sole = sole
        self._ambiguous = False
        # Status names 'NAME: timing' (and hardware_id) that are this node's.
        self._prefixes = {self.fqn, self.fqn.lstrip('/')}
        self.streams: Dict[str, Stream] = {}
        for key in dict.fromkeys(tuple(topics) + ('diagnostics',)):
            topic, type_name, _ = contract.TOPICS[key]
            self.streams[key] = session.stream(self.topic(key), type_name)
        self._diagnostics = self.streams['diagnostics']
        self._seen = 0                  # /diagnostics messages looked at
        self.reports: List[Report] = []
        self._held_ns: Optional[int] = None
        self._rates: Dict[str, float] = {}
        self.params = AsyncParameterClient(session.node, self.fqn)
        self._set_client = session.node.create_client(SetParameters,
                                                      self.fqn + '/set_parameters')
        workdir.mkdir(parents=True, exist_ok=True)
        self.workdir = workdir
        over = dict(parameters or {})
        if scenario is not None:
            over['scenario'] = scenario
        over.setdefault('paused', True)
        # Order: the handle's defaults, the user's file, the user's values (later files win;
        # the node puts its installed config/gear_params.yaml before all of them).
        files = [str(write_params_file(workdir / 'start_defaults.yaml', START_DEFAULTS))]
        if params_file is not None:
            files.append(str(params_file))
        files.append(str(write_params_file(workdir / 'start_parameters.yaml', over)))
        args = ['--ros-args', '-r', f'__node:={self.name}']
        if self.namespace != '/':
            args += ['-r', f'__ns:={self.namespace}']
        for path in files:
            args += ['--params-file', path]
        self.command = find_executable('sim') + args + list(ros_args)
        self.child = Child(self.command, domain.env(), workdir / 'sim.log')
        try:
            self._wait_ready(start_timeout)
        except BaseException:
            self.child.stop()
            raise

    # -- names ----------------------------------------------------------------------------
    def topic(self, key: str) -> str:
        """The absolute name of a contract.TOPICS key for this node ('daq' -> '/ns/name/daq')."""
        return contract.resolve(contract.TOPICS[key][0], self.name, self.namespace)

    @property
    def env(self) -> Dict[str, str]:
        """An environment for another process in this test's domain (your stack)."""
        return self.domain.env()

    @property
    def time(self) -> float:
        """The simulation time [s] the node last held at (0 before the first step)."""
        return (self._held_ns or 0) * 1e-9

    # -- process --------------------------------------------------------------------------
    def log(self) -> str:
        return self.child.log()

    def _check_alive(self) -> None:
        if self._ambiguous:
            raise SimError(f'{self.fqn}: the nodes of this test all report /diagnostics as '
                           f"'{contract.NODE_NAME}: ...', so their reports cannot be told "
                           'apart: start one node per test with this version of the node')
        code = self.child.poll()
        if code is not None:
            raise SimError(f'the node {self.fqn} exited with status {code}; its log ends:\n'
                           f'{self.child.log_tail()}')

    def stop(self, sig: int = signal.SIGINT, timeout: float = 60.0) -> int:
        """Stop the node (``sig``, then SIGTERM, then SIGKILL); its exit status."""
        return self.child.stop(sig, timeout)

    # -- start-up -------------------------------------------------------------------------
    def _wait_ready(self, timeout: float) -> None:
        s = self.session
        s.wait(self.params.services_are_ready, timeout,
               f'the parameter services of {self.fqn}', self._check_alive)
        for key, stream in self.streams.items():
            s.wait(lambda st=stream: st.matched >= 1, timeout,
                   f'a publisher on {stream.topic}', self._check_alive)
        # The first report proves the node's writers matched this session's readers (they
        # were all created before the node started): from here on nothing is missed.
        s.wait(lambda: self._latest() is not None, timeout,
               f'the first /diagnostics of {self.fqn}', self._check_alive)

    # -- parameters -----------------------------------------------------------------------
    def get(self, *names: str) -> Dict[str, Any]:
        """Parameter values by name, through the node's GetParameters service."""
        res = self.session.call(self.params.get_parameters(list(names)), SERVICE_TIMEOUT,
                                f'GetParameters of {self.fqn}', self._check_alive)
        return {n: rclpy.parameter.parameter_value_to_python(v)
                for n, v in zip(names, res.values)}

    def set(self, **values: Any) -> None:
        """Set parameters in one atomic request (SetParametersAtomically); raise
        :class:`ParameterRefused` with the node's reason if it refuses."""
        params = [Parameter(k, value=plain_value(k, v)) for k, v in values.items()]
        res = self.session.call(self.params.set_parameters_atomically(params), SERVICE_TIMEOUT,
                                f'SetParametersAtomically of {self.fqn}', self._check_alive)
        if not res.result.successful:
            raise ParameterRefused(f'{self.fqn} refused {values}: {res.result.reason}')

    def _set_in_order(self, values: Sequence[Tuple[str, Any]]) -> None:
        """One SetParameters request; the node applies the entries one after the other."""
        req = SetParameters.Request(parameters=[
            Parameter(k, value=plain_value(k, v)).to_parameter_msg() for k, v in values])
        self.session.wait(self._set_client.service_is_ready, SERVICE_TIMEOUT,
                          f'{self.fqn}/set_parameters', self._check_alive)
        res = self.session.call(self._set_client.call_async(req), SERVICE_TIMEOUT,
                                f'SetParameters of {self.fqn}', self._check_alive)
        for (name, value), result in zip(values, res.results):
            if not result.successful:
                raise ParameterRefused(f'{self.fqn} refused {name}={value!r}: {result.reason}')

    # -- /diagnostics -------------------------------------------------------------------------
    def _mine(self, statuses: List[Any], suffix: str) -> Optional[Any]:
        """This node's status ``'<name>: <suffix>'``.  A node that names its statuses
        'gear_dyn: ...' whatever its own name is recognised only while it is the one node of
        the test; beside others that is refused (:meth:`_check_alive`)."""
        fallback = None
        for status in statuses:
            prefix, sep, what = status.name.rpartition(': ')
            if not sep or what != suffix:
                continue
            if prefix in self._prefixes or status.hardware_id in self._prefixes:
                return status
            if prefix == contract.NODE_NAME:
                if self._sole:
                    fallback = status
                else:
                    self._ambiguous = True
        return fallback

    def _latest(self) -> Optional[Report]:
        """Read the /diagnostics messages that arrived; the newest report of this node."""
        for msg in self._diagnostics.messages(self._seen):
            self._seen += 1
            timing = self._mine(msg.status, 'timing')
            if timing is None:
                continue
            self.reports.append(report(msg, timing, self._mine(msg.status, 'ground truth')))
        return self.reports[-1] if self.reports else None

    def ground_truth(self, fresh: bool = False) -> GroundTruth:
        """The faults in force and the scenario step, as of the node's newest /diagnostics
        (after :meth:`advance_to` that is the held time itself); ``fresh`` waits for the
        next report."""
        n = len(self.reports)
        self.session.wait(lambda: self._latest() is not None and len(self.reports) > (
            n if fresh else 0), SERVICE_TIMEOUT, f'a /diagnostics report of {self.fqn}',
            self._check_alive)
        truth = self.reports[-1].truth
        if truth is None:
            raise SimError(f'{self.fqn} reports no ground truth status on /diagnostics')
        return truth

    # -- stepping -------------------------------------------------------------------------
    def advance_to(self, t: float, stall_timeout: float = STALL_TIMEOUT) -> float:
        """Run the simulation to time ``t`` [s] and return once the node holds there and every
        message it sent until then is in this handle's streams; the held time (the first RK4
        step boundary at or after ``t``)."""
        if not (t > 0.0 and math.isfinite(t)):
            raise ValueError(f'advance_to: a time > 0 [s], got {t!r}')
        t_ns = int(round(t * 1e9))
        if self._held_ns is not None and self._held_ns >= t_ns - 2:
            return self.time
        self._latest()
        start = len(self.reports)
        self._set_in_order([('stop_time', float(t)), ('paused', False)])
        report = self._wait_hold(t_ns, start, stall_timeout)
        self._wait_delivery(report)
        self._held_ns = report.stamp_ns
        return self.time

    def _wait_hold(self, t_ns: int, start: int, stall_timeout: float) -> Report:
        progress = [None, None]         # (newest stamp, wall time it was first seen)

        def held() -> bool:
            self._latest()
            for r in self.reports[start:]:
                if r.timing.startswith('stalled'):
                    raise SimError(f'{self.fqn} stalled at {r.stamp_ns * 1e-9:.6f} s: '
                                   f'{r.timing}')
                if r.timing == HOLDING and r.stamp_ns >= t_ns - 2:
                    return True
            return False

        def check() -> None:
            self._check_alive()
            newest = self.reports[-1].stamp_ns if self.reports else None
            now = time.monotonic()
            if newest != progress[0]:
                progress[0], progress[1] = newest, now
            elif now - progress[1] > stall_timeout:
                raise TimeoutError(f'{self.fqn}: simulation time stuck at '
                                   f'{(newest or 0) * 1e-9:.6f} s for {stall_timeout:g} wall s '
                                   f'on the way to {t_ns * 1e-9:.6f} s')

        self.session.wait(held, math.inf, f'{self.fqn} to hold at {t_ns * 1e-9:.6f} s', check)
        return next(r for r in self.reports[start:]
                    if r.timing == HOLDING and r.stamp_ns >= t_ns - 2)

    def _wait_delivery(self, report: Report) -> None:
        for key, stream in self.streams.items():
            if key == 'diagnostics':
                continue
            sent = int(report.totals.get(f'messages_{key}', '-1'))
            if sent < 0:
                raise SimError(f'{self.fqn} does not report messages_{key} on /diagnostics')
            self.session.wait(lambda st=stream: len(st) >= sent, DELIVERY_TIMEOUT,
                              f'{sent} messages on {stream.topic} (have {len(stream)})',
                              self._check_alive)
            stream.check_complete(sent)

    # -- collected streams ----------------------------------------------------------------
    def period(self, key: str) -> Optional[float]:
        """Seconds between two samples of a stream (from the node's rate parameter)."""
        rate_name = PERIOD_PARAMETER.get(key)
        if rate_name is None:
            return None
        rate = self.get(rate_name)[rate_name]
        return 1.0 / float(rate) if rate else None

    def collect(self, key: str, until: Optional[float] = None, since: float = 0.0,
                check: bool = True) -> Columns:
        """The samples of stream ``key`` with ``since <= t < until`` as named columns.

        With ``until`` the node is first stepped there, and on as far as a filtered stream
        lags (the DAQ and live streams' anti-alias delay), so that every sample before
        ``until`` is in.  ``check``: :class:`~.columns.SampleGap` if two samples are more than
        one period apart, or an end is missing (sampled streams only)."""
        if key not in self.streams:
            raise KeyError(f'{key!r} was not subscribed: start the node with '
                           f'topics=[..., {key!r}] (subscribed: {sorted(self.streams)})')
        stream = self.streams[key]
        period = self.period(key)
        if until is not None:
            self.advance_to(until)
            step = period or 0.0
            for _ in range(20):
                t = self._columns(key, stream, period)['t']
                if len(t) and t[-1] >= until - 1.5 * step:
                    break
                lag = until - (t[-1] if len(t) else 0.0)
                self.advance_to(self.time + max(lag, 4 * step, 1e-3))
        cols = self._columns(key, stream, period)
        first = float(cols['t'][0]) if len(cols) else since
        part = cols.between(since, until)
        if check and period is not None:
            check_spacing(part, period, since=since if since > first else None, until=until)
        return part

    def _columns(self, key: str, stream: Stream, period: Optional[float]) -> Columns:
        data = decode(stream.topic, stream.type_name, stream.raw(), stream.messages)
        if period is None and 't' in data:
            period = median_period(data['t']) if key not in PERIOD_PARAMETER else None
        return Columns(stream.topic, data, period)

    def close(self) -> None:
        """Stop the node if it still runs (the fixture's teardown)."""
        if self.child.running:
            self.stop()
