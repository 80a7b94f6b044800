"""The expansion of a design: conditions, seeds, splits, fault types from the specification,
the size estimate; and a run's files are the same bytes however often it is made."""

import textwrap

from gear_dyn_ros.corpus.design import read_design
from gear_dyn_ros.corpus.levels import fault
from gear_dyn_ros.corpus.plan import batches, bytes_per_run, count_runs, plan
from gear_dyn_ros.corpus.record import MIN_LANES, run_batch
from gear_dyn_ros.corpus.run import rows_of, run_task
from gear_dyn_ros.model.params import SPECS
import pytest

DESIGN = """\
duration: 0.05
seed: 40
replicates: 4
factors:
  speed: [0.8, {{steps: [0.8, 1.0]}}]
  fault: [none, pinion_crack, gear_crack]
  severity: [0.1, 0.2]
  tooth: [1, 2]
sensors: {{accel_noise_density: 1.0}}
split: {split}
"""


def design(tmp_path, split='{by: seed, train: 0.5, validation: 0.25, test: 0.25}'):
    path = tmp_path / 'd.yaml'
    path.write_text(textwrap.dedent(DESIGN.format(split=split)))
    return read_design(str(path))


def test_faulty_levels_are_crossed_the_healthy_one_is_not(tmp_path):
    d = design(tmp_path)
    runs = plan(d)
    # 2 speeds x (1 healthy + 2 faults x 2 severities x 2 teeth) x 4 replicates
    assert len(runs) == count_runs(d) == 2 * (1 + 2 * 2 * 2) * 4
    assert len({r.seed for r in runs}) == len(runs)
    assert [r.seed for r in runs] == list(range(40, 40 + len(runs)))
    labels = {r.condition.label for r in runs}
    assert 'speed=0.8; fault=none' in labels
    assert 'speed=steps 0.8, 1; fault=gear_crack; severity=0.2; tooth=2' in labels


def test_the_split_by_seed_shares_every_condition_out(tmp_path):
    runs = plan(design(tmp_path))
    by_cond = {}
    for r in runs:
        by_cond.setdefault(r.condition.index, []).append(r.split)
    for splits in by_cond.values():
        assert sorted(splits) == ['test', 'train', 'train', 'validation']


def test_the_split_by_condition_keeps_conditions_whole(tmp_path):
    runs = plan(design(tmp_path, split='{by: condition, train: 0.5, validation: 0.25, '
                                       'test: 0.25}'))
    by_cond = {}
    for r in runs:
        by_cond.setdefault(r.condition.index, set()).add(r.split)
    assert all(len(s) == 1 for s in by_cond.values())
    counts = [sum(s == {k} for s in by_cond.values()) for k in ('train', 'validation', 'test')]
    assert counts == [9, 5, 4]          # 18 x (0.5, 0.25, 0.25): the tie to the earlier


@pytest.mark.parametrize('name, magnitude, tooth', [
    ('pinion_crack', 'pinion_fault_severity', 'pinion_fault_tooth'),
    ('gear_pitting', 'gear_pitting_amplitude', 'gear_pitting_tooth'),
    ('gear_runout', 'gear_runout', ''),
])
def test_fault_types_resolve_through_the_specification(name, magnitude, tooth):
    f = fault(name, 'd.yaml', 1)
    assert (f.magnitude, f.tooth) == (magnitude, tooth)
    assert magnitude in SPECS


def test_a_fault_named_by_its_parameters():
    f = fault({'name': 'spall', 'magnitude': 'pinion_pitting_amplitude',
               'tooth': 'pinion_pitting_tooth'}, 'd.yaml', 1)
    assert (f.name, f.magnitude, f.tooth) == ('spall', 'pinion_pitting_amplitude',
                                              'pinion_pitting_tooth')


def test_the_size_estimate_follows_the_rates(tmp_path):
    d = design(tmp_path)
    path = tmp_path / 'fast.yaml'
    path.write_text((tmp_path / 'd.yaml').read_text().replace(
        'sensors: {accel_noise_density: 1.0}', 'sensors: {daq_rate: 102400}'))
    fast = read_design(str(path))
    # the DAQ cloud: float64 t and seven float32 channels per sample, over 0.05 s
    extra = (102400 - 51200) * 0.05 * (8 + 4 * 7)
    assert bytes_per_run(fast) - bytes_per_run(d) == pytest.approx(extra, abs=1)


