"""The recording room's exceptions: one root, :class:`RecordingError`, as mcap has ``McapError``.

Why one root: a caller that only wants "the file could not be read or written" (a CLI turning
any failure into one line and exit 2) catches :class:`RecordingError`; a caller that must tell
the cases apart catches a subclass.  Each subclass also keeps the built-in base it had before
the root existed (``OSError`` for the recorder, ``ValueError`` for the decoders,
``LookupError`` for a missing type), so code that catches those still does.

::

    RecordingError
    +-- McapReadError                   the reader: missing, not MCAP, truncated or damaged
    +-- RecorderError(OSError)          the writer: the file cannot be created or written
    +-- CdrError(ValueError)            cdr: the bytes do not decode as the schema says
    +-- CloudDecodeError(ValueError)    cloud_decode: not a well-formed PointCloud2
    +-- SchemaError(LookupError)        schemas: a type's definition is not to be found

Nothing here imports anything, so every module of the room (and its callers) can use it.
"""


class RecordingError(Exception):
    """Any failure of the recording room (reading, writing, decoding, schema lookup)."""


class McapReadError(RecordingError):
    """The file is missing, not MCAP, truncated (no summary) or damaged."""


class RecorderError(RecordingError, OSError):
    """The file could not be created or written; the recorder has stopped."""


class CdrError(RecordingError, ValueError):
    """The bytes do not decode as the schema says (damaged, truncated or another encoding)."""


class CloudDecodeError(RecordingError, ValueError):
    """The bytes are not a well-formed PointCloud2."""


class SchemaError(RecordingError, LookupError):
    """A type's definition cannot be found in the ament index (or is malformed)."""
