"""The corpus index: one row per run, as Parquet (pyarrow) with a CSV copy.

Why both: Parquet keeps the types (float64 times, int seeds, booleans) for pandas, polars or
Arrow users; the CSV is for a spreadsheet or ``grep``.  Floats go to the CSV as ``repr`` (the
shortest text that reads back to the same double), so both files hold the same numbers.  The
rows are in run order and the columns in the order of the first row, so the files are the same
bytes however the runs were spread.
"""

from __future__ import annotations

import csv
import io
import os
from typing import Any, Dict, List, Sequence

INDEX_PARQUET = 'index.parquet'
INDEX_CSV = 'index.csv'


def columns(rows: Sequence[Dict[str, Any]]) -> List[str]:
    """The union of the rows' keys, in first-seen order (factor columns differ by design)."""
    out: Dict[str, None] = {}
    for r in rows:
        out.update(dict.fromkeys(r))
    return list(out)


def _atomic(path: str, data: bytes) -> None:
    tmp = path + '.tmp'
    with open(tmp, 'wb') as f:
        f.write(data)
    os.replace(tmp, path)


def parquet_bytes(rows: Sequence[Dict[str, Any]]) -> bytes:
    import pyarrow as pa
    import pyarrow.parquet as pq
    cols = columns(rows)
    table = pa.table({c: [r.get(c) for r in rows] for c in cols})
    sink = io.BytesIO()
    pq.write_table(table, sink, compression='zstd')
    return sink.getvalue()


def _text(v: Any) -> str:
    if v is None:
        return ''
    if isinstance(v, float):
        return repr(v)
    return str(v)


def csv_bytes(rows: Sequence[Dict[str, Any]]) -> bytes:
    cols = columns(rows)
    buf = io.StringIO()
    w = csv.writer(buf, lineterminator='\n')
    w.writerow(cols)
    for r in rows:
        w.writerow([_text(r.get(c)) for c in cols])
    return buf.getvalue().encode('utf-8')


def write_index(folder: str, rows: Sequence[Dict[str, Any]]) -> List[str]:
    """Both index files (atomically each); returns their paths."""
    paths = [os.path.join(folder, INDEX_PARQUET), os.path.join(folder, INDEX_CSV)]
    _atomic(paths[0], parquet_bytes(rows))
    _atomic(paths[1], csv_bytes(rows))
    return paths


def read_index(folder: str) -> List[Dict[str, Any]]:
    """The rows of a corpus's Parquet index."""
    import pyarrow.parquet as pq
    return pq.read_table(os.path.join(folder, INDEX_PARQUET)).to_pylist()
