"""The pytest fixtures: ``gear_dyn_domain``, ``gear_dyn_sim``, ``gear_dyn_replay``.

Each test that uses one of them gets a ROS domain of its own (:mod:`.domain`), one rclpy
session in it (:mod:`.session`) and a folder for the logs and parameter files under the test's
``tmp_path``.  Teardown (a finalizer, so it runs when the test fails too) stops every node and
replay the test started, closes the session and releases the domain.
"""

from __future__ import annotations

from pathlib import Path
from typing import Any, Dict, List, Mapping, Optional, Sequence

import pytest


DIAGNOSTICS = '/diagnostics'
DIAGNOSTIC_ARRAY = 'diagnostic_msgs/msg/DiagnosticArray'


class _Stopper:
    def __init__(self, child: Any) -> None:
        self.child = child

    def close(self) -> None:
        self.child.stop()


class TestDomain:
    """A claimed ROS domain for one test, and the test process's session in it.

    The fixtures make one per test.  For a node shared by a module's tests, use it as a
    context manager in a fixture of that scope::

        @pytest.fixture(scope='module')
        def sim(tmp_path_factory):
            with TestDomain(tmp_path_factory.mktemp('gear_dyn')) as domain:
                yield domain.sim(topics=['daq'])

    ``domain``: an id the caller already holds (nothing is claimed or released).
    """

    __test__ = False            # not a test class, whatever pytest's name rules say

    def __init__(self, workdir: Path, domain: Optional[int] = None) -> None:
        from .domain import DomainClaim
        self.claim = DomainClaim.claim() if domain is None else DomainClaim.given(domain)
        self.id = self.claim.id
        self.workdir = Path(workdir)
        self._session = None
        self._closers: List[Any] = []
        self.sim = SimFactory(self)
        self.replay = ReplayFactory(self)

    def __enter__(self) -> 'TestDomain':
        return self

    def __exit__(self, *exc: Any) -> None:
        self.close()

    @property
    def session(self):
        """The rclpy session of this process in the domain (created on first use, with
        /diagnostics subscribed from its first moment)."""
        if self._session is None:
            from .session import RosSession
            self._session = RosSession(self.id)
            self._session.stream(DIAGNOSTICS, DIAGNOSTIC_ARRAY)
        return self._session

    def spawn(self, cmd: Sequence[str], name: str = 'process',
              env: Optional[Mapping[str, str]] = None, cwd: Optional[str] = None):
        """Start your own process in this domain (a :class:`~.processes.Child`, output in
        ``<name>.log``); stopped with the test like the node."""
        from .processes import Child
        child = Child(cmd, self.env(extra=env), self.folder(name) / f'{name}.log', cwd=cwd)
        self.add_closer(_Stopper(child))
        return child

    def wait_subscribed(self, topic: str, node: str, timeout: float = 300.0) -> None:
        """Return once the ROS graph shows a subscription of node ``node`` (its name, without
        the namespace) to ``topic``."""
        s = self.session
        s.wait(lambda: any(i.node_name == node
                           for i in s.node.get_subscriptions_info_by_topic(topic)),
               timeout, f'node {node} to subscribe to {topic}')

    def statuses(self, name: str) -> List[Any]:
        """(stamp [s], DiagnosticStatus) of every status called ``name`` on /diagnostics so
        far, from any node in the domain, in arrival order."""
        out = []
        for msg in self.session.stream(DIAGNOSTICS, DIAGNOSTIC_ARRAY).messages():
            stamp = msg.header.stamp.sec + msg.header.stamp.nanosec * 1e-9
            out.extend((stamp, st) for st in msg.status if st.name == name)
        return out

    @property
    def context(self):
        """An rclpy Context in this domain, for your own in-process nodes
        (``rclpy.create_node('mine', context=gear_dyn_domain.context)``)."""
        return self.session.context

    def env(self, extra: Optional[Mapping[str, str]] = None) -> Dict[str, str]:
        """The environment for your own processes in this domain (DDS on loopback)."""
        return self.claim.env(extra=extra)

    def folder(self, stem: str) -> Path:
        """A fresh sub-folder of the test's folder (sim-1, sim-2, ...)."""
        n = 1
        while (self.workdir / f'{stem}-{n}').exists():
            n += 1
        path = self.workdir / f'{stem}-{n}'
        path.mkdir(parents=True)
        return path

    def add_closer(self, obj: Any) -> None:
        self._closers.append(obj)

    def close(self) -> None:
        errors = []
        for obj in reversed(self._closers):
            try:
                obj.close()
            except Exception as exc:  # noqa: BLE001 - close the others, then report
                errors.append(exc)
        self._closers.clear()
        if self._session is not None:
            self._session.close()
            self._session = None
        self.claim.release()
        if errors:
            raise errors[0]


