"""gear_dyn_ros.testing: a pytest plugin for testing a monitoring stack against the simulator.

Installed with the package, it registers itself with pytest (entry point ``pytest11``); where
entry points are not scanned, ``-p gear_dyn_ros.testing`` or ``pytest_plugins =
['gear_dyn_ros.testing']`` in a conftest.py loads it.  Fixtures:

* ``gear_dyn_domain``: a ROS_DOMAIN_ID claimed for the test (``.env()`` for your processes);
* ``gear_dyn_sim``: start the installed ``sim`` node in it, paused at t = 0; the handle sets
  parameters, steps the simulation (``advance_to(t)``), reports the ground truth and collects
  streams as numpy columns (``collect('daq', until=t)``), and stops the node;
* ``gear_dyn_replay``: replay a recording into the domain and collect what it published.

Docs: docs/howto/test-your-stack.md.  Importing this module costs nothing: rclpy is loaded
when a fixture is first used.
"""

from .plugin import gear_dyn_domain, gear_dyn_replay, gear_dyn_sim, TestDomain  # noqa: F401

__all__ = ['gear_dyn_domain', 'gear_dyn_replay', 'gear_dyn_sim', 'TestDomain']
