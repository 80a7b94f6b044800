"""The shipped Foxglove layout: current, installed, and pointing at fields that exist.

Every message path of the dashboard must start with a topic the node publishes and name a
field of that topic's message type, so a renamed topic or field fails here rather than as an
empty panel in front of a user.
"""

import json
import os
import re

from gear_dyn_ros import contract
from gear_dyn_ros.ros.encoders import cloud
from gear_dyn_ros.ros.foxglove import layout as foxglove_layout, spectrum as foxglove_spectrum
from gear_dyn_ros.ros.node.sim_node import message_class
from sim_harness import PREFIX, ROOT

NODE_TOPICS = {contract.resolve(t): ty for t, ty, _ in contract.TOPICS.values()}
NODE_TOPICS[contract.resolve(foxglove_spectrum.TOPIC)] = foxglove_spectrum.TYPE_NAME
NODE_TOPICS.update({contract.resolve(t): ty for t, ty, _ in contract.DERIVED_TOPICS.values()})


def _paths(tree):
    """Every string value of a 'value'/'xValuePath'/'serviceName'/'topicToRender' key."""
    if isinstance(tree, dict):
        for k, v in tree.items():
            if k in ('value', 'xValuePath', 'topicToRender', 'serviceName') and \
                    isinstance(v, str):
                yield k, v
            else:
                yield from _paths(v)
    elif isinstance(tree, list):
        for v in tree:
            yield from _paths(v)


def test_committed_file_is_what_the_module_builds():
    with open(ROOT / 'foxglove' / 'gear_dyn_nvh.json') as f:
        assert f.read() == foxglove_layout.to_json(foxglove_layout.build()), \
            'run: python -m gear_dyn_ros.ros.foxglove.layout'


def test_layout_is_installed():
    path = os.path.join(str(PREFIX), 'share', 'gear_dyn_ros', 'foxglove', 'gear_dyn_nvh.json')
    with open(path) as f:
        assert json.load(f) == json.loads(foxglove_layout.to_json(foxglove_layout.build()))


def test_every_path_names_a_published_topic_and_a_real_field():
    layout = json.loads(foxglove_layout.to_json(foxglove_layout.build()))
    checked = 0
    for key, path in _paths(layout['content']):
        if key == 'serviceName':
            assert path in (contract.resolve('~/start_recording'),
                            contract.resolve('~/stop_recording'))
            continue
        if path.startswith(foxglove_layout.EVENTS_SCRIPT_TOPIC):
            continue
        topic = next((t for t in sorted(NODE_TOPICS, key=len, reverse=True)
                      if path == t or path.startswith(t + '.')), None)
        assert topic is not None, f'{path}: not a topic of the node'
        cls = message_class(NODE_TOPICS[topic])
        for name in re.findall(r'\.([a-z_]+)', path[len(topic):]):
            fields = cls.get_fields_and_field_types()
            assert name in fields, f'{path}: no field {name} in {cls.__name__}'
            sub = fields[name].split('<')[-1].rstrip('>').split('[')[0]
            if '/' in sub:
                pkg, typ = sub.split('/')
                cls = message_class(f'{pkg}/msg/{typ}')
        checked += 1
    assert checked >= 8
    # the 3D panel's point clouds are node topics of type PointCloud2 with the colour field
    clouds = [topic for panel in _three_d(layout['content'])
              for topic in panel['topics']]
    assert clouds == [contract.resolve('~/poincare')]
    assert NODE_TOPICS[clouds[0]] == contract.POINTCLOUD2
    assert 't' in cloud.POINCARE_LAYOUT.names


def _three_d(tree):
    """Configs of every 3D panel (they name topics as keys, not 'value' paths)."""
    if isinstance(tree, dict):
        if 'topics' in tree and 'followTf' in tree:
            yield tree
        for v in tree.values():
            yield from _three_d(v)
    elif isinstance(tree, list):
        for v in tree:
            yield from _three_d(v)


def test_spectrum_slices_are_whole_rows():
    layout = foxglove_layout.to_json(foxglove_layout.build())
    n = foxglove_spectrum.N_FFT // 2 + 1
    slices = re.findall(r'spectrum\.data\[(\d+):(\d+)\]', layout)
    assert len(slices) == 8
    for lo, hi in slices:
        assert int(lo) % n == 0 and int(hi) - int(lo) == n - 1


def test_events_script_reads_every_rate_the_node_reports():
    script = foxglove_layout.build().user_scripts['gear_dyn_events'].source_code
    from gear_dyn_ros.model import KIND_NAMES
    for name in KIND_NAMES.values():
        assert f'num("{name}_per_s")' in script
