"""``docs/reference/topics.md``, generated from ``gear_dyn_ros/contract`` (never edited by hand).

    python -m gear_dyn_ros.cli.topic_table > docs/reference/topics.md

The contract is the one definition of every topic, QoS, field layout, event code and metadata
record; a test compares the committed file with this output, so the reference cannot drift
from what the node sends and the readers expect.  Only the one-line summaries below are
written here, because the contract holds data, not prose; a test checks that every topic of
the contract has one.
"""

from __future__ import annotations

import sys
from typing import Dict, Iterable, List, Sequence, Tuple

from .. import contract
from ..ros.encoders.cloud import CloudLayout
from ..ros.node.publishing import daq_config, daq_fields
from ..ros.settings import NodeSettings

SUMMARIES: Dict[str, str] = {
    'samples': 'the lossless full-rate block, one cloud per integration chunk; bit for bit a '
               'direct `Simulator(sample_rate)` run',
    'poincare': 'the chunk\'s Poincaré section points (φ = 0 mod 2π)',
    'events': 'the chunk\'s contact events and one tacho pulse per revolution of each shaft',
    'daq': 'the anti-aliased virtual DAQ at `daq_rate`: every channel of one synchronous '
           'acquisition in one record per sample; the accelerometers read the housing '
           '(the support forces through the modal transfer path) with their noise floor',
    'mesh_state': 'at `live_rate`, anti-alias decimated: name `mesh`, position δ [m], '
                  'velocity δ̇ [m/s], effort F_n [N]',
    'mesh_force': 'at `live_rate`: the mesh force on the gear [N], frame `gear_pair`',
    'pinion_accel': 'at `live_rate`: linear acceleration of the pinion body on its bearing '
                    '[m/s²], low-passed (slow trends; the housing accelerometers are the `daq` '
                    'channels); orientation and angular velocity unknown (covariance[0] = -1)',
    'gear_accel': 'at `live_rate`: linear acceleration of the gear body on its bearing [m/s²], '
                  'low-passed (slow trends; the housing accelerometers are the `daq` channels); '
                  'orientation and angular velocity unknown (covariance[0] = -1)',
    'joint_states': 'at `live_rate`, exact (not filtered): shafts `pinion`, `gear`, angle '
                    'φ_total / z [rad] (unwrapped) and speed [rad/s]',
    'clock': 'simulation time at `clock_rate`, for `use_sim_time:=true` consumers',
    'diagnostics': 'once per wall second: timing, dynamics (regime, event rates by kind, load), '
                   'recording, message totals, ground truth (active faults, scenario step)',
    'spectrum': 'the housing-acceleration spectrum as rows of a Float64MultiArray, 4 per '
                'simulated second (derived data: recorded with `all` or by name)',
    'vibration_levels': 'per housing accelerometer and `levels_window`: `<sensor>/<level>` '
                        'names with values in `position` (RMS acceleration, 10-1000 Hz RMS '
                        'velocity, peak, crest factor, kurtosis, envelope RMS; derived data)',
    'tf_static': '`gear_pair` → `pinion_bearing`, `gear_bearing` (latched; to recordings and '
                 'Foxglove always, to DDS when tf2_msgs is installed)',
    'parameter_events': 'every parameter change, the node\'s own and a scenario\'s (rcl)',
}

LAYOUTS: Sequence[Tuple[str, str]] = (
    ('samples', 'BLOCK_FIELDS'), ('poincare', 'POINCARE_FIELDS'),
    ('events', 'EVENT_FIELDS'), ('daq', 'daq_fields(...)'),
)

NUMPY_TYPES = {'f8': 'float64', 'f4': 'float32', 'u1': 'uint8', 'u4': 'uint32', 'i4': 'int32'}


def all_topics() -> Dict[str, Tuple[str, str, Tuple[str, str, int]]]:
    """Every stream of the node by its record_topics key: the per-chunk and live topics, the
    derived ones, /tf_static and /parameter_events."""
    out = dict(contract.TOPICS)
    out.update(contract.DERIVED_TOPICS)
    out['tf_static'] = (contract.TF_STATIC, contract.TF_MESSAGE_TYPE, contract.TF_STATIC_QOS)
    from rclpy.qos import qos_profile_parameter_events as rcl_qos     # published by rcl
    out['parameter_events'] = (contract.PARAMETER_EVENTS, contract.PARAMETER_EVENT_TYPE,
                               (rcl_qos.reliability.name.lower(), rcl_qos.durability.name.lower(),
                                rcl_qos.depth))
    return out


