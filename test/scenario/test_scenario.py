"""Scenario files: schedules with known values, seeded randomness, and errors naming the line."""

import math
import os
import textwrap

import numpy as np
import pytest

from gear_dyn_ros.model import f_m_from_torque, GearParams
from gear_dyn_ros.scenario.build import RESERVED_FAULTS
from gear_dyn_ros.scenario.errors import ScenarioError
from gear_dyn_ros.scenario.format import Scenario

EXAMPLES = os.path.join(os.path.dirname(__file__), '..', '..', 'config', 'scenarios')

FULL = """\
name: everything
duration: 7200.0
update_interval: 0.5
seed: 11
initial:
  omega_h: 0.5
  load_torque: 35.7
timeline:
  omega_h:
    - {t: 10.0, ramp_to: 1.5, over: 20.0}
    - {t: 40.0, set: 1.0}
  load_torque:
    - {t: 100.0, sine: {amplitude: 2.0, frequency: 0.25, phase: 0.5}, until: 200.0}
    - {t: 300.0, random: {std: 1.5, correlation_time: 0.5}, until: 1300.0}
  half_backlash:
    - {t: 0.0, rate_per_hour: 1.0e-6}
  pinion_fault_tooth:
    - {t: 60.0, set: 5}
"""


def _scenario(text=FULL, **kw):
    return Scenario.from_text(textwrap.dedent(text), **kw)


def test_examples_load_with_their_documented_values():
    run_up = Scenario.load(os.path.join(EXAMPLES, 'run_up.yaml'))
    assert run_up.values_at(0.0) == {'omega_h': 0.2}
    assert run_up.values_at(0.2) == {'omega_h': 0.2}
    assert run_up.values_at(2.2)['omega_h'] == pytest.approx(1.25, rel=1e-12)
    assert run_up.values_at(4.2) == {'omega_h': 2.3}
    assert run_up.values_at(4.4) == {'omega_h': 2.3}
    crack = Scenario.load(os.path.join(EXAMPLES, 'crack_growth.yaml'))
    assert crack.reserved == ()                   # the fault parameters are the model's now
    assert crack.start_params().pinion_fault_tooth == 3
    assert crack.values_at(5.5) == {'omega_h': 1.0, 'pinion_fault_tooth': 3,
                                    'pinion_fault_severity': pytest.approx(0.25)}
    assert crack.values_at(10.5)['pinion_fault_severity'] == pytest.approx(0.5)


def test_steps_ramps_rates_and_sines_give_their_values():
    s = _scenario()
    v = s.values_at
    assert v(5.0)['omega_h'] == 0.5
    assert v(20.0)['omega_h'] == pytest.approx(1.0)
    assert v(39.9)['omega_h'] == 1.5
    assert v(40.0)['omega_h'] == 1.0                           # right-continuous step
    k = f_m_from_torque(GearParams(), 1.0)
    assert v(0.0)['f_m'] == pytest.approx(0.1, rel=1e-12)     # 35.7 N m = the default f_m
    t = 150.0
    expected = (35.7 + 2.0 * math.sin(2 * math.pi * 0.25 * (t - 100.0) + 0.5)) * k
    assert v(t)['f_m'] == pytest.approx(expected, rel=1e-12)
    assert v(200.0)['f_m'] == pytest.approx(0.1, rel=1e-12)   # sine over
    assert v(3600.0)['half_backlash'] == pytest.approx(41e-6, rel=1e-12)   # 1 um per hour
    assert v(59.0)['pinion_fault_tooth'] == 0 and v(60.0)['pinion_fault_tooth'] == 5
    assert isinstance(v(60.0)['pinion_fault_tooth'], int)
    times = np.linspace(0.0, 7200.0, 1001)
    sched = s.schedule(times)
    for name in s.names:
        assert np.array_equal(sched[name], [v(x)[name] for x in times]), name


def test_random_load_is_seeded_and_has_its_statistics():
    a, b = _scenario(), _scenario()
    t = np.arange(300.0, 1300.0, 0.05)
    fa, fb = a.schedule(t)['f_m'], b.schedule(t)['f_m']
    assert fa.tobytes() == fb.tobytes()
    other = _scenario(FULL.replace('seed: 11', 'seed: 12')).schedule(t)['f_m']
    assert not np.array_equal(fa, other)
    k = f_m_from_torque(GearParams(), 1.0)
    knots = a.schedule(np.arange(300.0, 1300.0, 0.5))['f_m'] / k - 35.7
    assert np.std(knots) == pytest.approx(1.5, rel=0.05)
    assert np.max(np.abs(knots)) <= 4.5 + 1e-9                  # clipped at 3 std
    assert abs(np.mean(knots)) < 0.1


