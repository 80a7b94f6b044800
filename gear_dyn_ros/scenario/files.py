"""Where scenario files are found: a path as given, or a name from the shipped examples.

No ROS import: the node (``-p scenario:=run_up.yaml``) and the offline tools (``analyze
--scenario``) resolve names the same way.
"""

from __future__ import annotations

import os

PACKAGE = 'gear_dyn_ros'


def scenarios_dir() -> str:
    """The installed share/gear_dyn_ros/config/scenarios, else the source copy."""
    try:
        from ament_index_python.packages import get_package_share_directory
        path = os.path.join(get_package_share_directory(PACKAGE), 'config', 'scenarios')
        if os.path.isdir(path):
            return path
    except Exception:  # noqa: BLE001 - not installed through colcon: the source tree
        pass
    source_root = os.path.dirname(os.path.dirname(os.path.dirname(os.path.abspath(__file__))))
    return os.path.join(source_root, 'config', 'scenarios')


def shipped() -> list:
    """File names of the shipped scenarios."""
    try:
        return sorted(n for n in os.listdir(scenarios_dir()) if n.endswith('.yaml'))
    except OSError:
        return []


def resolve(value: str) -> str:
    """A path as given if it exists (or names a folder); a bare name ('run_up.yaml',
    'run_up') from the shipped scenarios; else the value unchanged (loading then names it)."""
    if os.path.exists(value) or os.sep in value:
        return value
    for name in (value, value + '.yaml'):
        candidate = os.path.join(scenarios_dir(), name)
        if os.path.isfile(candidate):
            return candidate
    return value
