"""``replay``: republish an MCAP recording's CDR bytes with their QoS and timing.

The arguments are checked before ROS starts: numbers finite and in range (argparse), then,
against the opened recording, a ``--start`` inside it and ``--topics`` it holds; each refusal
is one line and exit 2.  A file that cannot be replayed at all (not MCAP, no summary, foreign
channels) is one line and exit 1, as it always was.  The node itself is
:class:`gear_dyn_ros.ros.replay.ReplayNode`.
"""

from __future__ import annotations

import argparse
import sys
import time
from typing import Any, List, Optional, Sequence

from .common import EXIT_BAD_INPUT, exits_2, fail, float_in, Parser

EXIT_UNREPLAYABLE = 1
# DDS discovery of a new participant's publishers takes a moment: without a wait, a listener
# that already runs misses the first messages of a fast replay.
DISCOVERY_WAIT_S = 5.0
# At the end, the wait for every reliable subscriber to acknowledge every message.
ACK_TIMEOUT_S = 30.0


def build_parser() -> argparse.ArgumentParser:
    p = Parser(prog='replay', description='Replay an MCAP recording: republish the recorded '
               'CDR bytes with their QoS and timing.')
    p.add_argument('file', help='the .mcap recording')
    p.add_argument('-r', '--rate', type=float_in(0.0), default=1.0,
                   help='time scale: 2 = twice as fast; 0 = as fast as possible (default 1)')
    p.add_argument('-s', '--start', type=float_in(0.0), default=0.0,
                   help='skip this many seconds (recording time) from the first message')
    p.add_argument('-l', '--loop', action='store_true', help='replay again and again')
    p.add_argument('-t', '--topics', nargs='+', default=None,
                   help='replay only these topics (default: all)')
    p.add_argument('-x', '--exclude', nargs='+', default=(), help='topics not to replay')
    p.add_argument('--delay', type=float_in(0.0), default=0.0,
                   help='wall seconds to wait after creating the publishers')
    p.add_argument('--wait-subscribers', type=float_in(0.0), default=0.0, metavar='TIMEOUT',
                   help='wait up to TIMEOUT s until every replayed topic has a subscriber '
                   '(/parameter_events only when --topics names it), naming the ones it '
                   'waits for')
    p.add_argument('--discovery-wait', type=float_in(0.0), default=DISCOVERY_WAIT_S,
                   metavar='S', help='without --wait-subscribers: wait up to S s for '
                   'listeners that already run to be matched, ending early once every '
                   f'replayed topic has one (default {DISCOVERY_WAIT_S:g}; 0: start at once)')
    p.add_argument('--clock-rate', type=float_in(0.0), default=100.0,
                   help='Hz of the synthesised /clock when the file has none (default 100; '
                   '0: none)')
    p.add_argument('--no-clock', action='store_true', help='never publish /clock')
    p.add_argument('--allow-truncated', action='store_true',
                   help='replay what is readable of a file without summary (default: refuse '
                   'and advise `recover`)')
    return p


def misfit(run: Any, args: argparse.Namespace) -> Optional[str]:
    """Why the arguments do not fit the recording ``run`` (one line), or None."""
    if args.topics is not None:
        missing = sorted(set(args.topics) - set(run.topics))
        if missing:
            return (f'{run.path}: no {", ".join(missing)} in the recording (it holds '
                    f'{", ".join(sorted(run.topics)) or "no topics"})')
    stats = run.statistics
    if stats is not None and stats.message_count:
        span = (stats.message_end_time - stats.message_start_time) * 1e-9
        if args.start > span:
            return (f'--start {args.start:g} s is past the end of {run.path} ({span:.6g} s '
                    f'from the first message to the last)')
    return None


@exits_2('replay')
def main(argv: Optional[Sequence[str]] = None) -> int:
    from ..ros.replay import open_recording, ReplayError, StopFlag, stop_on_signals
    stop = StopFlag()
    stop_on_signals(stop)               # first: from here on a signal only asks to stop
    from rclpy.utilities import remove_ros_args
    full: List[str] = ['replay', *(sys.argv[1:] if argv is None else argv)]
    args = build_parser().parse_args(remove_ros_args(args=full)[1:])
    try:
        run = open_recording(args.file, args.allow_truncated)
    except ReplayError as exc:
        print(f'replay: {exc}', file=sys.stderr)
        return EXIT_UNREPLAYABLE
    why = misfit(run, args)
    if why is not None:
        run.close()
        fail('replay', why)
        return EXIT_BAD_INPUT
    return _play(full, args, run, stop)


def _play(full: List[str], args: argparse.Namespace, run: Any, stop: Any) -> int:
    """Start ROS, replay, shut down; the exit code."""
    import rclpy
    from rclpy.signals import SignalHandlerOptions
    from ..recording.reader import McapReadError
    from ..ros.replay import describe, RCLError, ReplayError, ReplayNode
    try:
        rclpy.init(args=full, signal_handler_options=SignalHandlerOptions.NO)
    except Exception as exc:  # noqa: B902 - bad --ros-args, rcl errors: one line, no trace
        run.close()
        print(f'replay: cannot start ROS 2: {exc}', file=sys.stderr)
        return 1
    replay = None
    code = 0
    try:
        replay = ReplayNode(args.file, rate=args.rate, start=args.start, loop=args.loop,
                            topics=args.topics, exclude=list(args.exclude),
                            clock_rate=args.clock_rate, no_clock=args.no_clock, stop=stop,
                            allow_truncated=args.allow_truncated, run_reader=run)
        log = replay.node.get_logger()
        if args.wait_subscribers > 0:
            missing = replay.wait_for_subscribers(args.wait_subscribers)
            if missing and not stop.is_set():
                log.warning(f'no subscriber on {describe(missing)} after '
                            f'{args.wait_subscribers:g} s; replaying anyway')
        elif args.discovery_wait > 0:
            replay.wait_for_subscribers(args.discovery_wait, report=False)
        if args.delay > 0:
            stop.wait(args.delay)
        t0 = time.monotonic()
        n = replay.run()
        log.info(f'replayed {n} messages on {len(replay.topics)} topics '
                 f'in {time.monotonic() - t0:.3f} s' + (' (stopped)' if stop.is_set() else ''))
        # Reliable subscribers get every message before the publishers vanish.
        if not replay.wait_acknowledged(ACK_TIMEOUT_S) and not stop.is_set():
            log.warning(f'not every subscriber acknowledged every message within '
                        f'{ACK_TIMEOUT_S:g} s')
    except (ReplayError, McapReadError) as exc:
        print(f'replay: {exc}', file=sys.stderr)
        code = EXIT_UNREPLAYABLE
    except RCLError:
        # A publish racing the end of the context after a stop request is the stop, not an
        # error (seen once in a test under load); anything else is.
        if not stop.is_set() and rclpy.ok():
            raise
    finally:
        if replay is not None:
            replay.destroy()
        elif run is not None:
            run.close()
        rclpy.try_shutdown()
    return code


if __name__ == '__main__':
    sys.exit(main())
