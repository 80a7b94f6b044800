"""The static frames of the gear pair (REP 103) and a CDR encoder for tf2_msgs/msg/TFMessage.

Convention (docs/stream.md, "Frames").  ``gear_pair`` has its origin at the mean mesh point,
where the mesh force acts (so ``~/mesh_force`` is a wrench about its own origin), and the
model's axes: x along the pinion's radial direction at the mesh point, y along the pinion
axis, z vertical (up, REP 103; the paper's "vertical plane" of the clearances b_3j).  The
model resolves every bearing motion on these same axes, so both bearing frames are pure
translations of ``gear_pair`` (identity rotations; a triaxial accelerometer mounted with its
axes on the model's):

* ``pinion_bearing`` at the pinion centre, on the pinion axis: + r_p x, with the pinion mean
  pitch radius r_p = r_m tan(gamma_1) (90 deg shaft angle, where tan gamma_1 = r_p / r_m);
* ``gear_bearing`` at the gear centre, on the gear axis (parallel to x): - r_m y, on the side
  of the pitch cone apex, so that the default set's pinion thrust (-a2 F_n > 0 along y)
  points away from the apex, as spiral bevel pinions are designed.

``pinion_base_radius`` r1 is the model's torsional lever, not a position: the placement uses
``gear_mesh_radius`` and ``pinion_cone_angle`` only.

tf2_msgs has no PyPI wheel: without it no DDS publisher of TFMessage can exist here, so the
encoder writes the bytes itself and :func:`tf_message_definition` supplies the MCAP schema.
"""

from __future__ import annotations

from dataclasses import dataclass
import math
import re
from typing import Sequence, Tuple

import numpy as np

from .cdr import ENCAPSULATION, Layout
from ...model import GearParams

TF_STATIC_TOPIC = '/tf_static'
TF_MESSAGE_TYPE = 'tf2_msgs/msg/TFMessage'
TF_MESSAGE_ROOT = 'geometry_msgs/TransformStamped[] transforms\n'   # tf2_msgs/msg/TFMessage.msg
GEAR_PAIR, PINION_BEARING, GEAR_BEARING = 'gear_pair', 'pinion_bearing', 'gear_bearing'

_PREFIX = re.compile(r'^([A-Za-z0-9_][A-Za-z0-9_]*/?)*$')


@dataclass(frozen=True)
class StaticTransform:
    """child pose in parent: translation [m], rotation quaternion (x, y, z, w)."""

    parent: str
    child: str
    translation: Tuple[float, float, float]
    rotation: Tuple[float, float, float, float] = (0.0, 0.0, 0.0, 1.0)


def check_prefix(prefix: str) -> str:
    """``frame_prefix`` as tf2 wants frame ids: no leading '/', letters, digits, '_' and '/'."""
    if not isinstance(prefix, str) or prefix.startswith('/') or not _PREFIX.match(prefix):
        raise ValueError(f'frame_prefix: {prefix!r} must be empty or like "left_" or '
                         f'"robot1/" (letters, digits, _ and /, no leading /)')
    return prefix


def frame_names(prefix: str = '') -> Tuple[str, str, str]:
    """(gear_pair, pinion_bearing, gear_bearing) with the prefix, for every frame_id."""
    check_prefix(prefix)
    return prefix + GEAR_PAIR, prefix + PINION_BEARING, prefix + GEAR_BEARING


def static_transforms(params: GearParams, prefix: str = '') -> Tuple[StaticTransform, ...]:
    """The two bearing frames in ``gear_pair`` from the geometry (see the module docstring)."""
    pair, pinion, gear = frame_names(prefix)
    r_m = params.gear_mesh_radius
    r_p = r_m * math.tan(params.pinion_cone_angle)
    return (StaticTransform(pair, pinion, (r_p, 0.0, 0.0)),
            StaticTransform(pair, gear, (0.0, -r_m, 0.0)))


def encode_tf_message(transforms: Sequence[StaticTransform], stamp_ns: int = 0) -> bytes:
    """tf2_msgs/msg/TFMessage CDR (XCDR1 little endian), all transforms stamped ``stamp_ns``."""
    lay = Layout()
    lay.u32(len(transforms))
    sec, nsec = divmod(int(stamp_ns), 1_000_000_000)
    for tr in transforms:
        for v in (*tr.translation, *tr.rotation):
            if not math.isfinite(v):
                raise ValueError(f'{tr.child}: non-finite transform {tr}')
        norm = math.sqrt(sum(q * q for q in tr.rotation))
        if abs(norm - 1.0) > 1e-9:
            raise ValueError(f'{tr.child}: rotation is not a unit quaternion (|q| = {norm})')
        lay.i32(sec)
        lay.u32(nsec)
        lay.string(tr.parent)
        lay.string(tr.child)
        lay.f64s(np.array(tr.translation, dtype=float))
        lay.f64s(np.array(tr.rotation, dtype=float))
    return ENCAPSULATION + bytes(lay.buf)


def tf_message_definition() -> str:
    """The ``ros2msg`` schema text of TFMessage, in rosbag2's concatenation.

    From the ament index when tf2_msgs is installed; otherwise TFMessage.msg's one line and its
    dependencies from the installed geometry_msgs and std_msgs, in the same order rosbag2
    writes them.
    """
    from ...recording import schemas
    try:
        return schemas.message_definition(TF_MESSAGE_TYPE)
    except schemas.SchemaError:
        pass
    dep = 'geometry_msgs/TransformStamped'
    return (TF_MESSAGE_ROOT + '\n' + schemas.DELIMITER + 'MSG: ' + dep + '\n'
            + schemas.message_definition(dep))


def tf2_msgs_available() -> bool:
    """Can this machine create a DDS publisher of tf2_msgs/msg/TFMessage?"""
    try:
        import tf2_msgs.msg  # noqa: F401
    except ImportError:
        return False
    return True