def _fields() -> Dict[str, Iterable[contract.Field]]:
    channels = daq_fields(daq_config(NodeSettings()))
    return {'samples': contract.BLOCK_FIELDS, 'poincare': contract.POINCARE_FIELDS,
            'events': contract.EVENT_FIELDS, 'daq': contract.daq_fields(channels)}


def _topic_rows() -> List[str]:
    rows = ['| key | topic | type | QoS (reliability, durability, depth) | content |',
            '|---|---|---|---|---|']
    for key, (topic, kind, qos) in all_topics().items():
        name = contract.resolve(topic)
        qos_text = f'{qos[0]}, {qos[1]}, {qos[2]}'
        rows.append(f'| `{key}` | `{name}` | `{kind}` | {qos_text} | {SUMMARIES[key]} |')
    return rows


def _layout_rows() -> List[str]:
    lines: List[str] = []
    fields = _fields()
    for key, source in LAYOUTS:
        lines += [f'### `{contract.resolve(contract.TOPICS[key][0])}` '
                  f'(`contract.{source}`)', '',
                  '| offset | field | type | unit |', '|---|---|---|---|']
        layout = CloudLayout(tuple(fields[key]))      # the offsets the encoder writes
        for name, np_type, offset in zip(layout.names, layout.kinds, layout.offsets):
            unit = layout.units[name] or '-'
            lines.append(f'| {offset} | `{name}` | {NUMPY_TYPES[np_type]} | {unit} |')
        lines += ['', f'point_step: {layout.point_step} bytes.', '']
    return lines


def _codes() -> List[str]:
    lines = ['| code | kind |', '|---|---|']
    lines += [f'| {code} | `{name}` |' for code, name in sorted(contract.KIND_NAMES.items())]
    lines += ['', '| channel | name |', '|---|---|']
    lines += [f'| {i} | `{name}` |' for i, name in enumerate(contract.CHANNEL_NAMES)]
    return lines


def markdown() -> str:
    lines: List[str] = [
        '# Topics, message layouts and codes', '',
        'Generated by `python -m gear_dyn_ros.cli.topic_table` from `gear_dyn_ros/contract/`; '
        'do not edit.',
        f'Names are those of node `{contract.NODE_NAME}` in the root namespace (`~/x` is '
        '`/<namespace>/<node_name>/x`). Every stamp is simulation time; units are SI. '
        'Every batched topic sends one message per integration chunk, empty ones included, '
        'all stamped with the chunk\'s start time, so stamp sequences are complete and '
        'ExactTime synchronisation works.', '',
        '## Topics', '',
        f'Every publisher is reliable (REP 2003: reliable and best-effort subscribers both '
        f'match); history depths hold {contract.HISTORY_S:g} s of the topic at the highest '
        'rate the parameters allow. `qos_overrides.<topic>.publisher.*` parameters change '
        'them at start-up.', '']
    lines += _topic_rows()
    lines += ['', '## `record_topics` presets', '',
              'A list of keys above, or one of these names:', '',
              '| preset | keys |', '|---|---|']
    for name, keys in contract.RECORD_PRESETS.items():
        lines.append(f'| `{name}` | ' + ', '.join(f'`{k}`' for k in keys) + ' |')
    lines += ['', '## PointCloud2 layouts', '',
              'One point per sample, event or section point; fields naturally aligned, '
              '`point_step` padded to the widest field, little-endian, height 1. The DAQ '
              'channels are those of the node\'s default settings.', '']
    lines += _layout_rows()
    lines += ['## Event kinds and channels (`~/events`)', '',
              'The uint8 `kind` and `channel` fields. A tacho pulse has channel 0, `velocity` = '
              'shaft speed [rad/s] and `position` = shaft angle 2πk [rad] at revolution k.', '']
    lines += _codes()
    lines += ['', '## Metadata records of a recording', '',
              '| record | holds |', '|---|---|',
              f'| `{contract.PARAMETERS_RECORD}` | the full parameter set (JSON values) |',
              f'| `{contract.RECORDING_RECORD}` | who recorded, when, how |',
              f'| `{contract.GROUND_TRUTH_RECORD}` | scenario text and fault values |', '']
    return '\n'.join(lines)


def main() -> None:
    sys.stdout.write(markdown())


if __name__ == '__main__':
    main()
