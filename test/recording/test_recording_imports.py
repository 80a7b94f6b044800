"""The recording room stands on the contract alone: importing and using the reader, writer,
recover and CDR decoding loads neither numba (nor the kernel), nor rclpy, nor any room of the
package above it.  Checked in a fresh interpreter, after real work, so a late import inside a
function counts too."""

import json
import subprocess
import sys

from bad_files import FIXTURES

ALLOWED = ('gear_dyn_ros', 'gear_dyn_ros.contract', 'gear_dyn_ros.recording',
           'gear_dyn_ros.numba_cache')

CODE = '''
import io, json, os, sys, tempfile
from gear_dyn_ros.recording import cdr, reader, recover, writer
fixture = sys.argv[1]
with reader.RunReader(fixture) as run:
    n = len(run.samples()) + len(run.poincare()) + len(run.events()) + len(run.daq())
    n += len(run.parameter_changes()) + sum(1 for _ in run.decoded())
    schema, _, msg = next(run.raw_messages(['/clock']))
    n += cdr.stamp_ns(cdr.decoder_for(schema.name, bytes(schema.data).decode())
                      .decode(msg.data).clock) > 0
with tempfile.TemporaryDirectory() as tmp:
    path = os.path.join(tmp, 'run.mcap')
    rec = writer.McapRecorder(path, fsync=False)
    rec.write('/clock', 'rosgraph_msgs/msg/Clock', None, bytes(msg.data), 1)
    rec.close()
    with open(path, 'rb') as f:
        data = f.read()
    with open(path, 'wb') as f:
        f.write(data[:len(data) - 40])
    n += recover.recover(path).messages
print(json.dumps({'n': n, 'modules': sorted(sys.modules)}))
'''


def _modules_after_use():
    proc = subprocess.run([sys.executable, '-c', CODE, str(FIXTURES / 'chaotic_omega1p6.mcap')],
                          capture_output=True, text=True, timeout=180)
    assert proc.returncode == 0, proc.stderr
    out = json.loads(proc.stdout)
    assert out['n'] > 1000                      # the work really happened
    return out['modules']


def test_recording_loads_no_numba_no_rclpy_and_no_room_above_it():
    modules = _modules_after_use()
    roots = {m.split('.')[0] for m in modules}
    assert sorted(roots & {'numba', 'llvmlite', 'rclpy', 'rpyutils', 'rosidl_runtime_py'}) == []
    ours = [m for m in modules if m.split('.')[0] == 'gear_dyn_ros']
    assert 'gear_dyn_ros.recording.reader' in ours and 'gear_dyn_ros.contract' in ours
    outside = [m for m in ours
               if not any(m == a or m.startswith(a + '.') for a in ALLOWED[1:])
               and m != ALLOWED[0]]
    assert outside == []
