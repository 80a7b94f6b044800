"""launch/gear_dyn.launch.xml: well-formed, installed, and every argument lands on something
the node declares (``launch`` itself has no wheel, so it cannot run here).

The last test gives the installed node the command line launch_ros would build from the
file's defaults (jazzy ``launch_ros/actions/node.py``: the ``<param name value type>``
entries in a temporary parameter file under the node's fully specified name, the ``from``
file with ``--params-file``, ``name``/``namespace`` as remaps) and reads the values back.
"""

import importlib.metadata
import os
from pathlib import Path
import re
import xml.etree.ElementTree as ET

from gear_dyn_ros.model import GearParams
from gear_dyn_ros.model import spec as model_spec
from gear_dyn_ros.ros.settings import FoxgloveParameters, NodeSettings, RecordingSettings
import pytest
import yaml

ROOT = Path(__file__).resolve().parents[2]
SOURCE = ROOT / 'launch' / 'gear_dyn.launch.xml'
PREFIX = Path(os.environ.get('GEAR_DYN_ROS_PREFIX', ROOT / 'install' / 'gear_dyn_ros'))
ARGS = {'params_file', 'scenario', 'record_path', 'record_topics', 'foxglove_port',
        'namespace', 'node_name', 'use_sim_time'}
SETTINGS = (GearParams, NodeSettings, RecordingSettings, FoxgloveParameters)
DECLARED = {name: default for cls in SETTINGS
            for name, default in model_spec.defaults(cls).items()}
DECLARED['use_sim_time'] = False            # rclpy declares it on every node
KIND = {'str': str, 'int': int, 'float': float, 'bool': bool}
VAR = re.compile(r'\$\(var (\w+)\)')


@pytest.fixture(scope='module')
def launch():
    return ET.parse(SOURCE).getroot()          # well-formed, or this raises


def test_arguments_are_the_documented_ones(launch):
    assert launch.tag == 'launch'
    args = {a.get('name'): a for a in launch.findall('arg')}
    assert set(args) == ARGS
    for name, arg in args.items():
        assert arg.get('default') is not None and arg.get('description'), name


def test_every_argument_maps_onto_a_parameter_or_a_ros_argument(launch):
    args = {a.get('name') for a in launch.findall('arg')}
    (node,) = launch.findall('node')
    scripts = {ep.name for ep in importlib.metadata.distribution('gear_dyn_ros').entry_points
               if ep.group == 'console_scripts'}
    assert node.get('pkg') == 'gear_dyn_ros' and node.get('exec') in scripts
    used = {}
    # ROS arguments: the node's name and namespace (remaps), the parameter file
    used[VAR.fullmatch(node.get('name')).group(1)] = '__node'
    used[VAR.fullmatch(node.get('namespace')).group(1)] = '__ns'
    for param in node.findall('param'):
        if param.get('from') is not None:
            used[VAR.fullmatch(param.get('from')).group(1)] = '--params-file'
            continue
        name, value, kind = param.get('name'), param.get('value'), param.get('type')
        assert name in DECLARED, f'{name} is not a parameter of the node'
        assert isinstance(DECLARED[name], KIND[kind]) and not (
            kind == 'int' and isinstance(DECLARED[name], bool)), (name, kind)
        used[VAR.fullmatch(value).group(1)] = name
    assert set(used) == args, (set(used) ^ args)
    assert set(VAR.findall(SOURCE.read_text())) <= args


def test_defaults_pass_the_nodes_own_validation(launch):
    args = {a.get('name'): a.get('default') for a in launch.findall('arg')}
    (node,) = launch.findall('node')
    values = typed_parameters(node, args)
    NodeSettings().with_changes(**{k: v for k, v in values.items() if k == 'scenario'})
    RecordingSettings().with_changes(record_path=values['record_path'],
                                     record_topics=values['record_topics'])
    FoxgloveParameters().with_changes(foxglove_port=values['foxglove_port'])
    assert Path(substitute(args['params_file'], args)).is_file()


def test_installed_into_share():
    installed = PREFIX / 'share' / 'gear_dyn_ros' / 'launch' / 'gear_dyn.launch.xml'
    assert installed.read_bytes() == SOURCE.read_bytes()


def substitute(text: str, args) -> str:
    text = VAR.sub(lambda m: args[m.group(1)], text)
    return text.replace('$(find-pkg-share gear_dyn_ros)', str(PREFIX / 'share' / 'gear_dyn_ros'))


def typed_parameters(node, args):
    """The <param name value type> entries as launch types them (type attribute: coerce)."""
    out = {}
    for param in node.findall('param'):
        if param.get('name') is None:
            continue
        text = substitute(param.get('value'), args)
        kind = param.get('type')
        out[param.get('name')] = (text if kind == 'str' else int(text) if kind == 'int'
                                  else yaml.safe_load(text))
    return out


def test_the_node_takes_what_launch_passes(launch, gear_dyn_sim, tmp_path):
    args = {a.get('name'): a.get('default') for a in launch.findall('arg')}
    args.update(namespace='rig1', node_name='gd2', record_topics='compact')
    (node,) = launch.findall('node')
    values = typed_parameters(node, args)
    fqn = '/rig1/gd2'
    params = tmp_path / 'launch_params.yaml'
    params.write_text(yaml.dump({fqn: {'ros__parameters': values}}))
    (file_param,) = [p for p in node.findall('param') if p.get('from')]
    sim = gear_dyn_sim(namespace=args['namespace'], name=args['node_name'],
                       params_file=substitute(file_param.get('from'), args),
                       ros_args=['--params-file', str(params)])
    assert sim.fqn == fqn
    got = sim.get(*values)
    assert got == values
    assert sim.stop() == 0
