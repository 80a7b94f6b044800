"""A tile file is reused only by its own job and slot; a damaged one is computed again."""

import shutil

import numpy as np

from gear_dyn_ros.analysis.explore.tiles import load_tile, read_tile, tile_key, tile_path, \
    write_tile

FIELDS = ('d', 'count')


def _arrays(k):
    return {'d': np.full((2, 3), float(k)), 'count': np.arange(2) + k}


def _write_three(tmp_path, key='job-a'):
    for k in range(3):
        write_tile(str(tmp_path), k, key, _arrays(k), FIELDS)


def test_a_tile_reads_back_in_its_own_slot(tmp_path):
    _write_three(tmp_path)
    for k in range(3):
        arrays, why = load_tile(str(tmp_path), k, 'job-a', FIELDS)
        assert why is None
        np.testing.assert_array_equal(arrays['d'], _arrays(k)['d'])
        np.testing.assert_array_equal(arrays['count'], _arrays(k)['count'])
    assert load_tile(str(tmp_path), 7, 'job-a', FIELDS) == (None, None)     # no file


def test_a_tile_copied_over_another_slot_is_not_reused(tmp_path):
    _write_three(tmp_path)
    shutil.copyfile(tile_path(str(tmp_path), 0), tile_path(str(tmp_path), 1))
    arrays, why = load_tile(str(tmp_path), 1, 'job-a', FIELDS)
    assert arrays is None and 'another tile slot' in why
    assert read_tile(str(tmp_path), 0, 'job-a', FIELDS) is not None        # the original


def test_a_tile_of_another_job_is_not_reused(tmp_path):
    _write_three(tmp_path, key='job-b')
    arrays, why = load_tile(str(tmp_path), 1, 'job-a', FIELDS)
    assert arrays is None and 'another job' in why


def test_the_key_names_the_job_and_the_slot():
    keys = {tile_key(job, k) for job in ('job-a', 'job-b') for k in range(50)}
    assert len(keys) == 100


def test_a_truncated_or_garbage_tile_is_computed_again_not_raised(tmp_path):
    _write_three(tmp_path)
    path = tile_path(str(tmp_path), 2)
    data = open(path, 'rb').read()
    for cut in (0, 10, len(data) // 2, len(data) - 5):
        with open(path, 'wb') as f:
            f.write(data[:cut])
        arrays, why = load_tile(str(tmp_path), 2, 'job-a', FIELDS)
        assert arrays is None and why.startswith('unreadable'), (cut, why)
        assert '\n' not in why
