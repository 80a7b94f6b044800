"""``sim``: run the ``gear_dyn`` node until a signal or the end of the ROS context.

The shipped config/gear_params.yaml goes in front of the command line, so later
``--params-file``s and ``-p`` override it.  Every override is checked against the parameter
specifications before rclpy starts (ros/node/startup.py): a bad one is one line and exit 2.

Signals (docs/node.md): SIGINT, SIGTERM, SIGHUP, SIGUSR1, SIGUSR2 and SIGQUIT all end the node
in order, with one log line naming the signal, and a running recording is closed with its
summary and index.  SIGQUIT first writes every thread's Python stack to stderr (faulthandler,
at once, even while the main thread is stuck), so a hung node shows where it hangs.  A SIGHUP
that the parent ignores (``nohup``) stays ignored.
"""

from __future__ import annotations

import faulthandler
import signal
import sys
from typing import Any, List, Optional, Sequence

import rclpy
from rclpy.exceptions import ParameterException
from rclpy.executors import ExternalShutdownException, SingleThreadedExecutor
from rclpy.impl.implementation_singleton import rclpy_implementation as _rclpy
from rclpy.signals import SignalHandlerOptions

from .. import contract
from ..model.params_file import default_params_file
from ..ros.node import startup
from ..ros.node.sim_node import SETTINGS, SimNode

RCLError = _rclpy.RCLError


def with_default_params_file(argv: List[str]) -> List[str]:
    """Put the installed config/gear_params.yaml first, so later files and -p override it."""
    path = default_params_file()
    try:
        open(path, 'rb').close()
    except OSError:
        return list(argv)
    return [argv[0], '--ros-args', '--params-file', path, '--'] + list(argv[1:])


def _node_name(argv: Sequence[str]) -> str:
    """The node name after a ``-r __node:=NAME`` remap, if any."""
    args = startup.ros_arguments(argv)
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

    def log(self, node: Any) -> None:
        """The one line that says why the node stops (none when rclpy ended it)."""
        if self.signum is not None:
            node.get_logger().info(f'{signal.Signals(self.signum).name} received: shutting '
                                   'down (a recording is closed with its summary)')


def main(args: Optional[List[str]] = None) -> None:
    stop = _StopRequest()               # first: a signal during start-up ends it at once
    try:
        argv = with_default_params_file(sys.argv if args is None else args)
        checked = startup.check(argv, _node_name(argv), SETTINGS, ('use_sim_time',))
    except KeyboardInterrupt:
        return
    if checked.errors:
        stop.starting = False           # from here on a signal cannot change the outcome
        for reason in checked.errors:
            print(f'gear_dyn: bad parameters: {reason}', file=sys.stderr)
        sys.exit(2)
    try:
        rclpy.init(args=argv, signal_handler_options=SignalHandlerOptions.NO)
    except KeyboardInterrupt:
        return
    except RCLError as exc:             # what rcl refuses beyond the start-up check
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
    except RCLError:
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
