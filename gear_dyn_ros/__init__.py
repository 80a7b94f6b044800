"""gear_dyn_ros: spiral bevel gear pair dynamics, its ROS 2 node, recordings and analysis."""

import signal as _signal
import sys as _sys


def _quiet_start() -> None:
    """A stop signal while an installed executable is still importing ends it quietly (exit 0).

    Why here, first: an executable's ``main()`` installs its own signal handlers, but before
    it runs, the console script imports this package (the numba cache set-up) and then
    ``cli/<exe>.py`` with rclpy, numba and the model, which takes seconds.  Python's default
    SIGINT handler raised KeyboardInterrupt in the middle of one of those imports: a traceback
    and exit 130.  Until ``main()`` replaces it, SIGINT and SIGTERM end start-up with
    ``SystemExit(0)``; nothing is open yet that needs closing.

    Only in a process started as one of the executables: the setuptools entry script (it sets
    ``__requires__ = 'gear-dyn-ros==...'`` in ``__main__``; what ``ros2 run`` and ``./run``
    start) or ``python -m gear_dyn_ros.cli.<exe>``.  A process that imports the package as a
    library (a test, a notebook, a user's node) keeps its own handlers.  The interpreter's own
    start, before this runs (about 0.1 s), is outside any package code.
    """
    main = _sys.modules.get('__main__')
    argv = list(getattr(_sys, 'orig_argv', ()))
    if not (str(getattr(main, '__requires__', '')).startswith('gear-dyn-ros')
            or ('-m' in argv[:-1]
                and argv[argv.index('-m') + 1].startswith('gear_dyn_ros.cli.'))):
        return

    def stop(signum, frame):
        raise SystemExit(0)
    for sig in (_signal.SIGINT, _signal.SIGTERM):
        if _signal.getsignal(sig) in (_signal.default_int_handler, _signal.SIG_DFL):
            _signal.signal(sig, stop)


_quiet_start()

from . import numba_cache as _numba_cache  # noqa: E402

# Before any jitted module is decorated: numba's cache keyed on the jitted sources.
_numba_cache.configure()
