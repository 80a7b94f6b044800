"""``sim``: run the ``gear_dyn`` node until a signal or the end of the ROS context.

The shipped config/gear_params.yaml goes in front of the command line, so later
``--params-file``s and ``-p`` override it.  Every override is checked against the parameter
specifications before rclpy starts (ros/node/startup.py): a bad one is one line and exit 2.

Signals (docs/reference/node.md): SIGINT, SIGTERM, SIGHUP, SIGUSR1, SIGUSR2 and SIGQUIT all end the
node in order, with one log line naming the signal, and a running recording is closed with its
summary and index.  SIGQUIT first writes every thread's Python stack to stderr (faulthandler,
at once, even while the main thread is stuck), so a hung node shows where it hangs.  A SIGHUP
that the parent ignores (``nohup``) stays ignored.
"""

from __future__ import annotations

import argparse
import faulthandler
import signal
import sys
from typing import Any, List, Optional, Sequence, Tuple

from .. import contract
from .common import Parser

# rclpy, the model and the node are imported by main() once its signal handler is in place
# (and never by build_parser(), which the CLI reference calls).
HELP_FLAGS = ('-h', '--help')

USAGE = 'sim [-h] [--ros-args [-p NAME:=VALUE] [--params-file FILE] [-r FROM:=TO] ...]'
EPILOG = """\
ROS arguments (after --ros-args; later ones win):
  -p NAME:=VALUE          set a parameter (SI units), e.g. -p omega_h:=1.6
  --params-file FILE      a ROS parameter file (the node's section or /**); the installed
                          config/gear_params.yaml is read before every other file
  -r __ns:=/rig1          put the node in a namespace (its topics move with it)
  -r __node:=gd2          rename the node (topics, services, /diagnostics names follow)
  -r FROM:=TO             remap a topic, e.g. -r /gear_dyn/daq:=/rig1/daq; recordings hold
                          the remapped names
  --log-level LEVEL       debug, info, warn, error or fatal

The parameters, their units and ranges: docs/parameters.md.
SIGINT, SIGTERM, SIGHUP, SIGUSR1, SIGUSR2 and SIGQUIT end the node in order (exit 0): a
running recording is closed with its summary and index. Bad parameters: one line, exit 2."""


def build_parser() -> argparse.ArgumentParser:
    """The node's own command line: no options but --help; the rest are ROS arguments."""
    return Parser(prog='sim', usage=USAGE, epilog=EPILOG,
                  formatter_class=argparse.RawDescriptionHelpFormatter,
                  description='Run the gear_dyn node: integrate the gear-pair model in real '
                  'time (or as fast as possible)\nand stream it as ROS 2 messages, with an '
                  'optional MCAP recording and Foxglove server.')


def _split(argv: Sequence[str]) -> Tuple[List[str], List[str]]:
    """(arguments outside ``--ros-args ... [--]`` blocks, those inside), after argv[0]."""
    plain: List[str] = []
    ros: List[str] = []
    inside = False
    for arg in argv[1:]:
        if arg == '--ros-args':
            inside = True
        elif arg == '--' and inside:
            inside = False
        else:
            (ros if inside else plain).append(arg)
    return plain, ros


def plain_arguments(argv: Sequence[str]) -> List[str]:
    """The arguments outside ``--ros-args ... [--]`` blocks (after the program name)."""
    return _split(argv)[0]


def ros_arguments(argv: Sequence[str]) -> List[str]:
    """The arguments inside ``--ros-args ... [--]`` blocks."""
    return _split(argv)[1]


def wants_help(argv: Sequence[str]) -> bool:
    """``sim --help`` and ``sim --ros-args --help`` (which rcl does not know) ask for usage."""
    plain, ros = _split(argv)
    return any(a in HELP_FLAGS for a in plain + ros)


def with_default_params_file(argv: List[str]) -> List[str]:
    """Put the installed config/gear_params.yaml first, so later files and -p override it."""
    from ..model.params_file import default_params_file
    path = default_params_file()
    try:
        open(path, 'rb').close()
    except OSError:
        return list(argv)
    return [argv[0], '--ros-args', '--params-file', path, '--'] + list(argv[1:])


def _node_name(argv: Sequence[str]) -> str:
    """The node name after a ``-r __node:=NAME`` remap, if any."""
    args = ros_arguments(argv)
    for flag, value in zip(args, args[1:]):
        if flag in ('-r', '--remap') and value.startswith('__node:='):
            return value.split(':=', 1)[1]
    return contract.NODE_NAME


# Every signal that ends the node in order.  Python's defaults kill it on the spot for SIGHUP
# (a closed terminal), SIGUSR1 and SIGUSR2, which left a recording without its summary;
# SIGQUIT would dump core (and is ignored in a background job of a shell).
STOP_SIGNALS = (signal.SIGINT, signal.SIGTERM, signal.SIGHUP, signal.SIGUSR1, signal.SIGUSR2,
                signal.SIGQUIT)


