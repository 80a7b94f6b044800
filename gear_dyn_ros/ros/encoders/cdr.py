"""The CDR byte-template builder every encoder of the node shares (XCDR1, little endian).

Why templates: every message the node streams has a fixed layout once its strings are fixed, so
an encoder lays the message out once with :class:`Layout` (alignment relative to the payload
start, as rmw_fastrtps writes it; padding always zero) and then fills the numeric fields of many
messages at once through a numpy structured view (:class:`FixedEncoder`).
"""

from __future__ import annotations

from typing import List, Sequence, Tuple

import numpy as np

ENCAPSULATION = b'\x00\x01\x00\x00'    # CDR, little endian, no options
NS = 1_000_000_000


class Layout:
    """A CDR byte template plus the offset and numpy format of every variable field.

    ``base`` is the payload offset (after the 4-byte encapsulation header) at which this
    layout starts; alignment is relative to the payload start, as in XCDR1.
    """

    def __init__(self, base: int = 0) -> None:
        self.base = base
        self.buf = bytearray()
        self.fields: List[Tuple[str, object, int]] = []

    def _align(self, n: int) -> None:
        self.buf += b'\0' * ((-(self.base + len(self.buf))) % n)

    def _put(self, fmt: str, size: int, value, name) -> None:
        self._align(size)
        if name is not None:
            self.fields.append((name, fmt, len(self.buf)))
        self.buf += np.array(value, dtype=fmt).tobytes()

    def u8(self, value: int = 0, name: str = None) -> None:
        self._put('u1', 1, value, name)

    def i32(self, value: int = 0, name: str = None) -> None:
        self._put('<i4', 4, value, name)

    def i64(self, value: int = 0, name: str = None) -> None:
        self._put('<i8', 8, value, name)

    def u32(self, value: int = 0, name: str = None) -> None:
        self._put('<u4', 4, value, name)

    def f64(self, value: float = 0.0, name: str = None) -> None:
        self._put('<f8', 8, value, name)

    def f64s(self, values: Sequence[float], name: str = None) -> None:
        """A fixed-size double array (or the body of a double sequence)."""
        n = len(values)
        if n == 0:
            return
        self._align(8)
        if name is not None:
            self.fields.append((name, ('<f8', (n,)), len(self.buf)))
        self.buf += np.asarray(values, dtype='<f8').tobytes()

    def seq_f64(self, values: Sequence[float], name: str = None) -> None:
        self.u32(len(values))
        self.f64s(values, name)

    def seq_i64(self, values: Sequence[int]) -> None:
        self.u32(len(values))
        if values:
            self._align(8)
            self.buf += np.asarray(values, dtype='<i8').tobytes()

    def seq_u8(self, values: Sequence[int]) -> None:
        """A byte[] or bool[] sequence (one byte per element, no alignment)."""
        self.u32(len(values))
        self.buf += bytes(int(v) & 0xFF for v in values)

    def string(self, text: str) -> None:
        data = text.encode('utf-8') + b'\0'
        self.u32(len(data))
        self.buf += data

    def strings(self, texts: Sequence[str]) -> None:
        self.u32(len(texts))
        for text in texts:
            self.string(text)

    def fixed_string(self, width: int, name: str) -> None:
        """A string field whose content is always ``width`` bytes (filled in per message)."""
        self.u32(width + 1)
        self.fields.append((name, f'S{width}', len(self.buf)))
        self.buf += b' ' * width + b'\0'

    def stamp(self, prefix: str = '') -> None:
        self.i32(0, prefix + 'sec')
        self.u32(0, prefix + 'nanosec')

    def header(self, frame_id: str) -> None:
        self.stamp()
        self.string(frame_id)

    def dtype(self, shift: int = 0) -> np.dtype:
        """Structured dtype over the template; ``shift`` adds the encapsulation header."""
        names = [f[0] for f in self.fields]
        return np.dtype({'names': names, 'formats': [f[1] for f in self.fields],
                         'offsets': [f[2] + shift for f in self.fields],
                         'itemsize': len(self.buf) + shift})


def split_stamp(stamp_ns: np.ndarray) -> Tuple[np.ndarray, np.ndarray]:
    ns = np.asarray(stamp_ns, dtype=np.int64)
    return ns // NS, ns % NS


def to_ns(t: np.ndarray) -> np.ndarray:
    """Simulation time [s] -> integer nanoseconds (rounded), the stamp of every message."""
    return np.rint(np.asarray(t, dtype=np.float64) * 1e9).astype(np.int64)


class FixedEncoder:
    """Many messages of one fixed layout: fill a structured batch, split into bytes."""

    def __init__(self, layout: Layout) -> None:
        self.template = np.frombuffer(ENCAPSULATION + bytes(layout.buf), dtype=np.uint8)
        self.dtype = layout.dtype(shift=len(ENCAPSULATION))
        self.size = self.template.size

    def batch(self, n: int) -> np.ndarray:
        return np.tile(self.template, n).view(self.dtype)

    def split(self, batch: np.ndarray) -> List[bytes]:
        raw = batch.tobytes()
        size = self.size
        return [raw[i:i + size] for i in range(0, len(raw), size)]

    def stamped(self, stamp_ns: np.ndarray) -> np.ndarray:
        batch = self.batch(len(stamp_ns))
        batch['sec'], batch['nanosec'] = split_stamp(stamp_ns)
        return batch

    def encode_vector(self, stamp_ns: np.ndarray, name: str, values: np.ndarray) -> List[bytes]:
        """Messages whose only varying parts are the stamp and the float64 vector ``name``."""
        batch = self.stamped(stamp_ns)
        batch[name] = values
        return self.split(batch)
