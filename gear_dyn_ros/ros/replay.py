"""Replay an MCAP recording: republish the recorded CDR bytes with their QoS and timing.

    ros2 run gear_dyn_ros replay FILE.mcap [--rate R] [--start S] [--loop] [--topics T ...]
        [--exclude T ...] [--delay S] [--wait-subscribers S] [--clock-rate HZ | --no-clock]
        [--ros-args ...]

(the executable's arguments and ``main()`` are in ``gear_dyn_ros/cli/replay.py``)

Why raw bytes: no decode/encode round trip, so subscribers receive bit-identical messages and
files of any ros2-profile writer replay as long as their types are installed (the class is
imported from the schema name).  Only ``cdr`` channels with ``ros2msg`` schemas are replayed;
a file with any other channel among the replayed topics is refused (exclude it with ``-x``).
``/clock`` comes from the recording: its own clock channel when it has one (any channel of
type rosgraph_msgs/msg/Clock, so a node's remapped ``-r /clock:=/rig1/clock`` replays as
recorded), otherwise synthesised on /clock from the log times at ``--clock-rate`` Hz.  Every
topic replays on the name it was recorded under: the node records the names its publishers
resolved, remaps and namespace included.

Waiting for subscribers (``--wait-subscribers``, and the short default discovery wait) counts
the replayed topics except ``/parameter_events`` unless ``--topics`` names it: every ROS node
publishes that topic and few listen, so a wait on it could never end.  At the end the replay
waits until every reliable subscriber acknowledged every message before its publishers go.

Why our own SIGINT/SIGTERM handlers: rclpy's default handler shuts the context down under a
publishing loop, whose next ``publish`` then raises.  Here a signal only sets a flag (no lock:
a handler that takes a lock the interrupted code holds deadlocks); the loop sees it, stops,
destroys the node and shuts rclpy down itself, and the exit code is 0.
"""

from __future__ import annotations

import signal
import time
from typing import Any, Dict, List, Optional, Sequence

from rclpy.node import Node
from rclpy.qos import QoSProfile
from rclpy.impl.implementation_singleton import rclpy_implementation as _rclpy
from rosgraph_msgs.msg import Clock

from .typed_reading import message_class, qos_profile, recorded_qos
from .. import contract
from ..recording import schemas
from ..recording.reader import McapReadError, RunReader

CLOCK_TOPIC = contract.resolve(contract.TOPICS['clock'][0])
CLOCK_TYPE = contract.TOPICS['clock'][1]
# Replayed, but not waited for (see the module docstring).
NOT_WAITED_FOR = frozenset({contract.PARAMETER_EVENTS})
WAIT_REPORT_S = 2.0         # how often a wait names the topics still without a subscriber
# After the last publisher matched: DDS matches the subscriber's side of each connection on
# its own, and a volatile subscriber drops what arrives before it did (the first message of a
# fast replay went missing).
MATCH_SETTLE_S = 1.0


def clock_topics(run: RunReader) -> List[str]:
    """The recording's clock channels (type rosgraph_msgs/msg/Clock), whatever their name."""
    return sorted(t for t, type_name in run.topics.items() if type_name == CLOCK_TYPE)


class ReplayError(Exception):
    """The recording cannot be replayed (one line for the user)."""


class StopFlag:
    """A stop request safe to set from a signal handler: a plain attribute, and waits that
    sleep in short slices (an ``Event`` would lock)."""

    SLICE = 0.02

    def __init__(self) -> None:
        self._set = False

    def set(self) -> None:
        self._set = True

    def is_set(self) -> bool:
        return self._set

    def wait(self, timeout: float) -> bool:
        """Sleep up to ``timeout`` s; True as soon as the flag is set."""
        deadline = time.monotonic() + timeout
        while not self._set:
            left = deadline - time.monotonic()
            if left <= 0.0:
                break
            time.sleep(min(left, self.SLICE))
        return self._set


def open_recording(path: str, allow_truncated: bool = False) -> RunReader:
    """The recording, or :class:`ReplayError` saying in one line why it cannot be read (a
    file without summary is refused, with the advice to run ``recover``, unless allowed)."""
    try:
        return RunReader(path, allow_truncated=allow_truncated)
    except McapReadError as exc:
        raise ReplayError(str(exc)) from exc


def replayable_topics(run: RunReader, topics: Optional[Sequence[str]],
                      exclude: Sequence[str], no_clock: bool) -> List[str]:
    """The topics to replay; :class:`ReplayError` when one of them is not ROS 2 CDR."""
    recorded = run.topics
    wanted = set(recorded) if topics is None else set(topics) & set(recorded)
    wanted -= set(exclude)
    if no_clock:
        wanted -= set(clock_topics(run)) | {CLOCK_TOPIC}
    foreign = run.foreign_channels(sorted(wanted))
    if foreign:
        raise ReplayError(f'{run.path}: refusing to replay channels that are not ROS 2 CDR '
                          f'with ros2msg schemas: {", ".join(foreign)} (exclude them with -x)')
    return sorted(wanted)


