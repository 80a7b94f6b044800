"""Figures that do not mislead: what a reader of the paper sees, checked on the drawn axes.

* the spectrum ends at the Nyquist frequency of the data;
* a recording that cannot resolve the mesh frequency says so on the figure, and its samples
  are drawn as points, not joined into a waveform they do not resolve;
* the Poincare map of a period-n orbit shows n points at the scale of the attractor, with
  plain (no offset) tick labels.
"""

import matplotlib.pyplot as plt
import numpy as np
import pytest

from gear_dyn_ros.analysis.plots import figures
from gear_dyn_ros.analysis.run.analyze import analyze_arrays, simulate_arrays
from gear_dyn_ros.model import GearParams
from gear_dyn_ros.model.derived import derive

KW = dict(transient_periods=300, lyapunov_periods=0)


def _report(omega_h, periods, sample_rate=None):
    p = GearParams(omega_h=omega_h)
    run = simulate_arrays(p, periods * derive(p).mesh_period, sample_rate=sample_rate)
    return analyze_arrays(run, **KW)


@pytest.fixture(scope='module')
def undersampled():
    """omega_h = 1 sampled at 8192 Hz (1.11 samples per 7384 Hz mesh period), like the
    periodic fixture."""
    rep = _report(1.0, 500, 8192.0)
    fig = figures.draw_response(rep, 'undersampled')
    fig.canvas.draw()
    yield rep, fig
    plt.close(fig)


@pytest.fixture(scope='module')
def two_t():
    rep = _report(1.3, 420)
    fig = figures.draw_response(rep, 'two_t')
    fig.canvas.draw()
    yield rep, fig
    plt.close(fig)


def _texts(ax):
    return ' '.join(t.get_text() for t in ax.texts) + ' ' + ax.get_title()


def test_spectrum_stops_at_the_nyquist_frequency(undersampled, two_t):
    for rep, fig in (undersampled, two_t):
        spec = fig.axes[3]
        nyquist = 0.5 * rep['spectrum']['samples_per_mesh_period']
        assert spec.get_xlim()[1] <= min(nyquist, 4.0) + 1e-9
        drawn = spec.lines[0].get_xdata()
        assert drawn.max() <= nyquist
    assert undersampled[1].axes[3].get_xlim()[1] == pytest.approx(0.555, abs=0.01)


def test_an_undersampled_recording_says_so_on_the_figure(undersampled, two_t):
    rep, fig = undersampled
    assert rep['spectrum']['aliased']
    time_ax, phase_ax, _, spec_ax = fig.axes[:4]
    assert 'UNDER-SAMPLED' in _texts(spec_ax) and 'NOT resolved' in _texts(spec_ax)
    assert 'cannot confirm' in fig._suptitle.get_text()
    # k omega_h folds to |k - j fs| (nearest j): the mesh line to 0.109 omega_h, its second
    # harmonic to 0.218; a dashed marker stands at each.
    per = rep['spectrum']['samples_per_mesh_period']
    marks = [ln.get_xdata()[0] for ln in spec_ax.lines[1:] if ln.get_linestyle() == '--']
    for k in (1, 2, 3):
        folded = abs(k - round(k / per) * per)
        assert min(abs(m - folded) for m in marks) < 1e-9, (k, folded, marks)
    assert 'samples only' in _texts(time_ax) and 'not a trajectory' in _texts(phase_ax)
    assert time_ax.lines[0].get_linestyle() == 'None'       # points, not a line
    _, fig2 = two_t
    assert 'UNDER-SAMPLED' not in _texts(fig2.axes[3])
    assert fig2.axes[0].lines[0].get_linestyle() == '-'


@pytest.mark.parametrize('case,n', [('undersampled', 1), ('two_t', 2)])
def test_poincare_map_shows_n_points_at_the_attractor_scale(case, n, request):
    rep, fig = request.getfixturevalue(case)
    assert rep['classification']['period_n'] == n
    ax = fig.axes[2]
    width = np.ptp(rep['_plot']['D'])
    x0, x1 = ax.get_xlim()
    y0, y1 = ax.get_ylim()
    assert x1 - x0 >= width and y1 - y0 >= np.ptp(rep['_plot']['Ddot'])
    # At the axis scale (1/1000 of its width) the section points fall on n distinct spots.
    xs, ys = ax.lines[0].get_xdata(), ax.lines[0].get_ydata()
    spots = {(round((x - x0) / (x1 - x0), 3), round((y - y0) / (y1 - y0), 3))
             for x, y in zip(xs, ys)}
    assert len(spots) == n
    for axis in (ax.xaxis, ax.yaxis):
        assert axis.get_offset_text().get_text() == ''
        assert not axis.get_major_formatter().get_useOffset()
