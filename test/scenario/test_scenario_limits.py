"""What one scenario may cost, and numbers as ROS parameter files write them.

A scenario comes from a parameter, so a small file must not be able to make the node crawl
(an update grid of 1 ns) or take gigabytes (random knots): the limits of scenario/build.py,
each refused with ``file:line``.  Evaluation is exact and cheap whatever the file: the
random terms interpolate without building an index array, and the jump times are sorted once.
"""

from __future__ import annotations

from hypothesis import given, settings, strategies as st
import numpy as np
import pytest

from gear_dyn_ros.scenario import build
from gear_dyn_ros.scenario.channel import unit_interp
from gear_dyn_ros.scenario.errors import ScenarioError
from gear_dyn_ros.scenario.format import Scenario


def _refused(text, line, match):
    with pytest.raises(ScenarioError, match=match) as err:
        Scenario.from_text(text, source='s.yaml')
    assert str(err.value).startswith(f's.yaml:{line}: '), err.value


def test_numbers_without_a_dot_are_numbers_as_in_parameter_files():
    s = Scenario.from_text('duration: 1e0\nupdate_interval: 1e-3\ntimeline:\n  omega_h:\n'
                           '    - {t: 0.1, ramp_to: 1.2, over: 1e-3}\n')
    assert s.duration == 1.0 and s.update_interval == 1e-3
    assert s.values_at(0.1 + 1e-3)['omega_h'] == pytest.approx(1.2)


@pytest.mark.parametrize('dt', ['1e-9', '1.0e-6', '9.99e-5'])
def test_an_update_grid_finer_than_the_floor_is_refused(dt):
    _refused(f'duration: 10\nupdate_interval: {dt}\n', 2, r'update_interval must be in '
             r'\[0.0001 s, duration\]')


def test_the_floor_itself_and_a_run_shorter_than_it_are_accepted():
    assert Scenario.from_text('duration: 10\nupdate_interval: 1e-4\n').update_interval == 1e-4
    short = Scenario.from_text('duration: 5e-5\n')               # default: one update
    assert short.update_interval == 5e-5


def test_random_knots_are_bounded_over_the_whole_scenario():
    rows = ''.join(f'    - {{t: 0, random: {{std: 0.01, correlation_time: 0.02, seed: {i}}}, '
                   'until: 5000}\n' for i in range(4))
    text = 'duration: 5000\ntimeline:\n  load_torque:\n' + rows
    # 250 002 knots each: three fit in 1 000 000, the fourth does not
    _refused(text, 7, 'with the other random entries more than 1000000')
    Scenario.from_text(text.rsplit('    - ', 1)[0])


def test_additive_terms_are_bounded():
    rows = ''.join(f'    - {{t: 0, sine: {{amplitude: 0.001, frequency: {1 + i % 40}}}}}\n'
                   for i in range(build.MAX_TERMS + 1))
    text = 'duration: 10\ntimeline:\n  load_torque:\n' + rows
    _refused(text, 4 + build.MAX_TERMS, f'more than {build.MAX_TERMS} sine and random')
    Scenario.from_text(text.rsplit('    - ', 1)[0])


@settings(max_examples=300, deadline=None)
@given(st.integers(1, 3000), st.lists(st.floats(0.0, 1.0), min_size=1, max_size=50),
       st.integers(0, 2 ** 32 - 1))
def test_random_terms_interpolate_exactly_as_numpy_does(n, fractions, seed):
    knots = np.random.default_rng(seed).standard_normal(n)
    x = np.concatenate([np.array(fractions) * (n - 1), np.arange(n, dtype=float)])
    assert np.array_equal(unit_interp(x, knots), np.interp(x, np.arange(n, dtype=float), knots))


SCRIPT = """\
duration: 20
update_interval: 0.01
timeline:
  omega_h:
    - {t: 0.5, set: 1.1}
    - {t: 1.0, ramp_to: 1.3, over: 2.0}
    - {t: 7.25, set: 0.9}
  load_torque:
    - {t: 0.3, sine: {amplitude: 1.0, frequency: 3.0}, until: 6.0}
    - {t: 2.0, random: {std: 0.5, correlation_time: 0.05}, until: 9.5}
  gear_fault_tooth:
    - {t: 4.0, set: 3}
    - {t: 4.0, set: 5}
"""


@settings(max_examples=200, deadline=None)
@given(st.floats(-1.0, 21.0), st.floats(0.0, 25.0))
def test_jumps_between_two_times_are_the_sorted_jumps_of_every_channel(t0, span):
    s = Scenario.from_text(SCRIPT)
    every = np.unique(np.concatenate([c.breaks() for c in s.channels.values()]))
    t1 = t0 + span
    assert np.array_equal(s.breaks_between(t0, t1), every[(every > t0) & (every < t1)])
