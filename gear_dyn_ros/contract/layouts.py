"""Field layouts of the PointCloud2 streams: (name, numpy type, SI unit) per field, in order.

The encoder (``ros/encoders/cloud.py``) packs them naturally aligned; the decoder
(``recording/cloud_decode.py``) reads any layout back from the fields a message lists, so these
tuples are the one place a field is named.
"""

from typing import Sequence, Tuple

Field = Tuple[str, str, str]

# Poincare section (one point per mesh period at phi = 0 mod 2 pi).  x, y, z are for display
# only: the paper's section coordinates delta / b_c and delta_dot / (b_c omega_n), z = 0, as
# float32 (RViz and Foxglove place points by float32 x, y, z; an SI map would be 10 um wide).
POINCARE_FIELDS: Tuple[Field, ...] = (
    ('x', 'f4', 'b_c'), ('y', 'f4', 'b_c'), ('z', 'f4', 'b_c'),
    ('t', 'f8', 's'), ('delta', 'f8', 'm'), ('delta_dot', 'f8', 'm/s'),
    ('mesh_force', 'f8', 'N'),
)

# Contact events and tacho pulses: kind codes and channel codes of contract/events.py.
EVENT_FIELDS: Tuple[Field, ...] = (
    ('t', 'f8', 's'), ('velocity', 'f8', 'm/s'), ('position', 'f8', 'm'),
    ('delta', 'f8', 'm'), ('kind', 'u1', ''), ('channel', 'u1', ''),
)

BEARING_AXES = ('x1', 'y1', 'z1', 'x2', 'y2', 'z2')

# Full-rate block (~/samples): every Samples field but gear_force (= mesh_force times the
# fixed line-of-action direction).
BLOCK_FIELDS: Tuple[Field, ...] = (
    (('t', 'f8', 's'), ('delta', 'f8', 'm'), ('delta_dot', 'f8', 'm/s'),
     ('delta_ddot', 'f8', 'm/s^2'), ('mesh_force', 'f8', 'N'), ('phi', 'f8', 'rad'))
    + tuple((a, 'f8', 'm') for a in BEARING_AXES)
    + tuple((a + '_dot', 'f8', 'm/s') for a in BEARING_AXES)
    + tuple((a + '_ddot', 'f8', 'm/s^2') for a in BEARING_AXES))


def daq_fields(channels: Sequence[Tuple[str, str]], kind: str = 'f4') -> Tuple[Field, ...]:
    """DAQ block (~/daq): float64 sample time ``t`` plus one field per (name, unit) channel.

    float32 (default) holds 24 bits, as many as a 24-bit DAQ converter delivers.
    """
    return (('t', 'f8', 's'),) + tuple((n, kind, u) for n, u in channels)