def test_changes_between_gives_jumps_at_their_time_and_ramps_at_the_boundary():
    s = _scenario()
    changes = s.changes_between(39.7, 40.2)
    assert changes[0][0] == 40.0 and changes[0][1]['omega_h'] == 1.0
    assert changes[-1][0] == 40.2 and 'omega_h' not in changes[-1][1]
    assert 'half_backlash' in changes[-1][1]                     # wear moves continuously
    assert s.changes_between(10.0, 10.5)[-1] == (10.5, {'omega_h': pytest.approx(0.525),
                                                        'half_backlash': pytest.approx(
                                                            40e-6 + 10.5e-6 / 3600)})
    steady = _scenario('duration: 10\ninitial: {omega_h: 1.0}\n')
    assert steady.changes_between(0.0, 5.0) == []
    with pytest.raises(ValueError):
        s.changes_between(2.0, 2.0)


FAULT_NAMES = {f'{body}_{what}' for body in ('pinion', 'gear')
               for what in ('fault_tooth', 'fault_severity', 'pitting_tooth', 'pitting_amplitude',
                            'pitting_width', 'runout', 'runout_phase')}


def test_fault_names_are_live_model_parameters_now():
    from gear_dyn_ros.model.params import FAULTS, LIVE, SPECS
    assert RESERVED_FAULTS == {}                    # nothing is reserved any more
    assert set(FAULTS) == FAULT_NAMES and FAULT_NAMES <= set(LIVE)
    assert (SPECS['pinion_fault_tooth'].hi, SPECS['gear_fault_tooth'].hi) == (7, 40)
    s = _scenario('duration: 2\ninitial: {gear_fault_tooth: 40}\ntimeline:\n'
                  '  gear_fault_severity:\n    - {t: 1.0, ramp_to: 0.5, over: 1.0}\n')
    assert s.reserved == ()
    assert s.values_at(1.5)['gear_fault_severity'] == pytest.approx(0.25)
    assert s.start_params().gear_fault_tooth == 40
    with pytest.raises(ScenarioError, match='gear_fault_tooth: 41 outside'):
        _scenario('duration: 2\ninitial: {gear_fault_tooth: 41}\n')


