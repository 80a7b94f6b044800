"""package.xml against requirements.txt and the code: what `rosdep install` needs on a ROS
machine, and the pip step for what has no rosdep key.

The rosdep keys and ROS package names below were looked up in ros/rosdistro (master,
8468e88, 2026-08-22: rosdep/python.yaml and jazzy/distribution.yaml); a key not in these
sets must be looked up there before it goes into package.xml.
"""

import ast
from pathlib import Path
import re
import sys

import pytest

ROOT = Path(__file__).resolve().parents[2]
# rosdep/python.yaml keys this package uses, each present in that index.
ROSDEP_PYTHON_KEYS = {
    'python3-numpy', 'python3-numba', 'python3-yaml', 'python3-matplotlib',
    'mcap-ros2-support', 'python3-pytest', 'python3-pytest-xdist', 'python3-scipy',
    'python3-psutil', 'python3-hypothesis', 'python3-websockets', 'python3-rosbags-pip',
}
# Looked up and absent from the index (no key of any spelling): pip step.
NO_ROSDEP_KEY = {'mcap', 'zstandard', 'lz4', 'foxglove-sdk', 'dask', 'distributed'}
# ROS packages of jazzy/distribution.yaml this package depends on.
JAZZY_PACKAGES = {
    'rclpy', 'std_msgs', 'sensor_msgs', 'geometry_msgs', 'diagnostic_msgs', 'rosgraph_msgs',
    'rcl_interfaces', 'trajectory_msgs', 'std_srvs', 'builtin_interfaces',
    'ament_index_python', 'tf2_msgs', 'ros2launch', 'launch_xml', 'launch_ros',
    'ament_flake8', 'rosidl_parser',
}
# requirements.txt name -> the rosdep key that provides it on a ROS machine
KEY_OF = {'numpy': 'python3-numpy', 'numba': 'python3-numba', 'pyyaml': 'python3-yaml',
          'matplotlib': 'python3-matplotlib'}
# requirements.txt entries a ROS machine has as ROS itself (the ros-jazzy-* wheels stand in
# for the ROS install) or as the build tools it builds with.
ROS_ITSELF = {'ros-jazzy-rclpy': 'rclpy', 'ros-jazzy-common-interfaces': 'std_msgs'}
BUILD_TOOLS = {'colcon-common-extensions', 'catkin-pkg'}
# Third-party modules the package imports -> requirements.txt name or ROS package.
MODULE_SOURCE = {
    'numpy': 'numpy', 'numba': 'numba', 'mcap': 'mcap', 'yaml': 'pyyaml',
    'zstandard': 'zstandard', 'lz4': 'lz4', 'matplotlib': 'matplotlib',
    'foxglove': 'foxglove-sdk', 'distributed': 'distributed',
    'pytest': 'pytest',     # gear_dyn_ros.testing, loaded by pytest only (test_depend)
}
ROS_MODULES = {'rclpy', 'rcl_interfaces', 'rosgraph_msgs', 'std_msgs', 'std_srvs',
               'diagnostic_msgs', 'tf2_msgs', 'ament_index_python',
               'rosidl_parser'}


def requirements(name: str):
    """{normalised name: version pin} of a requirements file (no -r includes)."""
    out = {}
    for line in (ROOT / name).read_text().splitlines():
        line = line.split('#')[0].strip()
        if not line or line.startswith('-'):
            continue
        m = re.fullmatch(r'([A-Za-z0-9_.-]+)(\[[^\]]*\])?==(\S+)', line)
        assert m, f'{name}: unpinned or unparsed line {line!r}'
        out[m.group(1).lower().replace('_', '-')] = m.group(3)
    return out


@pytest.fixture(scope='module')
def package():
    from catkin_pkg.package import parse_package
    pkg = parse_package(str(ROOT / 'package.xml'))
    pkg.validate()
    return pkg


def test_every_runtime_requirement_has_a_key_or_the_pip_step(package):
    runtime = requirements('requirements.txt')
    pip_step = requirements('requirements-ros.txt')
    exec_keys = {d.name for d in package.exec_depends}
    for name, pin in runtime.items():
        if name in KEY_OF:
            assert KEY_OF[name] in exec_keys, name
        elif name in NO_ROSDEP_KEY:
            assert pip_step.get(name) == pin, f'{name}=={pin} missing from the pip step'
        elif name in ROS_ITSELF:
            assert ROS_ITSELF[name] in exec_keys, name
        else:
            assert name in BUILD_TOOLS, f'{name}: no rosdep key, pip step or reason'
    # the pip step holds nothing else
    assert set(pip_step) == NO_ROSDEP_KEY


def test_every_key_exists_in_the_rosdistro_index(package):
    for dep in package.exec_depends + package.test_depends + package.build_depends:
        assert dep.name in ROSDEP_PYTHON_KEYS | JAZZY_PACKAGES, (
            f'{dep.name}: not a key checked against ros/rosdistro')
    assert not {d.name for d in package.exec_depends} & {'python3-mcap-pip'}


def test_every_import_of_the_package_is_declared(package):
    """A new third-party import must be added to the tables above (and so to package.xml or
    the pip step)."""
    runtime = requirements('requirements.txt')
    exec_keys = {d.name for d in package.exec_depends}
    test_keys = {d.name for d in package.test_depends}
    std = set(sys.stdlib_module_names)
    for path in (ROOT / 'gear_dyn_ros').rglob('*.py'):
        for node in ast.walk(ast.parse(path.read_text())):
            if isinstance(node, ast.Import):
                names = [a.name for a in node.names]
            elif isinstance(node, ast.ImportFrom) and node.level == 0 and node.module:
                names = [node.module]
            else:
                continue
            for top in {n.split('.')[0] for n in names} - std - {'gear_dyn_ros'}:
                where = f'{path.relative_to(ROOT)} imports {top}'
                if top in ROS_MODULES:
                    assert top in exec_keys, where
                elif top == 'pytest':
                    assert 'python3-pytest' in test_keys, where
                else:
                    assert top in MODULE_SOURCE, f'{where}: not in MODULE_SOURCE'
                    assert MODULE_SOURCE[top] in runtime, where


def test_the_readme_documents_the_pip_step():
    text = (ROOT / 'README.md').read_text()
    section = text[text.index('## On a machine with ROS 2 Jazzy installed'):]
    section = section[:section.index('\n## ', 3)]
    assert 'rosdep install' in section and 'requirements-ros.txt' in section
    assert 'PIP_BREAK_SYSTEM_PACKAGES=1' in section
    for name in NO_ROSDEP_KEY:
        assert f'`{name}`' in section, name