class _StopRequest:
    """A stop signal sets a flag; the spin loop ends and the node shuts down in order.

    Why not rclpy's own handlers: they invalidate the context at once, so closing the
    recording afterwards could no longer log to /rosout, and an exception raised inside a
    callback could interrupt a half-written chunk.  Why a flag and no logging here: the
    handler runs between two bytecodes of whatever the main thread does.  Until the spin loop
    starts (``starting``) there is no chunk to protect: a signal then ends start-up at once
    (KeyboardInterrupt), whatever it is reading or compiling.
    """

    def __init__(self) -> None:
        self.signum: Optional[int] = None
        self.starting = True
        for sig in STOP_SIGNALS:
            if sig == signal.SIGHUP and signal.getsignal(sig) == signal.SIG_IGN:
                continue                # nohup: the node outlives its terminal on purpose
            signal.signal(sig, self._handle)
        # After the handler, so that it chains to it: the stacks first, then the stop.
        faulthandler.register(signal.SIGQUIT, all_threads=True, chain=True)

    @property
    def requested(self) -> bool:
        return self.signum is not None

    def _handle(self, signum: int, frame: Any) -> None:
        if self.signum is None:
            self.signum = signum
        if self.starting:
            raise KeyboardInterrupt

    def leaving(self) -> None:
        """Ignore further stop signals: the node has stopped in order and the process exits.

        Why: at interpreter finalization Python resets every signal it handles to the
        default, and a second SIGINT arriving then killed the process (exit -2) after a clean
        shutdown.  An ignored signal stays ignored through finalization."""
        for sig in STOP_SIGNALS:
            signal.signal(sig, signal.SIG_IGN)

    def log(self, node: Any) -> None:
        """The one line that says why the node stops (none when rclpy ended it)."""
        if self.signum is not None:
            node.get_logger().info(f'{signal.Signals(self.signum).name} received: shutting '
                                   'down (a recording is closed with its summary)')


def main(args: Optional[List[str]] = None) -> None:
    stop = _StopRequest()               # first: a signal during start-up ends it at once
    try:
        _main(args, stop)
    finally:
        stop.leaving()


def _main(args: Optional[List[str]], stop: _StopRequest) -> None:
    """Help, argument and parameter checks, then the node (:func:`_run`)."""
    given = list(sys.argv if args is None else args)
    if wants_help(given):
        stop.starting = False
        sys.stdout.write(build_parser().format_help())
        return
    stray = plain_arguments(given)
    if stray:
        stop.starting = False
        build_parser().error(f'unrecognized arguments: {" ".join(stray)} (ROS arguments '
                             'go after --ros-args; see sim --help)')
    try:
        argv = with_default_params_file(given)
        from ..ros.node import startup              # rclpy, numba, the model: seconds
        from ..ros.node.sim_node import SETTINGS
        checked = startup.check(argv, _node_name(argv), SETTINGS, ('use_sim_time',))
    except KeyboardInterrupt:
        return
    if checked.errors:
        stop.starting = False           # from here on a signal cannot change the outcome
        for reason in checked.errors:
            print(f'gear_dyn: bad parameters: {reason}', file=sys.stderr)
        sys.exit(2)
    _run(argv, checked, stop)


def _run(argv: List[str], checked: Any, stop: _StopRequest) -> None:
    """Start rclpy and the node, spin until a stop, shut down in order."""
    import rclpy
    from rclpy.exceptions import ParameterException
    from rclpy.executors import ExternalShutdownException, SingleThreadedExecutor
    from rclpy.impl.implementation_singleton import rclpy_implementation as _rclpy
    from rclpy.signals import SignalHandlerOptions
    from ..ros.node.sim_node import SimNode
    try:
        rclpy.init(args=argv, signal_handler_options=SignalHandlerOptions.NO)
    except KeyboardInterrupt:
        return
    except _rclpy.UnknownROSArgsError as exc:
        stop.starting = False
        print(f'gear_dyn: unknown ROS arguments: {exc} (see sim --help)', file=sys.stderr)
        sys.exit(2)
    except _rclpy.RCLError as exc:      # what rcl refuses beyond the start-up check
        stop.starting = False
        print(f'gear_dyn: bad parameters: {exc}'.replace('\n', ' '), file=sys.stderr)
        sys.exit(2)
    node = None
    try:
        node = SimNode()
        for warning in checked.warnings:
            node.get_logger().warn(warning)
        if checked.unknown:
            node.get_logger().warn('unknown parameter(s) ignored: ' + ', '.join(
                f'{name} (from {checked.sources[name]})' for name in sorted(checked.unknown)))
        executor = SingleThreadedExecutor()
        executor.add_node(node)
        stop.starting = False
        while not stop.requested and rclpy.ok():
            executor.spin_once(timeout_sec=0.1)
    except (KeyboardInterrupt, ExternalShutdownException):
        pass
    except _rclpy.RCLError:
        if rclpy.ok() and not stop.requested:
            raise
    except (ValueError, ParameterException) as exc:
        stop.starting = False
        print(f'gear_dyn: bad parameters: {exc}', file=sys.stderr)
        sys.exit(2)
    finally:
        stop.starting = False
        if node is not None:
            stop.log(node)
            node.destroy_node()      # finishes the recording while /rosout still works
        rclpy.try_shutdown()


if __name__ == '__main__':
    main()
