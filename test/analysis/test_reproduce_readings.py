"""``reproduce --readings``: the claims scorecard per reading of the printed equations.

The default reading's row must be the plain ``reproduce``'s claims, row for row, whether the
readings ran in this process or as tasks on an embedded Dask cluster."""

import subprocess
import sys

import pytest

from gear_dyn_ros.analysis.explore.tiles import close_quietly, connect
from gear_dyn_ros.analysis.reproduce import readings as rd
from gear_dyn_ros.analysis.reproduce import reproduce, Settings
from gear_dyn_ros.model.errors import ParameterError

# Coarse enough for a test; every sweep and single run of the scorecard still runs.
TINY = Settings(step=0.15, transient=60, record=24, point_periods=200, point_transient=100,
                lyapunov_periods=60, refine_periods=60, decide=1)
pytestmark = pytest.mark.slow   # a plain reproduce and three scorecards, one on Dask
IN_CONTACT = {**rd.default_reading(), 'mesh_damping': 'in_contact'}


def test_every_combination_by_default_and_the_default_first():
    every = rd.parse_readings(None)
    assert len(every) == 16 == len({tuple(sorted(r.items())) for r in every})
    assert every[0] == rd.default_reading() == rd.parse_readings('all')[0]
    assert rd.default_reading() == {'mesh_damping_factor': 2, 'load_term': 'f_m',
                                    'force_sign': 'consistent', 'mesh_damping': 'always'}


def test_named_readings():
    got = rd.parse_readings('mesh_damping=in_contact,load_term=a6_f_m;force_sign=printed')
    assert [rd.reading_text(r) for r in got] == [
        'default', 'load_term=a6_f_m, mesh_damping=in_contact', 'force_sign=printed']
    assert len(rd.parse_readings('mesh_damping_factor=2|4,mesh_damping=*')) == 4
    assert rd.parse_readings('mesh_damping=always') == [rd.default_reading()]
    assert rd.parse_readings('mesh_damping_factor=4')[1]['mesh_damping_factor'] == 4


@pytest.mark.parametrize('spec', ['bogus=1', 'mesh_damping=sometimes', 'mesh_damping',
                                  'mesh_damping_factor=3'])
def test_bad_readings_are_refused(spec):
    with pytest.raises(ParameterError, match='--readings'):
        rd.parse_readings(spec)


def test_the_cli_refuses_a_bad_reading_in_one_line(tmp_path):
    r = subprocess.run([sys.executable, '-m', 'gear_dyn_ros.cli.reproduce', '--readings',
                        'load_term=f_x', '--out', str(tmp_path / 'r')],
                       capture_output=True, text=True, timeout=120)
    assert r.returncode == 2
    assert r.stderr.strip().count('\n') == 0 and 'load_term' in r.stderr
    assert 'Traceback' not in r.stderr


@pytest.fixture(scope='module')
def scored(tmp_path_factory):
    """The plain reproduce and the readings' scorecards (on Dask) at the same settings."""
    plain = reproduce(str(tmp_path_factory.mktemp('plain')), TINY, progress=False)
    client, cluster = connect(None, workers=2)
    try:
        cards = rd.scorecards([rd.default_reading(), IN_CONTACT], TINY, client)
    finally:
        close_quietly(client, cluster)
    return plain, cards


def test_the_default_row_is_the_plain_reproduce(scored):
    plain, cards = scored
    assert cards[0]['reading'] == rd.default_reading()
    assert cards[0]['claims'] == plain['claims']
    assert len(cards[1]['claims']) == len(plain['claims'])


def test_the_table_counts_claims_and_names_the_changes(scored):
    plain, cards = scored
    text = rd.table(cards)
    lines = text.splitlines()
    assert len(lines) == 4
    met = sum(r['agree'] == 'yes' for r in plain['claims'])
    assert lines[2].startswith(f'| default | {met}/{len(plain["claims"])} | - |')
    assert lines[3].startswith('| mesh_damping=in_contact | ')
    changed = rd.changes(cards[1]['claims'], cards[0]['claims'])
    assert ('; '.join(changed) or '-') in lines[3]
    for c in changed:
        k = int(c.split()[1]) - 1      # 'claim k (Fig. f): a -> b'
        assert cards[1]['claims'][k]['agree'] != cards[0]['claims'][k]['agree']


def test_the_cli_prints_the_table(tmp_path):
    out = tmp_path / 'r'
    r = subprocess.run([sys.executable, '-m', 'gear_dyn_ros.cli.reproduce', '--readings',
                        'force_sign=printed', '--quick', '--step', '0.5', '--transient', '40',
                        '--record', '16', '--workers', '0', '--no-progress', '--out', str(out)],
                       capture_output=True, text=True, timeout=1800)
    assert r.returncode == 0, r.stderr
    lines = r.stdout.splitlines()
    assert lines[0] == '| Reading | Claims met | Changed against the default reading |'
    assert lines[2].startswith('| default | ') and lines[3].startswith('| force_sign=printed |')
    assert (out / 'readings.md').read_text().count('| force_sign=printed |') == 1
    assert (out / 'readings.json').stat().st_size > 0
