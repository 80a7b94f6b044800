"""One error root for the recording room: every failure of a real bad input is a
RecordingError, and each kind keeps the built-in base its callers catch."""

import errno
import inspect
import pkgutil

import pytest

from bad_files import FIXTURE
import gear_dyn_ros.recording as room
from gear_dyn_ros.recording import cdr, cloud_decode, errors, schemas
from gear_dyn_ros.recording.errors import (CdrError, CloudDecodeError, McapReadError,
                                           RecorderError, RecordingError, SchemaError)
from gear_dyn_ros.recording.reader import RunReader
from gear_dyn_ros.recording.recover import recover
from gear_dyn_ros.recording.writer import McapRecorder


def _public_exceptions():
    """(module, name, class) of every public exception class a room module defines."""
    for info in pkgutil.iter_modules(room.__path__):
        module = __import__(f'{room.__name__}.{info.name}', fromlist=['_'])
        for name, obj in vars(module).items():
            if (inspect.isclass(obj) and issubclass(obj, BaseException)
                    and obj.__module__ == module.__name__ and not name.startswith('_')):
                yield info.name, name, obj


def test_every_public_exception_of_the_room_is_a_recording_error():
    found = list(_public_exceptions())
    assert {name for _, name, _ in found} >= {
        'RecordingError', 'McapReadError', 'RecorderError', 'CdrError', 'CloudDecodeError',
        'SchemaError'}
    assert all(issubclass(cls, RecordingError) for _, _, cls in found), found
    callers_see = [cls for mod, _, cls in found if cls.__name__ in errors.__doc__]
    assert {cls.__module__ for cls in callers_see} == {errors.__name__}    # one home


@pytest.mark.parametrize('cls, base', [(RecorderError, OSError), (CdrError, ValueError),
                                       (CloudDecodeError, ValueError),
                                       (SchemaError, LookupError)])
def test_each_error_keeps_the_builtin_base_callers_catch(cls, base):
    assert issubclass(cls, base) and issubclass(cls, RecordingError)


def test_the_package_docstring_draws_the_tree():
    for name in ('RecordingError', 'McapReadError', 'RecorderError(OSError)',
                 'CdrError(ValueError)', 'CloudDecodeError(ValueError)',
                 'SchemaError(LookupError)'):
        assert name in room.__doc__ and name in errors.__doc__


def test_a_file_that_is_not_mcap_raises_a_recording_error(tmp_path):
    path = tmp_path / 'notes.mcap'
    path.write_bytes(b'plain text, not a recording\n' * 4)
    with pytest.raises(RecordingError, match='not an MCAP') as info:
        RunReader(path)
    assert type(info.value) is McapReadError


def test_an_unwritable_path_raises_a_recording_error_that_is_an_oserror(tmp_path):
    blocker = tmp_path / 'a_file'
    blocker.write_bytes(b'')
    with pytest.raises(RecordingError) as info:
        McapRecorder(str(blocker / 'run.mcap'), fsync=False)
    exc = info.value
    assert isinstance(exc, RecorderError) and isinstance(exc, OSError)
    assert exc.errno in (errno.ENOTDIR, errno.EEXIST)
    assert 'cannot create recording' in str(exc)


def test_truncated_cdr_raises_a_recording_error_that_is_a_valueerror():
    with RunReader(FIXTURE) as run:
        schema, channel, msg = next(run.raw_messages(['/clock']))
    dec = cdr.decoder_for(schema.name, bytes(schema.data).decode())
    assert dec.decode(msg.data) is not None
    with pytest.raises(RecordingError) as info:
        dec.decode(msg.data[:6])
    assert isinstance(info.value, CdrError) and isinstance(info.value, ValueError)


def test_a_broken_cloud_raises_a_recording_error_that_is_a_valueerror():
    with RunReader(FIXTURE) as run:
        topic = next(t for t, kind in run.topics.items()
                     if kind == 'sensor_msgs/msg/PointCloud2')
        _, _, msg = next(run.raw_messages([topic]))
    assert cloud_decode.decode(msg.data).width > 0
    with pytest.raises(RecordingError) as info:
        cloud_decode.decode(msg.data[:len(msg.data) // 2])
    assert isinstance(info.value, CloudDecodeError) and isinstance(info.value, ValueError)


def test_an_unknown_type_raises_a_recording_error_that_is_a_lookuperror():
    with pytest.raises(RecordingError) as info:
        schemas.message_definition('no_such_msgs/msg/Nothing')
    assert isinstance(info.value, SchemaError) and isinstance(info.value, LookupError)
    with pytest.raises(LookupError):
        schemas.split_type_name('not a type')


def test_recover_reports_instead_of_raising(tmp_path):
    path = tmp_path / 'empty.mcap'
    path.write_bytes(b'')
    report = recover(str(path))
    assert not report.ok and report.error == 'empty file'
