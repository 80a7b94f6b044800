"""The progress bar of the long runs: sweeps, and atlases and sweeps in tiles on Dask.

Its own module, below every runner: the sweep driver draws it, the executables draw it from
the tiles' ``on_tile`` callbacks, and none of them has to import another's machinery for it.
"""

from __future__ import annotations

import sys
import time
from typing import Optional, TextIO


class Progress:
    """A one-line progress bar on stderr (one line per 10 % when stderr is not a terminal)."""

    def __init__(self, total: int, label: str, stream: Optional[TextIO] = None,
                 enabled: bool = True, unit: str = '') -> None:
        self.total = max(1, total)
        self.unit = unit            # when given: the rate in <unit>/s is shown too
        self.label = label
        self.stream = stream or sys.stderr
        self.enabled = enabled
        self.t0 = time.monotonic()
        self.tty = hasattr(self.stream, 'isatty') and self.stream.isatty()
        self.last_decile = -1

    def update(self, done: int, start_done: int = 0) -> None:
        if not self.enabled:
            return
        frac = done / self.total
        el = time.monotonic() - self.t0
        rate = (done - start_done) / el if el > 0 else 0.0
        eta = (self.total - done) / rate if rate > 0 else float('nan')
        bar = '#' * int(30 * frac) + '-' * (30 - int(30 * frac))
        speed = f'{rate:.1f} {self.unit}/s, ' if self.unit else ''
        text = (f'{self.label} [{bar}] {done}/{self.total} {100 * frac:5.1f}% '
                f'{el:6.1f} s elapsed, {speed}ETA {eta:5.1f} s')
        if self.tty:
            self.stream.write('\r' + text)
            if done >= self.total:
                self.stream.write('\n')
            self.stream.flush()
        elif int(10 * frac) > self.last_decile:
            self.last_decile = int(10 * frac)
            self.stream.write(text + '\n')
            self.stream.flush()
