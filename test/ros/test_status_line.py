"""The console status line: exact text for the cases a person at the console meets."""

from gear_dyn_ros.model import KIND_NAMES
from gear_dyn_ros.ros.node.status_line import (event_rates, format_status, si_bytes, si_rate,
                                               SHORT_KINDS, Status)


def test_impacting_run_while_recording():
    s = Status(sim_time_s=12.5, achieved_rtf=0.9849, target_rtf=1.0, regime='period-1 impacting',
               event_rates={'drive_impact': 7384.0, 'back_impact': 7385.2,
                            'drive_contact_loss': 7384.9, 'bearing_contact': 0.0,
                            'pinion_tacho': 923.0, 'gear_tacho': 180.1},
               subscribers=3, topics=2, recording_path='/data/runs/gear_dyn_x.mcap',
               recording_bytes=41_234_567)
    assert format_status(s) == (
        't 12.500 s | RTF 0.98/1 | period-1 impacting | events 22.2k/s: back 7.39k '
        'loss 7.38k drive 7.38k | subs 3 on 2 topics | rec gear_dyn_x.mcap 41.2 MB')


def test_quiet_paused_unlimited_and_not_recording():
    s = Status(sim_time_s=0.0, achieved_rtf=0.0, target_rtf=0.0, state='paused', topics=1,
               event_rates={'pinion_tacho': 923.0})      # revolutions are not contacts
    assert format_status(s) == ('t 0.000 s | RTF 0.00/max (paused) | regime ? | '
                                'no contact events | subs 0 on 1 topic | not recording')


def test_units_and_rates():
    assert [si_rate(v) for v in (0.25, 7.0, 999.0, 14770.0, 2.5e6, float('nan'))] == \
        ['0.25', '7', '999', '14.8k', '2.5M', '?']
    assert [si_bytes(n) for n in (0, 999, 1000, 12_345_678, 45 * 10**9)] == \
        ['0 B', '999 B', '1.0 kB', '12.3 MB', '45.0 GB']
    assert event_rates({'a': 300, 'b': 10}, {'a': 100}, 0.5) == {'a': 400.0, 'b': 20.0}
    assert event_rates({'a': 3}, {}, 0.0) == {'a': 0.0}
    assert set(SHORT_KINDS) == set(KIND_NAMES.values())