class SimFactory:
    """``gear_dyn_sim(...)``: start the installed node in the test's domain."""

    def __init__(self, domain: TestDomain) -> None:
        self.domain = domain
        self.started: List[Any] = []

    def __call__(self, parameters: Optional[Mapping[str, Any]] = None, *,
                 params_file: Optional[str] = None, scenario: Optional[str] = None,
                 namespace: str = '', name: Optional[str] = None,
                 topics: Sequence[str] = (), ros_args: Sequence[str] = (),
                 start_timeout: Optional[float] = None):
        """A :class:`~gear_dyn_ros.testing.sim.Sim` once the node is up, paused at t = 0
        (unless ``parameters`` say ``paused: False``), as fast as possible (unless they set
        ``real_time_factor``), with ``topics`` (contract.TOPICS keys) subscribed."""
        from .sim import Sim, START_TIMEOUT
        sim = Sim(self.domain.session, self.domain.claim, self.domain.folder('sim'),
                  parameters=parameters, params_file=params_file, scenario=scenario,
                  namespace=namespace, name=name, topics=topics, ros_args=ros_args,
                  start_timeout=START_TIMEOUT if start_timeout is None else start_timeout,
                  sole=not self.started)
        for other in self.started:
            other._sole = False
        self.started.append(sim)
        self.domain.add_closer(sim)
        return sim


class ReplayFactory:
    """``gear_dyn_replay(path, ...)``: replay a recording into the test's domain."""

    def __init__(self, domain: TestDomain) -> None:
        self.domain = domain

    def __call__(self, path, *, rate: float = 1.0, topics: Optional[Sequence[str]] = None,
                 start: float = 0.0, clock: bool = True, clock_rate: Optional[float] = None,
                 extra_args: Sequence[str] = (), timeout: Optional[float] = None):
        """Run ``replay`` to its end; a :class:`~gear_dyn_ros.testing.replay.Replayed` holding
        every replayed message (``topics`` default: all that are installed here)."""
        from .replay import Replayed
        return Replayed(self.domain.session, self.domain.claim, self.domain.folder('replay'),
                        str(path), rate=rate, topics=topics, start=start, clock=clock,
                        clock_rate=clock_rate, extra_args=extra_args, timeout=timeout)


@pytest.fixture
def gear_dyn_domain(tmp_path):
    """A ROS domain of this test's own (``.id``, ``.env()``, ``.context``)."""
    domain = TestDomain(tmp_path / 'gear_dyn')
    try:
        yield domain
    finally:
        domain.close()


@pytest.fixture
def gear_dyn_sim(gear_dyn_domain):
    """Factory: ``sim = gear_dyn_sim({'omega_h': 1.2}, scenario='crack_growth.yaml',
    topics=['daq'])``; every node it started is stopped after the test."""
    return gear_dyn_domain.sim


@pytest.fixture
def gear_dyn_replay(gear_dyn_domain):
    """Factory: ``run = gear_dyn_replay('run.mcap', rate=0, topics=['/gear_dyn/daq'])``."""
    return gear_dyn_domain.replay
