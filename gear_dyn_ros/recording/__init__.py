"""MCAP recording (rosbag2 ros2 profile) of gear_dyn runs: the file format only, no rclpy.

* :class:`writer.McapRecorder` - writes already-serialised CDR messages to a path or any
  binary stream, in bounded memory.
* :class:`reader.RunReader` - numpy arrays and decoded messages from a recording.
* :mod:`cdr` - decodes any ROS 2 message from its CDR bytes and the schema in the file.
* :func:`recover.recover` - rewrite a truncated file into a complete, indexed one (streaming).
* :mod:`schemas` - schema text, type lookup and QoS as plain data, as rosbag2 writes them.
* :mod:`type_description` - REP 2011 type descriptions and ``RIHS01_`` hashes from ``.msg``
  text (for types, such as tf2_msgs/TFMessage, with no installed description).

The reader's parts are :mod:`mcap_file` (the MCAP container), :mod:`fast_cdr` (fixed-layout
decoding of older files) and :mod:`arrays` (the numpy views); the writer's are :mod:`chunks`,
:mod:`summary` and :mod:`targets` (where the bytes go).

Errors (:mod:`errors`) have one root, so a caller that only needs "this recording failed"
catches :class:`~errors.RecordingError`; each subclass keeps the built-in base callers
caught before the root existed::

    RecordingError
    +-- McapReadError                   reader: missing, not MCAP, truncated or damaged
    +-- RecorderError(OSError)          writer: the file cannot be created or written
    +-- CdrError(ValueError)            cdr: the bytes do not decode as the schema says
    +-- CloudDecodeError(ValueError)    cloud_decode: not a well-formed PointCloud2
    +-- SchemaError(LookupError)        schemas: a type's definition is not to be found

``recover.recover`` raises none of them on bad input: it returns a report that says why.

The ROS side (recording parameters and services, the replay node, rclpy message classes and
QoSProfiles) lives in ``gear_dyn_ros.ros``.
"""
