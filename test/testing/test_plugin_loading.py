"""How pytest finds the fixtures: the pytest11 entry point of the colcon install, ``-p``, and
a conftest line, each in a fresh pytest process outside this repository's conftest."""

import importlib.metadata
import os
import subprocess
import sys

import pytest

USER_TEST = '''
from gear_dyn_ros.testing.domain import is_held

def test_uses_the_fixture(gear_dyn_domain):
    assert is_held(gear_dyn_domain.id)
    assert gear_dyn_domain.env()['ROS_DOMAIN_ID'] == str(gear_dyn_domain.id)
'''


def test_the_install_declares_the_entry_point():
    dist = importlib.metadata.distribution('gear_dyn_ros')
    eps = {ep.name: ep.value for ep in dist.entry_points if ep.group == 'pytest11'}
    assert eps == {'gear_dyn_ros.testing': 'gear_dyn_ros.testing'}
    assert '/install/gear_dyn_ros/' in str(dist.locate_file(''))


def run_user_pytest(tmp_path, *args, autoload=True, conftest=None):
    (tmp_path / 'test_user.py').write_text(USER_TEST)
    if conftest is not None:
        (tmp_path / 'conftest.py').write_text(conftest)
    env = dict(os.environ)
    env.pop('PYTEST_ADDOPTS', None)
    if not autoload:
        env['PYTEST_DISABLE_PLUGIN_AUTOLOAD'] = '1'
    return subprocess.run([sys.executable, '-m', 'pytest', '-q', '-p', 'no:cacheprovider',
                           '--rootdir', str(tmp_path), str(tmp_path), *args], cwd=tmp_path,
                          env=env, capture_output=True, text=True, timeout=300)


@pytest.mark.parametrize('args, autoload, conftest', [
    ((), True, None),                                           # installed: nothing to do
    (('-p', 'gear_dyn_ros.testing'), True, None),               # -p as well: no clash
    (('-p', 'gear_dyn_ros.testing'), False, None),              # autoload off: -p
    ((), False, "pytest_plugins = ['gear_dyn_ros.testing']\n"),  # or a conftest line
], ids=['entry-point', 'entry-point-and-p', 'p-only', 'conftest'])
def test_the_fixtures_load(tmp_path, args, autoload, conftest):
    res = run_user_pytest(tmp_path, *args, autoload=autoload, conftest=conftest)
    assert res.returncode == 0, res.stdout[-3000:] + res.stderr[-3000:]
    assert '1 passed' in res.stdout


def test_without_the_plugin_the_fixture_is_missing(tmp_path):
    res = run_user_pytest(tmp_path, autoload=False)
    assert res.returncode == 1 and "fixture 'gear_dyn_domain' not found" in res.stdout
