"""``reproduce``: rerun the paper's Section 3 (Figures 2-15) and compare claim by claim.

Every claim of Section 3 is evaluated on this model's own sweeps and runs with the paper's
parameter values; the table says what the paper states, what the model gives, whether the two
agree and on what evidence.  Nothing here feeds back into the model: where the model differs,
the table says so.  The claims are the rows of :data:`CLAIMS`, each with one small check
function of the sweeps and point reports; labels and thresholds come from :mod:`classify`.

The parts: :mod:`.settings` (resolutions, the paper's base values and operating points),
:mod:`.runs` (the sweeps, the single-point runs and their figures and files: the expensive
part), :mod:`.measures` (statistics of a sweep's labels), :mod:`.claims` (one check per claim)
and :mod:`.report` (the sweep summary, Markdown and JSON).  The claims and the report are
pure functions of the results, so they are tested on crafted sweeps without running any.
"""

from .claims import Claim, CLAIMS, evaluate
from .report import _json_default, markdown  # noqa: F401 (_json_default: the CLI's JSON)
from .runs import reproduce
from .settings import FULL, PAPER_BASE, POINTS, QUICK, Settings, settings_for, W_RANGE, ZOOMS

__all__ = ['CLAIMS', 'Claim', 'FULL', 'PAPER_BASE', 'POINTS', 'QUICK', 'Settings', 'W_RANGE',
           'ZOOMS', 'evaluate', 'markdown', 'reproduce', 'settings_for']
