"""The recorder's own counts agree with the summary an independent reader finds in the file."""

import io

from mcap.reader import make_reader

from gear_dyn_ros.recording.writer import McapRecorder

CLOCK = 'rosgraph_msgs/msg/Clock'


def _clock(t_ns):
    sec, nsec = divmod(t_ns, 10**9)
    return b'\x00\x01\x00\x00' + sec.to_bytes(4, 'little') + nsec.to_bytes(4, 'little')


def test_chunk_and_message_counts_match_the_written_summary():
    buf = io.BytesIO()
    rec = McapRecorder(buf, compression='zstd', chunk_size=200, fsync=False,
                       flush_interval=3600.0)
    for i in range(303):                        # 5 messages fill a chunk: 3 stay open
        rec.write('/clock', CLOCK, None, _clock(i), i)
    assert 0 < rec.chunk_count < 303 and rec.durable_count < rec.message_count == 303
    rec.flush()
    chunks, durable = rec.chunk_count, rec.durable_count
    rec.close()
    stats = make_reader(io.BytesIO(buf.getvalue()), validate_crcs=True).get_summary().statistics
    assert (stats.chunk_count, stats.message_count) == (chunks, durable)
    assert (chunks, durable) == (rec.chunk_count, 303)