class ReplayNode:
    """Owns an rclpy node with one publisher per replayed topic; ``run()`` blocks until the
    file ends (or forever with ``loop``) or until ``stop`` is set."""

    def __init__(self, path: str, rate: float = 1.0, start: float = 0.0, loop: bool = False,
                 topics: Optional[List[str]] = None, exclude: Sequence[str] = (),
                 clock_rate: float = 100.0, no_clock: bool = False,
                 node_name: str = 'gear_dyn_replay', context: Any = None,
                 stop: Optional[StopFlag] = None, allow_truncated: bool = False,
                 run_reader: Optional[RunReader] = None) -> None:
        # ``run_reader``: the recording already opened (the CLI checks its arguments against
        # the file before starting ROS); the node owns it from here on and closes it.
        self.run_reader = run_reader or open_recording(path, allow_truncated)
        try:
            self.topics = replayable_topics(self.run_reader, topics, exclude, no_clock)
        except ReplayError:
            self.run_reader.close()
            raise
        self.rate = float(rate)
        self.start = float(start)
        self.loop = bool(loop)
        self.stop = stop if stop is not None else StopFlag()
        self.not_waited_for = NOT_WAITED_FOR - set(topics or ())
        self.node = Node(node_name, context=context)
        log = self.node.get_logger()
        if self.run_reader.truncated:
            log.warning(f'{path} has no summary (cut short?); replaying what is readable')
        missing = set(topics or ()) - set(self.run_reader.topics)
        if missing:
            log.warning(f'not in the recording: {sorted(missing)}')
        self.publishers: Dict[str, Any] = {}
        for topic in self.topics:
            try:
                cls = message_class(self.run_reader.topics[topic])
            except schemas.SchemaError as exc:
                log.warning(f'skipping {topic}: {exc}')
                continue
            qos = recorded_qos(self.run_reader, topic) or QoSProfile(depth=10)
            self.publishers[topic] = self.node.create_publisher(cls, topic, qos)
        self.topics = sorted(self.publishers)
        self._clock_pub = None
        self._clock_period_ns = 0
        if (not no_clock and not clock_topics(self.run_reader)
                and CLOCK_TOPIC not in self.run_reader.topics and clock_rate > 0
                and self.topics):
            clock_qos = qos_profile(contract.TOPICS['clock'][2])
            self._clock_pub = self.node.create_publisher(Clock, CLOCK_TOPIC, clock_qos)
            self._clock_period_ns = int(1e9 / clock_rate)
        self.published = 0

    def _running(self) -> bool:
        return not self.stop.is_set() and self.node.context.ok()

    def unmatched(self) -> List[str]:
        """The replayed topics (but an unnamed /parameter_events) that no subscription
        matched yet."""
        return [t for t, p in sorted(self.publishers.items())
                if t not in self.not_waited_for and p.get_subscription_count() == 0]

    def wait_for_subscribers(self, timeout: float, report: bool = True) -> List[str]:
        """Wait up to ``timeout`` s until every waited-for topic has a matched subscription;
        the topics still without one ([] on success).  ``report``: log every few seconds
        which topics it is still waiting for."""
        start = time.monotonic()
        deadline = start + timeout
        next_report = start + WAIT_REPORT_S
        missing = self.unmatched()
        while missing and time.monotonic() < deadline and self._running():
            self.stop.wait(0.02)
            missing = self.unmatched()
            if report and missing and time.monotonic() >= next_report:
                next_report += WAIT_REPORT_S
                self.node.get_logger().info(f'waiting for a subscriber on {describe(missing)}')
        if not missing:
            self.stop.wait(MATCH_SETTLE_S)
        return missing

    def wait_acknowledged(self, timeout: float) -> bool:
        """Wait up to ``timeout`` s until every reliable subscriber acknowledged every message
        (DDS), in short slices so that a stop request ends it; True when all are.

        Why: a publisher that goes away takes the messages its readers have not fetched yet
        with it; a fast replay ended, and the last messages never arrived on a busy host.
        """
        from rclpy.duration import Duration
        deadline = time.monotonic() + timeout
        pubs = list(self.publishers.values()) + (
            [self._clock_pub] if self._clock_pub is not None else [])
        slice_ = Duration(nanoseconds=int(StopFlag.SLICE * 1e9))
        while pubs and not self.stop.is_set():
            pubs = [p for p in pubs if not p.wait_for_all_acked(slice_)]
            if time.monotonic() >= deadline:
                break
        return not pubs

    def _publish_clock(self, t_ns: int) -> None:
        msg = Clock()
        msg.clock.sec, msg.clock.nanosec = divmod(int(t_ns), 1_000_000_000)
        self._clock_pub.publish(msg)

    def play_once(self) -> int:
        """One pass over the file; returns the number of messages published."""
        if not self.topics:
            return 0
        first = None
        wall0 = 0.0
        next_clock = None
        count = 0
        for _, channel, msg in self.run_reader.raw_messages(self.topics):
            if not self._running():
                break
            t = msg.log_time
            if first is None:
                first = t
                begin = first + int(self.start * 1e9)
                wall0 = time.monotonic()
            if t < begin:
                continue
            if self.rate > 0.0:
                delay = wall0 + (t - begin) * 1e-9 / self.rate - time.monotonic()
                if delay > 0.0 and self.stop.wait(delay):
                    break
            if self._clock_pub is not None and (next_clock is None or t >= next_clock):
                self._publish_clock(t)
                next_clock = t + self._clock_period_ns
            self.publishers[channel.topic].publish(msg.data)
            count += 1
            self.published += 1
        return count

    def run(self) -> int:
        total = 0
        while self._running():
            n = self.play_once()
            total += n
            if not self.loop or n == 0:
                break
        return total

    def destroy(self) -> None:
        self.run_reader.close()
        self.node.destroy_node()


def describe(topics: Sequence[str]) -> str:
    """'/a', '/a and /b', '/a, /b and 3 more'."""
    shown = list(topics[:2])
    rest = len(topics) - len(shown)
    if rest > 0:
        return f'{", ".join(shown)} and {rest} more'
    return ' and '.join(shown)


def stop_on_signals(stop: StopFlag) -> None:
    """SIGINT and SIGTERM only ask the replay loop to stop (see the module docstring)."""
    def handler(signum: int, frame: Any) -> None:
        stop.set()
    signal.signal(signal.SIGINT, handler)
    signal.signal(signal.SIGTERM, handler)


RCLError = _rclpy.RCLError
