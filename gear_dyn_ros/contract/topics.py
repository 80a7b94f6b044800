"""Topic names, message types and QoS of the node's streams, and the record_topics presets.

Plain data, no import of the package, so the node, the recorder, the reader, the replay node
and the analysis all agree on one definition.  Topic names starting with ``~/`` are node-relative
(``~/samples`` of node ``gear_dyn`` is ``/gear_dyn/samples``).

Message layouts (every stamp is simulation time t = tau / omega_n; docs/explanation/stream.md has
the fields and units).  Every batched topic sends ONE message per integration chunk, empty ones
included, all stamped with the chunk's start time (complete stamp sequences, ExactTime sync):

* ``~/samples`` sensor_msgs/PointCloud2, the lossless full-rate block (layouts.BLOCK_FIELDS:
  float64 t, delta, delta_dot, delta_ddot, mesh_force, phi, x1..z2, their _dot and _ddot),
  frame FRAME_GEAR_PAIR; bit for bit a direct Simulator(sample_rate) run.
* ``~/poincare`` PointCloud2 of the chunk's section points (layouts.POINCARE_FIELDS: display
  x, y, z in b_c, float64 t [s], delta [m], delta_dot [m/s], mesh_force [N]).
* ``~/events`` PointCloud2 of the chunk's contact events and tacho pulses
  (layouts.EVENT_FIELDS: t, velocity, position, delta, uint8 kind = events.KIND_NAMES code,
  uint8 channel = events.CHANNEL_NAMES index; a tacho pulse has channel 0, velocity = shaft
  speed [rad/s] and position = shaft angle 2 pi k [rad] at revolution k).
* ``~/daq`` PointCloud2 of the anti-aliased DAQ samples at daq_rate, all channels of the one
  synchronous acquisition in one record per sample (layouts.daq_fields: float64 t [s], then
  float32 pinion_accel_x..z, gear_accel_x..z [m/s^2]: housing accelerations through the
  transfer path, sensors/housing.py, or the bodies' with housing_transfer off; and
  mesh_force [N]), frame
  FRAME_GEAR_PAIR (the sensors' frames are in /tf_static; docs/stream.md section 13 says why
  one cloud and not one per sensor).
* ``~/mesh_state`` sensor_msgs/JointState at live_rate (anti-alias decimated): name ['mesh'],
  position [delta m], velocity [delta_dot m/s], effort [F_n N].
* ``~/mesh_force`` geometry_msgs/WrenchStamped at live_rate: force on the gear [N].
* ``~/joint_states`` sensor_msgs/JointState at live_rate (exact, not filtered): name
  SHAFT_JOINT_NAMES, position = shaft angle phi_total / z [rad] (unwrapped), velocity [rad/s].
* ``~/pinion_accel``, ``~/gear_accel`` sensor_msgs/Imu at live_rate: linear_acceleration of the
  gear body on its bearing [m/s^2] (the model's coordinates; the housing accelerations are the
  ~/daq channels); orientation and angular velocity unknown (covariance[0] = -1).
* ``~/vibration_levels`` sensor_msgs/JointState, one per levels_window of DAQ samples (stamped
  at the window's last sample): name = '<sensor>/<level>' for each accelerometer channel and
  level of sensors/levels.LEVELS (accel_rms, velocity_rms, peak, crest_factor, kurtosis,
  envelope_rms), position = the values (SI), velocity and effort empty.
* ``/clock`` rosgraph_msgs/Clock; ``/diagnostics`` diagnostic_msgs/DiagnosticArray (1 Hz
  wall; event rates by kind, regime, totals); ``/tf_static`` tf2_msgs/TFMessage (sinks always,
  DDS when tf2_msgs is installed).

QoS (REP 2003): every publisher is reliable, volatile, keep-last with a depth of HISTORY_S (2 s)
of that topic's messages at the highest rate its parameters allow (below), so reliable and
best-effort subscribers both match;
``qos_overrides.<topic>.publisher.*`` parameters change any of them at start-up.
"""

from .events import CHANNEL_NAMES

NODE_NAME = 'gear_dyn'
NODE = '/' + NODE_NAME                  # fully qualified name in the root namespace
PARAMETER_EVENTS = '/parameter_events'
PARAMETER_EVENT_TYPE = 'rcl_interfaces/msg/ParameterEvent'
FRAME_GEAR_PAIR = 'gear_pair'
FRAME_PINION = 'pinion_bearing'
FRAME_GEAR = 'gear_bearing'

JOINT_NAMES = CHANNEL_NAMES        # the model's channels: mesh, then the six bearing axes
SHAFT_JOINT_NAMES = ('pinion', 'gear')  # ~/joint_states (model/shafts.py)
EVENT_KEYS = ('kind', 'channel', 'time', 'velocity', 'position', 'delta')   # old ~/impacts files
OLD_IMPACTS_TOPIC = '~/impacts'         # DiagnosticArray per event, in recordings before 12/2026
POINTCLOUD2 = 'sensor_msgs/msg/PointCloud2'
# Recordings of 12/2026 before the one ~/daq cloud: one cloud per sensor (RunReader.daq reads
# them): topic -> prefix of its fields' channel names.
OLD_DAQ_TOPICS = {'~/daq/pinion_accel': 'pinion_', '~/daq/gear_accel': 'gear_',
                  '~/daq/mesh_force': ''}
