"""Static frames from the geometry and the TFMessage encoder, checked against rosbags' own
CDR serializer (its ros2_jazzy typestore has tf2_msgs) and read back by mcap_ros2 through the
schema text we write."""

import io
import math

from gear_dyn_ros.model import GearParams
from gear_dyn_ros.ros.encoders import frames
from mcap.writer import Writer
from mcap.reader import make_reader
from mcap_ros2.decoder import DecoderFactory
import numpy as np
import pytest
from rosbags.typesys import get_typestore, Stores

STORE = get_typestore(Stores.ROS2_JAZZY)


def _rosbags_tf(transforms, stamp_ns):
    T = STORE.types
    sec, nsec = divmod(stamp_ns, 10**9)
    items = []
    for tr in transforms:
        items.append(T['geometry_msgs/msg/TransformStamped'](
            header=T['std_msgs/msg/Header'](
                stamp=T['builtin_interfaces/msg/Time'](sec=sec, nanosec=nsec),
                frame_id=tr.parent),
            child_frame_id=tr.child,
            transform=T['geometry_msgs/msg/Transform'](
                translation=T['geometry_msgs/msg/Vector3'](*tr.translation),
                rotation=T['geometry_msgs/msg/Quaternion'](*tr.rotation))))
    return T['tf2_msgs/msg/TFMessage'](transforms=items)


def test_frames_from_the_default_geometry():
    p = GearParams()
    pinion, gear = frames.static_transforms(p)
    assert (pinion.parent, pinion.child) == ('gear_pair', 'pinion_bearing')
    assert (gear.parent, gear.child) == ('gear_pair', 'gear_bearing')
    assert pinion.translation == pytest.approx((0.13 * math.tan(math.radians(12.75)), 0, 0))
    assert pinion.translation[0] == pytest.approx(0.0294, abs=1e-4)
    assert gear.translation == (0.0, -0.13, 0.0)
    assert pinion.rotation == gear.rotation == (0.0, 0.0, 0.0, 1.0)
    # the pinion thrust of the default set points away from the apex (+y, apex at -r_m y)
    from gear_dyn_ros.model.derived import derive
    assert -derive(p).a[1] > 0


def test_geometry_changes_move_the_frames():
    p = GearParams(gear_mesh_radius=0.2, pinion_cone_angle=math.radians(30))
    pinion, gear = frames.static_transforms(p)
    assert pinion.translation[0] == pytest.approx(0.2 / math.sqrt(3))
    assert gear.translation[1] == -0.2


def test_prefix_keeps_names_unique_and_rejects_bad_ones():
    a = frames.static_transforms(GearParams(), 'left/')
    b = frames.static_transforms(GearParams(), 'right_')
    names = {t.parent for t in a + b} | {t.child for t in a + b}
    assert names == {'left/gear_pair', 'left/pinion_bearing', 'left/gear_bearing',
                     'right_gear_pair', 'right_pinion_bearing', 'right_gear_bearing'}
    assert frames.frame_names('r1/') == ('r1/gear_pair', 'r1/pinion_bearing', 'r1/gear_bearing')
    for bad in ('/left', 'a b', 'x//y', 'é', 3):
        with pytest.raises(ValueError, match='frame_prefix'):
            frames.frame_names(bad)


@pytest.mark.parametrize('prefix', ['', 'a/', 'robot_12/'])
@pytest.mark.parametrize('stamp', [0, 1_500_000_123])
def test_encoder_equals_rosbags_serializer(prefix, stamp):
    trs = frames.static_transforms(GearParams(), prefix) + (
        frames.StaticTransform('x', 'yy', (1.0, -2.0, 3e-9),
                               (0.0, math.sqrt(0.5), 0.0, math.sqrt(0.5))),)
    ours = frames.encode_tf_message(trs, stamp)
    ref = STORE.serialize_cdr(_rosbags_tf(trs, stamp), 'tf2_msgs/msg/TFMessage')
    assert ours == bytes(ref)
    back = STORE.deserialize_cdr(ours, 'tf2_msgs/msg/TFMessage')
    assert [t.child_frame_id for t in back.transforms] == [t.child for t in trs]


def test_encoder_rejects_bad_transforms():
    with pytest.raises(ValueError, match='quaternion'):
        frames.encode_tf_message([frames.StaticTransform('a', 'b', (0, 0, 0), (0, 0, 0, 2))])
    with pytest.raises(ValueError, match='non-finite'):
        frames.encode_tf_message([frames.StaticTransform('a', 'b', (math.nan, 0, 0))])


def test_schema_text_decodes_in_mcap_ros2():
    """What Foxglove and any MCAP reader get: our schema text and our bytes."""
    text = frames.tf_message_definition()
    assert text.startswith(frames.TF_MESSAGE_ROOT)
    assert 'MSG: geometry_msgs/TransformStamped\n' in text
    trs = frames.static_transforms(GearParams(), 'p/')
    buf = io.BytesIO()
    w = Writer(buf)
    w.start(profile='ros2')
    sid = w.register_schema(frames.TF_MESSAGE_TYPE, 'ros2msg', text.encode())
    cid = w.register_channel(frames.TF_STATIC_TOPIC, 'cdr', sid)
    w.add_message(cid, log_time=0, publish_time=0, data=frames.encode_tf_message(trs))
    w.finish()
    buf.seek(0)
    reader = make_reader(buf, decoder_factories=[DecoderFactory()])
    (_, _, _, msg), = reader.iter_decoded_messages()
    got = [(t.header.frame_id, t.child_frame_id,
            (t.transform.translation.x, t.transform.translation.y, t.transform.translation.z),
            t.transform.rotation.w) for t in msg.transforms]
    assert got == [(t.parent, t.child, t.translation, 1.0) for t in trs]
    assert np.isclose(got[0][2][0], 0.13 * math.tan(GearParams().pinion_cone_angle))


def test_recorder_writes_tf_static_without_tf2_msgs(tmp_path):
    """The project's recorder gets the TFMessage schema even where tf2_msgs is not installed."""
    from gear_dyn_ros.recording.writer import McapRecorder
    path = str(tmp_path / 'tf.mcap')
    trs = frames.static_transforms(GearParams(), 'q/')
    with McapRecorder(path) as rec:
        rec.write(frames.TF_STATIC_TOPIC, frames.TF_MESSAGE_TYPE, None,
                  frames.encode_tf_message(trs, 5), 5)
    with open(path, 'rb') as f:
        reader = make_reader(f, decoder_factories=[DecoderFactory()])
        (schema, channel, message, msg), = reader.iter_decoded_messages()
    assert schema.name == frames.TF_MESSAGE_TYPE
    assert schema.data.decode() == frames.tf_message_definition()
    assert [t.child_frame_id for t in msg.transforms] == ['q/pinion_bearing', 'q/gear_bearing']
    back = STORE.deserialize_cdr(message.data, frames.TF_MESSAGE_TYPE)
    assert back.transforms[1].transform.translation.y == -0.13
