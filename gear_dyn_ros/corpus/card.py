"""The corpus's README card, generated from the design and the index.

What a user of the set needs without reading code: what is in it (conditions, runs, splits),
the label definitions and units, the sensor chain, the file layout, how to reproduce it and
how to cite the model.  Nothing in it depends on how or when the runs were computed (no dates,
no host), so the card is part of the byte-identical corpus.
"""

from __future__ import annotations

from collections import Counter
from typing import Any, Dict, List, Sequence

from .design import Design
from .levels import known_faults

CARD = 'README.md'
CITATION = ('Nonlinear bending-torsional dynamics of a spiral bevel gear pair with backlash, '
            'time-varying mesh stiffness and bearing clearances (the seed paper of gear_dyn_ros:'
            ' Table 1 gear, eq. (21) mesh force), simulated with gear_dyn_ros')

LABELS = (
    ('fault', '', "fault type of the run ('none' = healthy)"),
    ('fault_parameter', '', 'the model parameter the severity sets'),
    ('severity_end', 'unit of fault_parameter', 'its value at the end of the run'),
    ('tooth', '1', 'index of the faulty tooth (-1: healthy, or a fault without a tooth)'),
    ('fault_set_s', 's', 'simulation time the fault was switched on (first non-zero value)'),
    ('fault_onset_s', 's', 'time from which a mesh cycle of the faulty tooth runs with the '
     'fault: fault_set_s if that tooth is in mesh then, else the start of its next mesh '
     'cycle (empty when healthy)'),
    ('split', '', 'train, validation or test'),
    ('seed', '1', 'the DAQ noise seed of the run'),
)


def _table(rows: List[Sequence[Any]], head: Sequence[str]) -> List[str]:
    out = ['| ' + ' | '.join(head) + ' |', '|' + '---|' * len(head)]
    out += ['| ' + ' | '.join(str(c) for c in r) + ' |' for r in rows]
    return out


def card_text(design: Design, rows: Sequence[Dict[str, Any]]) -> str:
    s = design.sensors
    n_cond = len({r['condition'] for r in rows})
    splits = Counter(r['split'] for r in rows)
    faults = Counter(r['fault'] for r in rows)
    lines = [f'# {design.name}', '']
    if design.description:
        lines += [design.description, '']
    lines += [
        f'{len(rows)} runs of {design.duration:g} s simulated time: {n_cond} conditions x '
        f'{design.replicates} replicate(s).  Splits (by {design.split_by}): ' +
        ', '.join(f'{k} {splits.get(k, 0)}' for k in ('train', 'validation', 'test')) + '.',
        '', '## Factors', '']
    lines += _table([(f.name, ', '.join(str(_show(lv)) for lv, _ in f.levels))
                     for f in design.factors], ('factor', 'levels'))
    per_fault = ', '.join(f'{k} {v}' for k, v in sorted(faults.items()))
    lines += ['', f'Runs per fault type: {per_fault}.', '']
    lines += [f'Faults switch on at {design.fault_onset:g} s ({design.fault_growth}'
              + (': linear from 0 to the severity at the end' if design.fault_growth == 'ramp'
                 else '') + '); severity and tooth apply to faulty conditions only.  Fault '
              'types the model knows: none, ' + ', '.join(known_faults()) + '.', '']
    lines += ['## Labels (index.parquet, index.csv: one row per run)', '']
    lines += _table(LABELS, ('column', 'unit', 'meaning'))
    lines += ['', 'The other columns: run, file (compact MCAP), sha256, bytes, condition, '
              'condition_label, factor_<name> (the level), duration_s, diverged, n_* (DAQ '
              'samples, events, section points, tacho pulses, chunks), every model parameter '
              'at t = 0 under its own name (SI units, docs/parameters.md), the DAQ settings, '
              'channels.  The same labels are in each file\'s gear_dyn_ground_truth metadata '
              'record (key labels, JSON).', '', '## Sensor chain', '',
              f'DAQ at {s.daq_rate:g} Hz (the simulator at {s.daq_oversampling} x that rate, '
              f'anti-alias filter {s.daq_attenuation_db:g} dB), channels '
              + ', '.join(design.channels) + f'.  Accelerometers {s.accel_sensitivity:g} '
              f'V/(m/s^2), noise {s.accel_noise_density:g} (m/s^2)/sqrt(Hz), mounted '
              f'resonance {s.accel_bandwidth_hz:g} Hz (0 = ideal); mesh force '
              f'{s.force_sensitivity:g} V/N, noise {s.force_noise_density:g} N/sqrt(Hz).  '
              'Values in the files are in the physical units (m/s^2, N), not volts.', '',
              '## Files', '',
              '`run_NNNNN.mcap`: a compact recording (ROS 2 MCAP: ~/daq, ~/events with tacho '
              'pulses, ~/poincare, /clock, /tf_static, /parameter_events), read by '
              '`analyze` and `replay`' + ('; `run_NNNNN.parquet`: the DAQ channels (t float64,'
                                          ' channels float32)' if design.parquet else '')
              + '.  `design.yaml`: the design this set was made from.', '',
              '## Reproduce', '', '    ros2 run gear_dyn_ros dataset design.yaml --out <folder>',
              '', 'Every file is a pure function of the design: the same design gives the same '
              'bytes (compare the sha256 column).', '', '## Cite', '', CITATION + '.', '']
    return '\n'.join(lines)


def _show(level: Any) -> Any:
    for attr in ('label', 'name'):
        if hasattr(level, attr):
            return getattr(level, attr)
    return level
