"""``~/spectrum``: the housing-acceleration spectrum the Foxglove dashboard draws (and DDS gets).

No standard Foxglove panel computes an FFT from a stream, so the node publishes one a few
times per second of simulation time: std_msgs/Float64MultiArray, row-major 7 x N with N =
n_fft/2 + 1 fixed (2049), so a Plot panel can slice rows by constant indices:

* row 0: frequency [Hz] (bin k = k * sample_rate / n_fft);
* rows 1-3: pinion bearing housing x, y, z acceleration amplitude [m/s^2];
* rows 4-6: gear bearing housing x, y, z acceleration amplitude [m/s^2].

``layout.dim[0]`` (label :data:`ROWS_LABEL`, size 7, stride 7N) and ``layout.dim[1]`` (label
'frequency_bin', size N, stride N) say so in the message itself.  Estimator: Welch average
(periodic Hann, 50 % overlap) of the full-rate samples since the previous message
(sensors/live_spectrum.py).  Messages are emitted at multiples of 1/rate s of simulation time
and logged/stamped at that time.

The node feeds the stream only while someone takes ``~/spectrum`` (a DDS subscriber, the
recorder, a Foxglove client).  A chunk that does not follow on from the previous one (a pause
in feeding longer than one message period, or time running backwards) restarts the average and
the schedule, so the first message after a resubscription is stamped after it and averages
only samples from after it.
"""

from __future__ import annotations

import array
import math
from typing import Any, Optional, Tuple

import numpy as np
from std_msgs.msg import Float64MultiArray, MultiArrayDimension

from ... import contract
from ...sensors.live_spectrum import LiveSpectrum
from ..encoders import objects
from .. import qos_overrides
from ..typed_reading import qos_profile

TOPIC, TYPE_NAME, _QOS = contract.DERIVED_TOPICS['spectrum']
ROWS = ('frequency_hz', 'pinion_x', 'pinion_y', 'pinion_z', 'gear_x', 'gear_y', 'gear_z')
ROWS_LABEL = ('rows: frequency [Hz], then housing acceleration amplitude [m/s^2] of '
              + ', '.join(ROWS[1:]))
N_FFT = 4096
RATE_HZ = 4.0
QOS = qos_profile(_QOS)


def row_slice(row: int, n_bins: int = N_FFT // 2 + 1) -> str:
    """Foxglove message-path slice of one row (inclusive bounds), e.g. '[2049:4097]'."""
    return f'[{row * n_bins}:{(row + 1) * n_bins - 1}]'


class SpectrumStream:
    """Creates the publisher on ``node``; ``feed`` returns (stamp_ns, CDR bytes) when due."""

    def __init__(self, node: Any, rate_hz: float = RATE_HZ, n_fft: int = N_FFT) -> None:
        self.rate_hz = rate_hz
        self._est = LiveSpectrum(n_fft, channels=6)
        self.publisher = node.create_publisher(
            Float64MultiArray, TOPIC, QOS,
            qos_overriding_options=qos_overrides.options())
        self.meta = (self.publisher.topic_name, TYPE_NAME, self.publisher.qos_profile)
        self._next_k: Optional[int] = None
        self._t_last = math.nan         # end of the previous chunk fed [s]
        n = self._est.n_bins
        self._msg = Float64MultiArray()
        self._msg.layout.dim = [
            MultiArrayDimension(label=ROWS_LABEL, size=len(ROWS), stride=len(ROWS) * n),
            MultiArrayDimension(label='frequency_bin', size=n, stride=n)]

    def feed(self, t_end: float, acc: np.ndarray, sample_rate: float
             ) -> Optional[Tuple[int, bytes]]:
        """Add a chunk's housing accelerations ``acc`` (n, 6) ending at ``t_end`` [s]."""
        est = self._est
        if sample_rate != est.sample_rate or self._gap(t_end, len(acc), sample_rate):
            est.reset(sample_rate)
            self._next_k = None
        self._t_last = t_end
        if self._next_k is None:
            self._next_k = math.floor(t_end * self.rate_hz) + 1
        est.add(acc)
        if t_end * self.rate_hz + 1e-9 < self._next_k:
            return None
        stamp_ns = int(round(self._next_k / self.rate_hz * 1e9))
        self._next_k = math.floor(t_end * self.rate_hz + 1e-9) + 1
        out = est.take()
        if out is None:
            return None
        freqs, amp, _ = out
        rows = np.concatenate((freqs[None, :], amp.T), axis=0)
        self._msg.data = array.array('d', rows.tobytes())
        return stamp_ns, objects.serialize(self._msg)

    def _gap(self, t_end: float, n: int, sample_rate: float) -> bool:
        """Did feeding pause (by more than one message period) or time run backwards?"""
        if math.isnan(self._t_last):
            return False
        t_first = t_end - (n - 1) / sample_rate
        return t_first - self._t_last > 1.0 / self.rate_hz or t_end < self._t_last
