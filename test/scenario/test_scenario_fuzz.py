"""Fuzzed scenario files: either a clear ScenarioError naming a line, or values inside bounds."""

import math

from hypothesis import given, HealthCheck, settings, strategies as st
import numpy as np
import yaml

from gear_dyn_ros.model.params import SPECS
from gear_dyn_ros.scenario.build import RESERVED_FAULTS
from gear_dyn_ros.scenario.errors import ScenarioError
from gear_dyn_ros.scenario.format import Scenario

NAMES = ['omega_h', 'f_m', 'zeta', 'epsilon', 'half_backlash', 'load_torque',
         'pinion_fault_severity', 'gear_fault_tooth', 'steps_per_period', 'pinion_mass',
         'omega_x']
numbers = st.one_of(st.floats(-5.0, 30.0), st.integers(-3, 50), st.just('x'), st.none(),
                    st.floats(allow_nan=True, allow_infinity=True))
entry = st.fixed_dictionaries(
    {'t': st.one_of(st.floats(0.0, 12.0), numbers)},
    optional={'set': numbers, 'ramp_to': numbers, 'over': numbers, 'rate': numbers,
              'until': numbers, 'rate_per_hour': numbers,
              'sine': st.fixed_dictionaries({'amplitude': numbers, 'frequency': numbers},
                                            optional={'phase': numbers}),
              'random': st.fixed_dictionaries({'std': numbers,
                                               'correlation_time': st.floats(1e-3, 1.0)}),
              'slope': numbers})
doc = st.fixed_dictionaries(
    {'duration': st.one_of(st.floats(0.1, 10.0), numbers)},
    optional={'seed': st.one_of(st.integers(0, 5), numbers),
              'update_interval': st.one_of(st.floats(1e-3, 0.5), numbers),
              'initial': st.dictionaries(st.sampled_from(NAMES), numbers, max_size=3),
              'timeline': st.dictionaries(st.sampled_from(NAMES),
                                          st.lists(entry, max_size=4), max_size=3)})


def _bounds(name):
    if name in RESERVED_FAULTS:
        return RESERVED_FAULTS[name][1]
    return SPECS[name]


@settings(max_examples=500, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(doc, st.lists(st.floats(0.0, 12.0), min_size=1, max_size=20))
def test_fuzzed_scenarios_fail_clearly_or_stay_in_range(d, times):
    text = yaml.safe_dump(d, sort_keys=False)
    try:
        s = Scenario.from_text(text, source='fuzz.yaml')
    except ScenarioError as e:
        assert str(e).startswith('fuzz.yaml:'), str(e)
        line = int(str(e).split(':')[1])
        assert 1 <= line <= text.count('\n') + 1
        return
    sched = s.schedule(times)
    for name, values in sched.items():
        spec = _bounds(name)
        assert np.all(np.isfinite(values)), name
        if spec.lo is not None:
            assert np.all(values >= spec.lo - 1e-12 * max(1.0, abs(spec.lo))), name
        if spec.hi is not None:
            assert np.all(values <= spec.hi + 1e-12 * max(1.0, abs(spec.hi))), name
    t0 = float(min(times))
    if s.duration > t0:
        for t, changes in s.changes_between(t0, min(t0 + 1.0, s.duration)):
            assert t0 < t <= t0 + 1.0 + 1e-12 and changes
            assert all(math.isfinite(float(v)) for v in changes.values())


EXAMPLE = """\
duration: 4.4
update_interval: 0.001
seed: 1
initial: {omega_h: 0.2, load_torque: 30.0}
timeline:
  omega_h:
    - {t: 0.2, ramp_to: 2.3, over: 4.0}
  load_torque:
    - {t: 0.5, sine: {amplitude: 3.0, frequency: 25.0}, until: 3.0}
    - {t: 0.5, random: {std: 1.0, correlation_time: 0.01}, until: 3.0}
  half_backlash:
    - {t: 0.0, rate_per_hour: 1.0e-6}
"""


@settings(max_examples=400, deadline=None)
@given(st.lists(st.tuples(st.integers(0, len(EXAMPLE) - 1),
                          st.sampled_from(list(' :-{}[],.0123456789e\n#x\'"&*!|>?%@`')),
                          st.booleans()), min_size=1, max_size=4))
def test_mutated_example_fails_clearly_or_loads(edits):
    text = EXAMPLE
    for pos, ch, insert in edits:
        pos = min(pos, len(text) - 1)
        text = text[:pos] + ch + text[pos + (0 if insert else 1):]
    try:
        s = Scenario.from_text(text, source='mut.yaml')
    except ScenarioError as e:
        assert str(e).startswith('mut.yaml:'), str(e)
        return
    for values in s.schedule(np.linspace(0.0, s.duration, 7)).values():
        assert np.all(np.isfinite(values))
