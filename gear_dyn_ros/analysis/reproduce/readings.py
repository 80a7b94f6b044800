"""The claims scorecard under every reading of the printed equations, as one table.

A *reading* fixes the four read-only parameters that resolve the paper's typos and
ambiguities (docs/model.md): ``mesh_damping_factor``, ``load_term``, ``force_sign`` and
``mesh_damping``.  :func:`scorecards` runs the scorecard of :mod:`.runs` (every sweep and
single run, no figures or files) for each reading asked for, and :func:`table` says how many
claims each meets and which claims change verdict against the default reading.

A reading is independent of the others, so on Dask each one is one task (one core, serial
lanes inside); without a cluster they run one after the other on the parallel lanes.  The
numbers are the same either way (the lanes are bit-identical however they are threaded), so
the default reading's row is the plain ``reproduce``'s.

Selection (``--readings``): empty or ``all`` gives every combination; otherwise readings
separated by ``;``, each a comma-separated list of ``name=value`` (``name=a|b`` or ``name=*``
ranges over values, names left out keep their default), e.g.
``mesh_damping=in_contact,load_term=a6_f_m;force_sign=printed``.
"""

from __future__ import annotations

import itertools
import time
from typing import Any, Callable, Dict, List, Optional, Sequence, Tuple

from ...model.errors import ParameterError
from ...model.params import GearParams
from .settings import Settings

READINGS: Tuple[Tuple[str, Tuple[Any, ...]], ...] = (
    ('mesh_damping_factor', (2, 4)),
    ('load_term', ('f_m', 'a6_f_m')),
    ('force_sign', ('consistent', 'printed')),
    ('mesh_damping', ('always', 'in_contact')),
)
Reading = Dict[str, Any]


def default_reading() -> Reading:
    """The model's own reading (GearParams' defaults)."""
    p = GearParams()
    return {name: getattr(p, name) for name, _ in READINGS}


def _value(name: str, text: str, choices: Sequence[Any]) -> List[Any]:
    if text == '*':
        return list(choices)
    out = []
    for part in text.split('|'):
        match = [c for c in choices if str(c) == part.strip()]
        if not match:
            raise ParameterError(f'--readings: {name}={part.strip()!r} is not one of '
                                 + ', '.join(str(c) for c in choices))
        out.append(match[0])
    return out


def parse_readings(spec: Optional[str]) -> List[Reading]:
    """The readings a ``--readings`` text names (every combination for '' / 'all' / None),
    the default reading first, no reading twice."""
    choices = dict(READINGS)
    names = [n for n, _ in READINGS]
    base = default_reading()
    if spec is None or spec.strip() in ('', 'all'):
        spec = ','.join(f'{n}=*' for n in names)
    found: List[Reading] = [base]
    for item in (s for s in spec.split(';') if s.strip()):
        opts: Dict[str, List[Any]] = {n: [base[n]] for n in names}
        for pair in (p for p in item.split(',') if p.strip()):
            name, eq, text = pair.partition('=')
            name = name.strip()
            if not eq or name not in choices:
                raise ParameterError(f'--readings: {pair.strip()!r} is not name=value with a '
                                     f'name among {", ".join(names)}')
            opts[name] = _value(name, text.strip(), choices[name])
        for combo in itertools.product(*(opts[n] for n in names)):
            r = dict(zip(names, combo))
            if r not in found:
                found.append(r)
    return found


def reading_text(r: Reading) -> str:
    """``default`` or the names that differ from it (name=value, ...)."""
    base = default_reading()
    diff = [f'{n}={r[n]}' for n, _ in READINGS if r[n] != base[n]]
    return ', '.join(diff) or 'default'


def reading_claims(reading: Reading, settings: Settings, threads: Optional[int] = None
                   ) -> Dict[str, Any]:
    """The scorecard of one reading: {'reading', 'claims', 'elapsed_s', 'cpu_s'} (a Dask
    task; ``cpu_s`` is this process' CPU time, every thread counted)."""
    if threads:
        import numba as nb
        nb.set_num_threads(int(threads))
    from .runs import scorecard
    t0, c0 = time.monotonic(), time.process_time()
    claims = scorecard(reading, settings)
    return {'reading': dict(reading), 'claims': claims, 'elapsed_s': time.monotonic() - t0,
            'cpu_s': time.process_time() - c0}


def scorecards(readings: Sequence[Reading], settings: Settings, client=None,
               on_done: Optional[Callable[[Dict[str, Any]], None]] = None
               ) -> List[Dict[str, Any]]:
    """:func:`reading_claims` of every reading, in the given order (on ``client``'s cluster
    if given, one task per reading, one numba thread each)."""
    if client is None:
        out = []
        for r in readings:
            out.append(reading_claims(r, settings))
            if on_done:
                on_done(out[-1])
        return out
    from distributed import as_completed
    futs = {client.submit(reading_claims, dict(r), settings, 1, pure=False,
                          key=f'reading-{k}-{reading_text(r)}'): k
            for k, r in enumerate(readings)}
    got: Dict[int, Dict[str, Any]] = {}
    for fut in as_completed(list(futs)):
        got[futs[fut]] = fut.result()
        if on_done:
            on_done(got[futs[fut]])
        fut.release()
    return [got[k] for k in range(len(readings))]


def _met(claims: List[dict]) -> int:
    return sum(1 for c in claims if c['agree'] == 'yes')


def changes(claims: List[dict], ref: List[dict]) -> List[str]:
    """Claims whose verdict differs from the reference's: 'claim k (Fig. f): yes -> no'."""
    return [f"claim {k + 1} (Fig. {c['figure']}): {r['agree']} -> {c['agree']}"
            for k, (c, r) in enumerate(zip(claims, ref)) if c['agree'] != r['agree']]


def table(cards: List[Dict[str, Any]]) -> str:
    """The Markdown table: reading, claims met, claims changed against the default."""
    base = default_reading()
    ref = next(c['claims'] for c in cards if c['reading'] == base)
    lines = ['| Reading | Claims met | Changed against the default reading |',
             '|---|---|---|']
    for c in cards:
        ch = changes(c['claims'], ref)
        lines.append(f"| {reading_text(c['reading'])} | {_met(c['claims'])}/"
                     f"{len(c['claims'])} | {'; '.join(ch) or '-'} |")
    return '\n'.join(lines)


def markdown(cards: List[Dict[str, Any]], settings: Settings, elapsed_s: float) -> str:
    """The readings report: the table, then the claims it numbers."""
    claims = cards[0]['claims']
    lines = ['# Claims per reading of the printed equations', '',
             f"omega_h step {settings.step}, {settings.transient} + {settings.record} periods "
             f"per sweep point; {len(cards)} readings in {elapsed_s:.0f} s.", '',
             table(cards), '', '## Claims', '']
    lines += [f"{k + 1}. Fig. {c['figure']}: {c['paper']}" for k, c in enumerate(claims)]
    return '\n'.join(lines) + '\n'
