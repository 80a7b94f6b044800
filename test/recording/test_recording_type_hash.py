"""RIHS01 type hashes computed from .msg texts: every installed type description is reproduced,
and the recorded /tf_static channel (tf2_msgs has no wheel here) carries its computed hash."""

import glob
import io
import json
import os

from ament_index_python.packages import get_package_share_directory, get_packages_with_prefixes
from mcap.reader import make_reader
import pytest

from gear_dyn_ros import contract
from gear_dyn_ros.recording import type_description as td
from gear_dyn_ros.recording.writer import McapRecorder

TF_MESSAGE = contract.TF_MESSAGE_TYPE
# The hash rosidl_generator_type_description writes into tf2_msgs' type support (Jazzy), as
# the generated C code of downstream packages lists it: an independent reference value.
ROSIDL_TF_MESSAGE_HASH = 'RIHS01_e369d0f05a23ae52508854b66f6aa0437f3449d652e8cbf22d5abe85d020f087'
TF_REFERENCES = ['builtin_interfaces/msg/Time', 'geometry_msgs/msg/Quaternion',
                 'geometry_msgs/msg/Transform', 'geometry_msgs/msg/TransformStamped',
                 'geometry_msgs/msg/Vector3', 'std_msgs/msg/Header']


def _installed_descriptions():
    """(type name, installed .json content) of every message type in the ament index."""
    out = []
    for pkg, prefix in sorted(get_packages_with_prefixes().items()):
        for path in sorted(glob.glob(os.path.join(prefix, 'share', pkg, 'msg', '*.json'))):
            with open(path, encoding='utf-8') as f:
                out.append((f'{pkg}/msg/{os.path.basename(path)[:-5]}', json.load(f)))
    return out


def _without_defaults(desc):
    """The installed description as it is hashed: default values removed."""
    return {'type_description': _strip(desc['type_description']),
            'referenced_type_descriptions': [_strip(d)
                                             for d in desc['referenced_type_descriptions']]}


def _strip(individual):
    return {'type_name': individual['type_name'],
            'fields': [{k: v for k, v in f.items() if k != 'default_value'}
                       for f in individual['fields']]}


INSTALLED = _installed_descriptions()


def test_the_environment_holds_enough_installed_descriptions_to_check_against():
    names = {name for name, _ in INSTALLED}
    assert len(names) > 100
    assert {'geometry_msgs/msg/TransformStamped', 'std_msgs/msg/Empty',
            'shape_msgs/msg/SolidPrimitive', 'rmw_dds_common/msg/NodeEntitiesInfo'} <= names


@pytest.mark.parametrize('type_name, installed', INSTALLED, ids=[n for n, _ in INSTALLED])
def test_description_and_hash_match_the_installed_json(type_name, installed):
    want_hash = installed['type_hashes'][0]['hash_string']
    ours = td.type_description(type_name)
    assert ours == _without_defaults(installed['type_description_msg'])
    assert td.rihs01(ours) == want_hash == td.installed_type_hash(type_name)
    assert td.type_hash(type_name) == want_hash


def test_tf_message_is_described_and_hashed_without_tf2_msgs():
    with pytest.raises(LookupError):
        get_package_share_directory('tf2_msgs')             # no wheel: nothing installed
    assert td.installed_type_hash(TF_MESSAGE) == ''
    desc = td.type_description(TF_MESSAGE)
    sequence_of_transforms = {'type_id': 145, 'capacity': 0, 'string_capacity': 0,
                              'nested_type_name': 'geometry_msgs/msg/TransformStamped'}
    assert desc['type_description'] == {'type_name': TF_MESSAGE, 'fields': [
        {'name': 'transforms', 'type': sequence_of_transforms}]}
    assert [d['type_name'] for d in desc['referenced_type_descriptions']] == TF_REFERENCES
    installed = dict(INSTALLED)['geometry_msgs/msg/TransformStamped']['type_description_msg']
    theirs = _without_defaults(installed)
    by_name = {d['type_name']: d for d in desc['referenced_type_descriptions']}
    for d in [theirs['type_description']] + theirs['referenced_type_descriptions']:
        assert by_name[d['type_name']] == d
    assert td.rihs01(desc) == td.type_hash(TF_MESSAGE) == ROSIDL_TF_MESSAGE_HASH


def test_recorded_tf_static_channel_carries_the_computed_hash():
    buf = io.BytesIO()
    rec = McapRecorder(buf, fsync=False)
    empty_tf = b'\x00\x01\x00\x00' + (0).to_bytes(4, 'little')
    rec.write(contract.TF_STATIC, TF_MESSAGE, None, empty_tf, 0)
    rec.write('/clock', 'rosgraph_msgs/msg/Clock', None, b'\x00\x01\x00\x00' + bytes(8), 0)
    rec.close()
    summary = make_reader(io.BytesIO(buf.getvalue()), validate_crcs=True).get_summary()
    hashes = {ch.topic: ch.metadata['topic_type_hash'] for ch in summary.channels.values()}
    assert hashes[contract.TF_STATIC] == td.rihs01(td.type_description(TF_MESSAGE))
    assert hashes[contract.TF_STATIC] == ROSIDL_TF_MESSAGE_HASH
    clock = dict(INSTALLED)['rosgraph_msgs/msg/Clock']['type_hashes'][0]['hash_string']
    assert hashes['/clock'] == clock


def test_an_unknown_type_has_no_hash_and_a_bad_line_is_refused():
    assert td.type_hash('no_such_msgs/msg/Nothing') == ''
    with pytest.raises(LookupError, match='cannot parse'):
        td.individual_description('pkg/msg/Bad', 'float64 x\n!!! not a field\n')
