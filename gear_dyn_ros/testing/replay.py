"""The installed ``replay`` executable, replaying a recording into a test's domain.

Before the replay starts, this process subscribes to every topic it will replay, so that the
replay's ``--wait-subscribers`` finds a subscriber on each; afterwards each collected stream
must hold exactly the recording's messages from the start offset on, numbered 1..N by DDS.
The file itself says how many that is, so "done" needs no wall-clock guess.
"""

from __future__ import annotations

from pathlib import Path
import signal
import time
from typing import Dict, List, Optional, Sequence

from ..recording import schemas
from ..recording.reader import RunReader
from ..ros.typed_reading import message_class
from .columns import check_spacing, Columns, decode, median_period, SUPPORTED
from .domain import DomainClaim
from .processes import Child, find_executable
from .session import RosSession, Stream

CLOCK = '/clock'
SUBSCRIBER_WAIT_S = 60.0        # the replay's own --wait-subscribers limit
DELIVERY_TIMEOUT = 120.0
# Clouds with a regular per-sample time (the others, events and section points, are sparse).
REGULAR_CLOUDS = ('/samples', '/daq')


class ReplayError(RuntimeError):
    """The replay failed or did not deliver the recording."""


def _importable(type_name: str) -> bool:
    try:
        message_class(type_name)
    except schemas.SchemaError:
        return False
    return True


def plan(path: str, topics: Optional[Sequence[str]], start: float,
         clock: bool) -> Dict[str, tuple]:
    """{topic: (type, messages the replay will send)} as ``replay`` selects and skips them
    (its first message is the first of the replayed topics; ``start`` s after it the replay
    begins)."""
    with RunReader(path) as run:
        recorded = run.topics
        missing = sorted(set(topics or ()) - set(recorded))
        if missing:
            raise ReplayError(f'{path} has no topic {", ".join(missing)} (it has '
                              f'{", ".join(sorted(recorded))})')
        wanted = set(recorded) if topics is None else set(topics) & set(recorded)
        if not clock:
            wanted.discard(CLOCK)
        wanted = {t for t in wanted if recorded[t] and _importable(recorded[t])}
        counts = {t: 0 for t in wanted}
        begin = None
        for _, channel, msg in run.raw_messages(sorted(wanted)):
            if begin is None:
                begin = msg.log_time + int(start * 1e9)
            if msg.log_time >= begin:
                counts[channel.topic] += 1
        return {t: (recorded[t], counts[t]) for t in sorted(wanted)}


class Replayed:
    """One finished replay: exit status, log and the collected streams."""

    def __init__(self, session: RosSession, domain: DomainClaim, workdir: Path, path: str, *,
                 rate: float = 1.0, topics: Optional[Sequence[str]] = None, start: float = 0.0,
                 clock: bool = True, clock_rate: Optional[float] = None,
                 extra_args: Sequence[str] = (), timeout: Optional[float] = None) -> None:
        self.path = path
        self.expected = plan(path, topics, start, clock)
        if not self.expected:
            raise ReplayError(f'{path}: nothing to replay (topics {topics})')
        self.streams: Dict[str, Stream] = {
            topic: session.stream(topic, type_name) for topic, (type_name, _) in
            self.expected.items()}
        cmd = find_executable('replay') + [str(path), '--rate', repr(float(rate)),
                                           '--start', repr(float(start)),
                                           '--topics', *self.expected,
                                           '--wait-subscribers', repr(SUBSCRIBER_WAIT_S)]
        if not clock:
            cmd.append('--no-clock')
        elif clock_rate is not None:
            cmd += ['--clock-rate', repr(float(clock_rate))]
        cmd += list(extra_args)
        workdir.mkdir(parents=True, exist_ok=True)
        self.command = cmd
        self.child = Child(cmd, domain.env(), workdir / 'replay.log')
        self.exit_code = self._wait(session, timeout)

    def _wait(self, session: RosSession, timeout: Optional[float]) -> int:
        limit = time.monotonic() + (timeout if timeout is not None else 1e9)
        while self.child.poll() is None:
            if time.monotonic() > limit:
                self.child.stop(signal.SIGINT)
                raise ReplayError(f'replay of {self.path} still running after {timeout:g} s; '
                                  f'its log ends:\n{self.child.log_tail()}')
            time.sleep(0.05)
        code = self.child.stop()
        if code != 0:
            raise ReplayError(f'replay of {self.path} exited with status {code}; its log ends:'
                              f'\n{self.child.log_tail()}')
        for topic, (_, n) in self.expected.items():
            stream = self.streams[topic]
            session.wait(lambda st=stream, n=n: len(st) >= n, DELIVERY_TIMEOUT,
                         f'{n} replayed messages on {topic} (have {len(stream)})')
            stream.check_complete(n)
        return code

    def log(self) -> str:
        return self.child.log()

    @property
    def topics(self) -> List[str]:
        return sorted(self.expected)

    def collect(self, topic: str, until: Optional[float] = None, since: float = 0.0,
                check: bool = True) -> Columns:
        """The replayed samples of ``topic`` with ``since <= t < until`` as columns (the
        recorded per-sample times); ``check``: SampleGap on a jump of the spacing (sampled
        streams: JointState, Imu, Wrench, Clock and the ``~/samples``, ``~/daq`` clouds)."""
        if topic not in self.streams:
            raise KeyError(f'{topic} was not replayed (replayed: {self.topics})')
        stream = self.streams[topic]
        if stream.type_name not in SUPPORTED:
            raise ValueError(f'{topic}: collect() makes columns of {", ".join(SUPPORTED)}, '
                             f'not {stream.type_name}')
        data = decode(topic, stream.type_name, stream.raw(), stream.messages)
        regular = (stream.type_name != 'sensor_msgs/msg/PointCloud2'
                   or topic.endswith(REGULAR_CLOUDS))
        period = median_period(data['t']) if regular and 't' in data else None
        cols = Columns(topic, data, period).between(since, until)
        if check and period:
            first = float(data['t'][0]) if len(data['t']) else since
            check_spacing(cols, period, since=since if since > first else None,
                          until=until if until is not None and until <= data['t'][-1] + period
                          else None)
        return cols
