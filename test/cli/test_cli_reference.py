"""docs/cli.md is the executables' own --help, current; the list matches setup.py."""

import importlib
import importlib.metadata
import os
from pathlib import Path
import subprocess
import sys

import pytest

from gear_dyn_ros.cli import reference

ROOT = Path(__file__).resolve().parents[2]


def _console_scripts():
    dist = importlib.metadata.distribution('gear_dyn_ros')
    return {ep.name: ep.value for ep in dist.entry_points if ep.group == 'console_scripts'}


def test_cli_reference_is_generated_from_the_parsers():
    committed = (ROOT / 'docs' / 'cli.md').read_text(encoding='utf-8')
    assert committed == reference.markdown(), \
        'regenerate: python -m gear_dyn_ros.cli.reference > docs/cli.md'
    for name in reference.EXECUTABLES:
        assert f'## `{name}`' in committed and f'usage: {name} ' in committed


def test_every_executable_is_in_the_reference_or_named_as_left_out():
    scripts = _console_scripts()
    assert set(reference.EXECUTABLES) | set(reference.NOT_IN_REFERENCE) == set(scripts)
    assert not set(reference.EXECUTABLES) & set(reference.NOT_IN_REFERENCE)
    for name in reference.EXECUTABLES:
        # one module per executable in cli/, with a small main() and a build_parser()
        assert scripts[name] == f'gear_dyn_ros.cli.{name}:main'
        module = importlib.import_module(f'gear_dyn_ros.cli.{name}')
        assert callable(module.main)
        assert module.build_parser().prog == name


def test_building_the_parsers_starts_nothing():
    """The reference builds every parser without ROS, Dask or matplotlib."""
    code = ('import sys\n'
            'from gear_dyn_ros.cli import reference\n'
            'text = reference.markdown()\n'
            'heavy = sorted(m for m in ("rclpy", "distributed", "matplotlib") '
            'if m in sys.modules)\n'
            'print(len(text), heavy)\n')
    out = subprocess.run([sys.executable, '-c', code], capture_output=True, text=True,
                         timeout=300)
    assert out.returncode == 0, out.stderr
    size, heavy = out.stdout.split(' ', 1)
    assert int(size) > 1000 and heavy.strip() == '[]'


@pytest.mark.parametrize('name', reference.EXECUTABLES)
def test_python_m_runs_the_same_parser(name):
    # argparse takes the terminal's width less 2 columns
    env = dict(os.environ, COLUMNS=str(reference.HELP_WIDTH + 2))
    out = subprocess.run([sys.executable, '-m', f'gear_dyn_ros.cli.{name}', '--help'],
                         capture_output=True, text=True, timeout=300, env=env)
    assert out.returncode == 0, out.stderr
    assert out.stdout == reference.build_parser(name).format_help()