BAD = [
    ('unknown parameter', 'duration: 1\ntimeline:\n  omega_h: []\n  omega_x:\n'
     '    - {t: 0.0, set: 1.0}\n', 4, "unknown parameter 'omega_x'"),
    ('times go back', 'duration: 5\ntimeline:\n  omega_h:\n    - {t: 2.0, set: 1.0}\n'
     '    - {t: 1.0, set: 1.2}\n', 5, 'times must not decrease'),
    ('out of range', 'duration: 5\ntimeline:\n  omega_h:\n    - {t: 1.0, ramp_to: 25.0,'
     ' over: 1.0}\n', 4, r'omega_h: 25 outside \[0.01, 20\]'),
    ('inside a ramp', 'duration: 5\ntimeline:\n  omega_h:\n    - {t: 1.0, ramp_to: 2.0, '
     'over: 2.0}\n    - {t: 2.0, set: 1.0}\n', 5, 'inside the ramp'),
    ('structural', 'duration: 5\ninitial:\n  pinion_mass: 2.0\n', 3, 'structural'),
    ('sine envelope', 'duration: 5\ninitial: {epsilon: 0.9}\ntimeline:\n  epsilon:\n'
     '    - {t: 1.0, sine: {amplitude: 0.2, frequency: 1.0}}\n', 5, r'0.9 \+- 0.2'),
    ('random envelope', 'duration: 5\ntimeline:\n  zeta:\n'
     '    - {t: 0, random: {std: 0.1, correlation_time: 0.1}}\n', 4, 'outside'),
    ('fault tooth', 'duration: 5\ninitial:\n  zeta: 0.1\n  pinion_fault_tooth: 8\n', 4,
     r'outside \[0, 7\]'),
    ('int ramp', 'duration: 5\ntimeline:\n  gear_fault_tooth:\n'
     '    - {t: 0, ramp_to: 3, over: 1}\n', 4, 'only "set"'),
    ('unknown key', 'duration: 5\ntimeline:\n  omega_h:\n    - {t: 0, set: 1.0, slope: 2}\n',
     4, "unknown entry key 'slope'"),
    ('two kinds', 'duration: 5\ntimeline:\n  omega_h:\n    - {t: 0, set: 1.0, ramp_to: 2}\n',
     4, 'exactly one'),
    ('top key', 'duration: 5\ntimline: {}\n', 2, "unknown key 'timline'"),
    ('no duration', 'name: x\ntimeline: {}\n', 1, "missing 'duration'"),
    ('after the end', 'duration: 5\ntimeline:\n  omega_h:\n    - {t: 6, set: 1.0}\n', 4,
     'after the end'),
    ('not a number', 'duration: 5\ntimeline:\n  omega_h:\n    - {t: 1, set: fast}\n', 4,
     'expected a finite number'),
    ('bad yaml', 'duration: 5\ntimeline:\n  omega_h: [\n', 4, 'not valid YAML'),
    ('array parameter', 'duration: 5\ninitial:\n  bearing_half_clearance: 1e-5\n', 3,
     'only numbers'),
    ('torque range', 'duration: 5\ninitial:\n  load_torque: 1.0e6\n', 3, 'load_torque'),
    ('duplicate key', 'duration: 5\nduration: 6\n', 2, 'duplicate'),
    ('sine too fast', 'duration: 5\nupdate_interval: 0.01\ntimeline:\n  f_m:\n'
     '    - {t: 0, sine: {amplitude: 0.01, frequency: 60.0}}\n', 5, r'\[0, 50\) Hz'),
    ('random too fast', 'duration: 5\nupdate_interval: 0.01\ntimeline:\n  f_m:\n'
     '    - {t: 0, random: {std: 0.01, correlation_time: 0.001}}\n', 5, '>= update_interval'),
    ('random seed', 'duration: 5\ntimeline:\n  f_m:\n    - {t: 0, random: {std: 0.01, '
     'correlation_time: 0.1, seed: abc}}\n', 4, 'seed must be'),
    ('list as key', 'duration: 5\ninitial:\n  ? [a, b]\n  : 1\n', 3, 'plain name'),
]


@pytest.mark.parametrize('text, line, message', [b[1:] for b in BAD],
                         ids=[b[0] for b in BAD])
def test_bad_files_get_errors_naming_the_line(tmp_path, text, line, message):
    path = tmp_path / 'bad.yaml'
    path.write_text(text)
    with pytest.raises(ScenarioError, match=message) as err:
        Scenario.load(str(path))
    assert str(err.value).startswith(f'{path}:{line}: '), str(err.value)


def test_missing_file_is_a_clear_error(tmp_path):
    with pytest.raises(ScenarioError, match='cannot read'):
        Scenario.load(str(tmp_path / 'nope.yaml'))


def test_rates_stop_at_until_and_at_the_next_entry():
    s = _scenario("""\
        duration: 100
        timeline:
          half_backlash:
            - {t: 10, rate: 1.0e-7, until: 20}
            - {t: 50, rate: -1.0e-7}
            - {t: 60, set: 30.0e-6}
        """)
    got = [s.values_at(t)['half_backlash'] * 1e6 for t in (5, 15, 30, 55, 59.999, 60, 99)]
    assert got == pytest.approx([40.0, 40.5, 41.0, 40.5, 40.0001, 30.0, 30.0], abs=1e-9)


def test_active_entries_name_the_scenario_step():
    s = _scenario()
    assert s.active_at(5.0) == {'half_backlash': ['line 16: rate_per_hour 1e-06']}
    now = s.active_at(150.0)
    assert now['omega_h'] == ['line 11: set 1.0']
    assert now['f_m'] == ["line 13: sine {'amplitude': 2.0, 'frequency': 0.25, 'phase': 0.5}"]
    assert s.active_at(20.0)['omega_h'] == ['line 10: ramp_to 1.5']
    assert 'omega_h' not in s.active_at(35.0)                  # ramp over, before the step
    assert s.active_at(61.0)['pinion_fault_tooth'] == ['line 18: set 5']
