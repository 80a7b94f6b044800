"""recover's report on complete and on cut files (a surviving mutant,
docs/explanation/mutation.md)."""

from gear_dyn_ros.recording.recover import recover
from gear_dyn_ros.recording.writer import McapRecorder
from rclpy.qos import QoSProfile


def _point(i: int) -> bytes:
    from geometry_msgs.msg import PointStamped
    from rclpy.serialization import serialize_message
    m = PointStamped()
    m.point.x = float(i)
    return serialize_message(m)


def test_complete_input_is_reported_and_a_cut_one_is_not(tmp_path):
    path = tmp_path / 'whole.mcap'
    with McapRecorder(str(path), chunk_size=4096) as rec:
        for i in range(300):
            rec.write('/gear_dyn/poincare', 'geometry_msgs/msg/PointStamped',
                      QoSProfile(depth=10), _point(i), i)
    whole = recover(str(path), output=str(tmp_path / 'whole_out.mcap'))
    assert whole.ok and whole.complete_input and whole.messages == 300
    assert whole.lost_tail_bytes == 0
    cut = tmp_path / 'cut.mcap'
    data = path.read_bytes()
    cut.write_bytes(data[:len(data) - 100])          # footer and magic gone
    report = recover(str(cut), output=str(tmp_path / 'cut_out.mcap'))
    assert report.ok and not report.complete_input and report.messages == 300
