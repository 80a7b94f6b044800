"""Replay an MCAP recording: republish the recorded CDR bytes with their QoS and timing.

    ros2 run gear_dyn_ros replay FILE.mcap [--rate R] [--start S] [--loop] [--topics T ...]
        [--exclude T ...] [--delay S] [--wait-subscribers S] [--clock-rate HZ | --no-clock]
        [--ros-args ...]

Why raw bytes: no decode/encode round trip, so subscribers receive bit-identical messages and
files of any ros2-profile writer replay as long as their types are installed (the class is
imported from the schema name).  Only ``cdr`` channels with ``ros2msg`` schemas are replayed;
a file with any other channel among the replayed topics is refused (exclude it with ``-x``).
``/clock`` comes from the recording: its own /clock channel when it has one, otherwise
synthesised from the log times at ``--clock-rate`` Hz.

Why our own SIGINT/SIGTERM handlers: rclpy's default handler shuts the context down under a
publishing loop, whose next ``publish`` then raises.  Here a signal only sets a flag (no lock:
a handler that takes a lock the interrupted code holds deadlocks); the loop sees it, stops,
destroys the node and shuts rclpy down itself, and the exit code is 0.
"""

from __future__ import annotations

import argparse
import signal
import sys
import time
from typing import Any, Dict, List, Optional, Sequence

import rclpy
from rclpy.node import Node
from rclpy.qos import QoSProfile
from rclpy.impl.implementation_singleton import rclpy_implementation as _rclpy
from rclpy.signals import SignalHandlerOptions
from rclpy.utilities import remove_ros_args
from rosgraph_msgs.msg import Clock

from .typed_reading import message_class, qos_profile, recorded_qos
from .. import contract
from ..recording import schemas
from ..recording.reader import McapReadError, RunReader

CLOCK_TOPIC = contract.resolve(contract.TOPICS['clock'][0])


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


def build_parser() -> argparse.ArgumentParser:
    p = argparse.ArgumentParser(prog='replay', description=__doc__.split('\n\n')[0])
    p.add_argument('file', help='the .mcap recording')
    p.add_argument('-r', '--rate', type=float, default=1.0,
                   help='time scale: 2 = twice as fast; 0 = as fast as possible (default 1)')
    p.add_argument('-s', '--start', type=float, default=0.0,
                   help='skip this many seconds (recording time) from the first message')
    p.add_argument('-l', '--loop', action='store_true', help='replay again and again')
    p.add_argument('-t', '--topics', nargs='+', default=None,
                   help='replay only these topics (default: all)')
    p.add_argument('-x', '--exclude', nargs='+', default=(), help='topics not to replay')
    p.add_argument('--delay', type=float, default=0.0,
                   help='wall seconds to wait after creating the publishers')
    p.add_argument('--wait-subscribers', type=float, default=0.0, metavar='TIMEOUT',
                   help='wait up to TIMEOUT s until every publisher has a subscriber')
    p.add_argument('--clock-rate', type=float, default=100.0,
                   help='Hz of the synthesised /clock when the file has none (default 100)')
    p.add_argument('--no-clock', action='store_true', help='never publish /clock')
    p.add_argument('--allow-truncated', action='store_true',
                   help='replay what is readable of a file without summary (default: refuse '
                   'and advise `recover`)')
    return p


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
        wanted.discard(CLOCK_TOPIC)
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
                 stop: Optional[StopFlag] = None, allow_truncated: bool = False) -> None:
        self.run_reader = open_recording(path, allow_truncated)
        try:
            self.topics = replayable_topics(self.run_reader, topics, exclude, no_clock)
        except ReplayError:
            self.run_reader.close()
            raise
        self.rate = float(rate)
        self.start = float(start)
        self.loop = bool(loop)
        self.stop = stop if stop is not None else StopFlag()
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
        if (not no_clock and CLOCK_TOPIC not in self.run_reader.topics and clock_rate > 0
                and self.topics):
            clock_qos = qos_profile(contract.TOPICS['clock'][2])
            self._clock_pub = self.node.create_publisher(Clock, CLOCK_TOPIC, clock_qos)
            self._clock_period_ns = int(1e9 / clock_rate)
        self.published = 0

    def _running(self) -> bool:
        return not self.stop.is_set() and self.node.context.ok()

    def wait_for_subscribers(self, timeout: float) -> bool:
        """True when every publisher has at least one matched subscription."""
        deadline = time.monotonic() + timeout
        pubs = list(self.publishers.values())
        while time.monotonic() < deadline and self._running():
            if all(p.get_subscription_count() > 0 for p in pubs):
                return True
            self.stop.wait(0.02)
        return False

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


def _stop_on_signals(stop: StopFlag) -> None:
    """SIGINT and SIGTERM only ask the replay loop to stop (see the module docstring)."""
    def handler(signum: int, frame: Any) -> None:
        stop.set()
    signal.signal(signal.SIGINT, handler)
    signal.signal(signal.SIGTERM, handler)


RCLError = _rclpy.RCLError


def main(argv: Optional[List[str]] = None) -> int:
    stop = StopFlag()
    _stop_on_signals(stop)
    argv = sys.argv if argv is None else argv
    args = build_parser().parse_args(remove_ros_args(args=argv)[1:])
    try:
        rclpy.init(args=argv, signal_handler_options=SignalHandlerOptions.NO)
    except Exception as exc:  # noqa: B902 - bad --ros-args, rcl errors: one line, no trace
        print(f'replay: cannot start ROS 2: {exc}', file=sys.stderr)
        return 1
    replay = None
    code = 0
    try:
        replay = ReplayNode(args.file, rate=args.rate, start=args.start, loop=args.loop,
                            topics=args.topics, exclude=list(args.exclude),
                            clock_rate=args.clock_rate, no_clock=args.no_clock, stop=stop,
                            allow_truncated=args.allow_truncated)
        log = replay.node.get_logger()
        if args.wait_subscribers > 0 and not replay.wait_for_subscribers(args.wait_subscribers):
            if not stop.is_set():
                log.warning('not every topic has a subscriber; replaying anyway')
        if args.delay > 0:
            stop.wait(args.delay)
        t0 = time.monotonic()
        n = replay.run()
        log.info(f'replayed {n} messages on {len(replay.topics)} topics '
                 f'in {time.monotonic() - t0:.3f} s' + (' (stopped)' if stop.is_set() else ''))
        # Give reliable subscribers a moment to fetch the last samples before we vanish.
        stop.wait(0.3)
    except (ReplayError, McapReadError) as exc:
        print(f'replay: {exc}', file=sys.stderr)
        code = 1
    except RCLError:
        # A publish racing the end of the context after a stop request is the stop, not an
        # error (seen once in a test under load); anything else is.
        if not stop.is_set() and rclpy.ok():
            raise
    finally:
        if replay is not None:
            replay.destroy()
        rclpy.try_shutdown()
    return code


if __name__ == '__main__':
    sys.exit(main())
