"""Packaging checks: package.xml, the colcon install layout, ament index and lint."""

import importlib
import importlib.metadata
import os
from pathlib import Path
import subprocess
import sys

import pytest

ROOT = Path(__file__).resolve().parents[1]
PKG = 'gear_dyn_ros'
# The colcon install prefix of this package (./run builds into install/ of the checkout).
PREFIX = Path(os.environ.get('GEAR_DYN_ROS_PREFIX', ROOT / 'install' / PKG)).resolve()

EXECUTABLES = {
    'sim': 'gear_dyn_ros.cli.sim:main',
    'replay': 'gear_dyn_ros.cli.replay:main',
    'recover': 'gear_dyn_ros.cli.recover:main',
    'analyze': 'gear_dyn_ros.cli.analyze:main',
    'bifurcation': 'gear_dyn_ros.cli.bifurcation:main',
    'atlas': 'gear_dyn_ros.cli.atlas:main',
    'reproduce': 'gear_dyn_ros.cli.reproduce:main',
    'describe': 'gear_dyn_ros.cli.describe:main',
    'scenario': 'gear_dyn_ros.cli.scenario:main',
}

ROS_DEPS = [
    'rclpy', 'std_msgs', 'sensor_msgs', 'geometry_msgs', 'diagnostic_msgs',
    'rosgraph_msgs', 'rcl_interfaces',
]
# Python libraries, declared under rosdep keys such as python3-numpy / python3-mcap-pip.
PY_DEPS = ['numpy', 'numba', 'mcap']


@pytest.fixture(scope='module')
def package():
    from catkin_pkg.package import parse_package
    pkg = parse_package(str(ROOT / 'package.xml'))
    pkg.validate()
    return pkg


def test_package_xml_metadata(package):
    assert package.name == PKG
    assert package.package_format == 3
    assert package.version == '0.1.0'
    assert [str(lic) for lic in package.licenses] == ['Apache-2.0']
    assert package.get_build_type() == 'ament_python'


@pytest.mark.parametrize('dep', ROS_DEPS)
def test_package_xml_declares_ros_dep(package, dep):
    names = {d.name for d in package.exec_depends}
    assert dep in names


@pytest.mark.parametrize('lib', PY_DEPS)
def test_package_xml_declares_python_dep(package, lib):
    keys = [d.name for d in package.exec_depends]
    assert any(lib in key.split('-') for key in keys), (lib, keys)


@pytest.mark.parametrize('exe', sorted(EXECUTABLES))
def test_installed_executable(exe):
    path = PREFIX / 'lib' / PKG / exe
    assert path.is_file(), f'{path} missing: run ./run test (it colcon-builds first)'
    assert os.access(path, os.X_OK)


@pytest.mark.parametrize('rel', [
    f'share/ament_index/resource_index/packages/{PKG}',
    f'share/{PKG}/package.xml',
    f'share/{PKG}/config/gear_params.yaml',
])
def test_installed_data_file(rel):
    assert (PREFIX / rel).is_file(), PREFIX / rel


def test_tests_import_the_installed_package():
    import gear_dyn_ros
    module_file = Path(gear_dyn_ros.__file__).resolve()
    assert PREFIX in module_file.parents, (
        f'gear_dyn_ros imported from {module_file}, not from the colcon install {PREFIX}')


def test_ament_index_finds_package():
    from ament_index_python.packages import get_package_share_directory
    share = Path(get_package_share_directory(PKG)).resolve()
    assert share == PREFIX / 'share' / PKG
    # The ROS 2 wheels' own index (venv share/) must be on AMENT_PREFIX_PATH too.
    assert Path(get_package_share_directory('std_msgs'), 'package.xml').is_file()


def test_console_scripts_metadata():
    dist = importlib.metadata.distribution(PKG)
    scripts = {ep.name: ep.value for ep in dist.entry_points if ep.group == 'console_scripts'}
    assert scripts == EXECUTABLES


@pytest.mark.parametrize('exe', sorted(EXECUTABLES))
def test_entry_point_target_exists(exe):
    module_name, func = EXECUTABLES[exe].split(':')
    source = ROOT.joinpath(*module_name.split('.')).with_suffix('.py')
    if not source.is_file():
        pytest.skip(f'{source.relative_to(ROOT)} not written yet')
    module = importlib.import_module(module_name)
    assert callable(getattr(module, func, None)), EXECUTABLES[exe]


def test_flake8():
    pytest.importorskip('flake8')
    targets = [d for d in ('setup.py', PKG, 'test', 'bench') if (ROOT / d).exists()]
    result = subprocess.run(
        [sys.executable, '-m', 'flake8', '--config', str(ROOT / '.flake8'), *targets],
        cwd=ROOT, capture_output=True, text=True)
    assert result.returncode == 0, 'flake8 found problems:\n' + result.stdout + result.stderr