TF_STATIC = '/tf_static'
TF_MESSAGE_TYPE = 'tf2_msgs/msg/TFMessage'

# History depths sized in time, not in messages: every KEEP_LAST depth holds HISTORY_S of its
# topic at the highest rate the declared parameter ranges allow at real time (the bounds below
# are those of ros/settings.NodeSettings): one cloud per chunk at the shortest chunk_duration,
# live_rate and clock_rate at their maxima.  Above real time (real_time_factor r > 1) the
# window is HISTORY_S / r of wall time.  docs/explanation/robustness.md has the memory this
# costs.
HISTORY_S = 2.0
MIN_CHUNK_DURATION = 1.0e-3     # [s] the node's timer ticks at most every 1 ms
MAX_LIVE_RATE = 3200.0          # [Hz] the largest live_rate the node sustains (benchmarks.md)
MAX_CLOCK_RATE = 1000.0         # [Hz]
CHUNK_DEPTH = int(round(HISTORY_S / MIN_CHUNK_DURATION))        # 2000
LIVE_DEPTH = int(round(HISTORY_S * MAX_LIVE_RATE))              # 6400
CLOCK_DEPTH = int(round(HISTORY_S * MAX_CLOCK_RATE))            # 2000
MIN_LEVELS_WINDOW = 0.05        # [s] shortest levels_window (ros/settings.py)
LEVELS_DEPTH = int(round(HISTORY_S / MIN_LEVELS_WINDOW))        # 40

# key -> (topic, type, qos).  QoS: (reliability, durability, history depth).
TOPICS = {
    'samples': ('~/samples', POINTCLOUD2, ('reliable', 'volatile', CHUNK_DEPTH)),
    'poincare': ('~/poincare', POINTCLOUD2, ('reliable', 'volatile', CHUNK_DEPTH)),
    'events': ('~/events', POINTCLOUD2, ('reliable', 'volatile', CHUNK_DEPTH)),
    'daq': ('~/daq', POINTCLOUD2, ('reliable', 'volatile', CHUNK_DEPTH)),
    'mesh_state': ('~/mesh_state', 'sensor_msgs/msg/JointState',
                   ('reliable', 'volatile', LIVE_DEPTH)),
    'mesh_force': ('~/mesh_force', 'geometry_msgs/msg/WrenchStamped',
                   ('reliable', 'volatile', LIVE_DEPTH)),
    'pinion_accel': ('~/pinion_accel', 'sensor_msgs/msg/Imu',
                     ('reliable', 'volatile', LIVE_DEPTH)),
    'gear_accel': ('~/gear_accel', 'sensor_msgs/msg/Imu', ('reliable', 'volatile', LIVE_DEPTH)),
    'joint_states': ('~/joint_states', 'sensor_msgs/msg/JointState',
                     ('reliable', 'volatile', LIVE_DEPTH)),
    'clock': ('/clock', 'rosgraph_msgs/msg/Clock', ('reliable', 'volatile', CLOCK_DEPTH)),
    'diagnostics': ('/diagnostics', 'diagnostic_msgs/msg/DiagnosticArray',
                    ('reliable', 'volatile', 10)),
}
# Derived data, same form: ~/spectrum, the housing-acceleration spectrum as rows of a
# Float64MultiArray (ros/foxglove/spectrum.py), 4 per simulated second.  Its publisher is built
# by the module that computes it, so it stays out of TOPICS (the per-chunk streams).
# ~/vibration_levels (sensors/levels.py) is derived data too, one message per levels_window:
# the Emission creates its publisher, the chunk publisher computes it from the DAQ channels.
DERIVED_TOPICS = {
    'spectrum': ('~/spectrum', 'std_msgs/msg/Float64MultiArray', ('reliable', 'volatile', 10)),
    'vibration_levels': ('~/vibration_levels', 'sensor_msgs/msg/JointState',
                         ('reliable', 'volatile', LEVELS_DEPTH)),
}
# QoS of /tf_static (as tf2_ros' StaticTransformBroadcaster): latched.
TF_STATIC_QOS = ('reliable', 'transient_local', 1)

# record_topics presets (RecordingSettings): names are TOPICS keys, plus 'tf_static'.
HOUSEKEEPING = ('clock', 'diagnostics', 'tf_static', 'parameter_events')
RECORD_PRESETS = {
    'all': tuple(TOPICS) + ('tf_static', 'parameter_events') + tuple(DERIVED_TOPICS),
    'compact': ('daq', 'events', 'poincare') + HOUSEKEEPING,
    'lossless': ('samples', 'events', 'poincare') + HOUSEKEEPING,
    # (~/spectrum, 0.46 MB per simulated s, is derived data: in 'all' or by name)
}


def absolute(key: str, node_name: str = NODE_NAME, namespace: str = '/') -> str:
    """Absolute topic name of a TOPICS key ('samples' -> '/gear_dyn/samples')."""
    return resolve(TOPICS[key][0], node_name, namespace)


def resolve(topic: str, node_name: str = NODE_NAME, namespace: str = '/') -> str:
    """Absolute name of a node-relative topic, as rcl expands ``~/``."""
    if topic.startswith('~/'):
        ns = namespace.rstrip('/')
        return f'{ns}/{node_name}/{topic[2:]}'
    return topic