def test_replicates_are_batched_by_condition(tmp_path):
    runs = plan(design(tmp_path))
    tasks = batches(runs, lanes=1)
    assert [r for b in tasks for r in b] == runs and len(tasks) == 18
    assert all(len({r.condition for r in b}) == 1 and len(b) == 4 for b in tasks)
    assert [len(b) for b in batches(runs[:6], 3, lanes=1)] == [3, 1, 2]


def test_conditions_share_a_task_as_lanes(tmp_path):
    """By default a task holds 8 conditions (one block of the lane kernel), whole; --batch
    caps the runs of a task."""
    runs = plan(design(tmp_path))
    tasks = batches(runs)
    assert [r for b in tasks for r in b] == runs
    assert [len({r.condition for r in b}) for b in tasks] == [8, 8, 2]
    assert [len(b) for b in tasks] == [32, 32, 8]
    assert [len(b) for b in batches(runs, 0, 3)] == [12] * 6
    capped = batches(runs, 5)
    assert [len(b) for b in capped] == [5] * 14 + [2]
    assert all(len({r.condition for r in b}) <= 2 for b in capped)


def test_lanes_give_the_simulator_bytes(tmp_path):
    """A task of a block's worth of conditions runs on the lane kernel and writes, run for run,
    the bytes the Simulator path writes (healthy and cracked conditions, speed steps, the
    crack switched on mid-run); a condition alone (on the Simulator) gives the same bytes as
    among the lanes."""
    runs = plan(design(tmp_path))
    picked = (0, 1, 2, 9, 10, 11, 16, 17)
    task = [r for r in runs if r.condition.index in picked
            and (r.replicate == 0 or r.condition.index == 1 and r.replicate == 1)]
    assert len({r.condition for r in task}) == len(picked) >= MIN_LANES and len(task) == 9
    assert any('steps' in r.condition.label for r in task)
    lanes = run_batch(task)
    scalar = run_batch(task, use_lanes=False)
    for a, b in zip(lanes, scalar):
        assert a.mcap == b.mcap and a.truth == b.truth and a.counts == b.counts
    alone = run_batch(task[1:3])
    assert [o.mcap for o in alone] == [o.mcap for o in lanes[1:3]]


def test_a_run_is_the_same_bytes_alone_and_in_its_batch(tmp_path):
    runs = plan(design(tmp_path))
    batch = next(b for b in batches(runs, lanes=1) if b[0].condition.fault == 'pinion_crack')
    together = run_task(batch)
    alone = run_task(batch[2:3])
    assert together['mcap_2'].tobytes() == alone['mcap_0'].tobytes()
    assert rows_of(together)[2] == rows_of(alone)[0]
    # the replicates differ (their DAQ noise), their labels do not
    assert together['mcap_0'].tobytes() != together['mcap_1'].tobytes()
    rows = rows_of(together)
    assert len({r['sha256'] for r in rows}) == 4
    assert len({(r['fault_onset_s'], r['severity_end'], r['tooth']) for r in rows}) == 1


def test_a_fault_without_a_tooth_is_not_crossed_with_the_teeth(tmp_path):
    path = tmp_path / 'runout.yaml'
    path.write_text(textwrap.dedent(DESIGN.format(split='{by: seed}')).replace(
        'pinion_crack, gear_crack', 'pinion_crack, gear_runout').replace(
        'severity: [0.1, 0.2]', 'severity: [1.0e-5, 2.0e-5]'))
    d = read_design(str(path))
    runs = plan(d)
    assert len(runs) == count_runs(d) == 2 * (1 + 2 * 2 + 2) * 4
    runout = {r.condition.label for r in runs if r.condition.fault == 'gear_runout'}
    assert len(runout) == 4 and not any('tooth' in label for label in runout)


def test_a_growing_fault_reaches_its_level_by_the_end(tmp_path):
    path = tmp_path / 'ramp.yaml'
    path.write_text(textwrap.dedent(DESIGN.format(split='{by: seed}'))
                    + 'fault_growth: ramp\nfault_onset: 0.01\n')
    runs = plan(read_design(str(path)))
    batch = next(b for b in batches(runs, lanes=1) if b[0].condition.fault == 'pinion_crack')
    row = rows_of(run_task(batch[:1]))[0]
    assert row['severity_end'] == batch[0].condition.severity
    assert row['fault_set_s'] > 0.01            # the first non-zero value: one update later
