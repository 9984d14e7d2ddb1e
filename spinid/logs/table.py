"""Canonical flight tables on disk (Parquet, metadata preserved) and their concatenation."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pandas as pd
import pyarrow as pa
import pyarrow.parquet as pq

from spinid.atomic import atomic_output
from spinid.errors import LogError
from spinid.logs import schema

META_KEY = b"spinid"   #: Parquet key-value metadata entry holding ``df.attrs["spinid"]``
#: rows converted to Arrow and written at a time: pyarrow's default row-group size, so the
#: file is laid out as one ``pq.write_table`` would write it, without an Arrow copy of a
#: long table in full
WRITE_ROWS = 1 << 20


class TableMeta(dict):
    """``df.attrs["spinid"]``: a canonical table's metadata (sources, signals, gaps, ...).

    pandas deep-copies ``DataFrame.attrs`` into every frame and column derived from a table,
    each ``df[col]`` included; a long log's gap and segment lists made that milliseconds per
    column access (a third of a fit's time on a tiled 5-minute log). The metadata is written
    once at ingest and afterwards only replaced key by key (``meta[key] = new``), never
    mutated inside, so derived frames may share the values: a "deep" copy of a
    :class:`TableMeta` copies its top level only.
    """

    def __deepcopy__(self, memo: dict) -> TableMeta:
        return TableMeta(self)


def write_table(df: pd.DataFrame, path: str | Path) -> Path:
    """Write ``df`` (a canonical table) to Parquet atomically, with ``df.attrs["spinid"]``
    (:data:`WRITE_ROWS` rows at a time)."""
    path = Path(path)
    if schema.TIME not in df.columns or schema.SEGMENT not in df.columns:
        raise LogError(f"{path}: refusing to write a table without {schema.TIME!r} and "
                       f"{schema.SEGMENT!r} columns")
    arrow_schema = pa.Schema.from_pandas(df.iloc[:0], preserve_index=False)
    meta = dict(arrow_schema.metadata or {})
    meta.pop(b"pandas", None)
    meta[META_KEY] = json.dumps(df.attrs.get("spinid", {})).encode()
    arrow_schema = arrow_schema.with_metadata(meta)
    path.parent.mkdir(parents=True, exist_ok=True)
    with atomic_output(path) as tmp, pq.ParquetWriter(tmp, arrow_schema) as writer:
        for a in range(0, len(df), WRITE_ROWS) or [0]:
            writer.write_table(pa.Table.from_pandas(df.iloc[a:a + WRITE_ROWS], schema=arrow_schema,
                                                    preserve_index=False))
    return path


def recorded_sources(path: str | Path) -> list[dict]:
    """The ``sources`` (``{path, bytes, sha256, ...}``) a canonical Parquet table records
    (its footer only, no data read); ``[]`` for any other file or unreadable metadata."""
    try:
        meta = json.loads((pq.read_schema(path).metadata or {})[META_KEY])
        sources = meta.get("sources", [])
    except (KeyError, ValueError, AttributeError, pa.ArrowException, OSError):
        return []
    return [s for s in sources if isinstance(s, dict) and isinstance(s.get("sha256"), str)
            and isinstance(s.get("bytes"), int)] if isinstance(sources, list) else []


def check_canonical(df: pd.DataFrame, meta: dict, path: Path) -> None:
    """Refuse a table file that is not a canonical table any more (edited, truncated,
    re-sorted): fewer than 2 rows, non-numeric columns, a time column that is not float
    seconds strictly increasing within each segment (segments in order; a table of several
    logs restarts its time at each log's first segment), or whose step disagrees with the
    recorded rate.

    Raises
    ------
    LogError
        One line naming the file, the column and what is wrong.
    """
    if len(df) < 2:
        raise LogError(f"{path}: has {len(df)} row(s); a flight table needs at least 2 "
                       "samples (re-create it with `spinid ingest`)")
    for name in (schema.TIME, schema.SEGMENT):
        if name not in df.columns:
            raise LogError(f"{path}: missing column {name!r}")
    for name in df.columns:
        kind = df[name].dtype.kind
        if kind not in "fiu":
            raise LogError(f"{path}: column {name!r} holds {df[name].dtype} values, not "
                           "numbers; re-create the table with `spinid ingest`")
    t = df[schema.TIME].to_numpy()
    if t.dtype.kind != "f":
        raise LogError(f"{path}: {schema.TIME!r} is stored as {t.dtype}; the canonical time is "
                       "float seconds (integers are likely milliseconds or nanoseconds): "
                       "re-create the table with `spinid ingest`")
    bad = np.flatnonzero(~np.isfinite(t))
    if bad.size:
        raise LogError(f"{path}: {schema.TIME!r} is NaN or Inf at row {bad[0]}")
    seg_step = np.diff(df[schema.SEGMENT].to_numpy())
    step = np.diff(t)
    bad = np.flatnonzero((seg_step < 0) | ((seg_step == 0) & (step <= 0)))
    if bad.size:
        i = int(bad[0])
        raise LogError(f"{path}: {schema.TIME!r} does not increase at row {i + 1} "
                       f"({t[i]:g} s then {t[i + 1]:g} s): rows shuffled or time-reversed; "
                       "a canonical table is in time order")
    rate = meta.get("rate_hz")
    rate = rate[0] if isinstance(rate, list) and len(rate) == 1 else rate
    within = step[seg_step == 0]
    if isinstance(rate, int | float) and rate > 0 and within.size:
        median = float(np.median(within))
        if not 0.5 < median * rate < 2.0:
            raise LogError(f"{path}: {schema.TIME!r} steps by {median:g} (median) but the "
                           f"table's rate is {rate:g} Hz ({1 / rate:g} s): {schema.TIME!r} "
                           "is not in seconds")


def read_table(path: str | Path) -> pd.DataFrame:
    """Read a table written by :func:`write_table` (``attrs["spinid"]`` restored), checked
    by :func:`check_canonical`.

    The float64 columns are read one at a time into one float matrix that becomes the
    DataFrame's single block, as :func:`spinid.logs.ingest.build_table` lays a table out: a
    long table is not held as Arrow buffers and pandas blocks at once.
    """
    path = Path(path)
    try:
        pf = pq.ParquetFile(path)
        meta = pf.schema_arrow.metadata or {}
        if META_KEY not in meta:
            raise LogError(f"{path}: Parquet file is not a spinid flight table (no spinid "
                           "metadata); create it with `spinid ingest`")
        df = _frame(pf)
    except FileNotFoundError:
        raise LogError(f"{path}: no such file") from None
    except (pa.ArrowException, OSError) as exc:
        raise LogError(f"{path}: not a Parquet file ({_one_line(exc)})") from None
    try:
        attrs = json.loads(meta[META_KEY])
    except ValueError as exc:
        raise LogError(f"{path}: its spinid metadata is not valid JSON ({_one_line(exc)}); "
                       "re-create the table with `spinid ingest`") from None
    if not isinstance(attrs, dict):
        raise LogError(f"{path}: its spinid metadata is not a JSON object; re-create the "
                       "table with `spinid ingest`")
    check_canonical(df, attrs, path)
    df.attrs["spinid"] = TableMeta(attrs)
    return df


def _one_line(exc: BaseException, limit: int = 160) -> str:
    """An exception's message on one line, shortened (library messages span lines)."""
    text = " ".join(str(exc).split())
    return text if len(text) <= limit else text[:limit - 3] + "..."


def _frame(pf: pq.ParquetFile) -> pd.DataFrame:
    """The file's columns in order: float64 ones in one matrix, the others as Arrow
    converts them."""
    names = pf.schema_arrow.names
    floats = [n for n in names if pf.schema_arrow.field(n).type == pa.float64()]
    mat = np.empty((len(floats), pf.metadata.num_rows))
    for i, name in enumerate(floats):
        mat[i] = pf.read(columns=[name]).column(0).to_numpy()
    df = pd.DataFrame(mat.T, columns=floats, copy=False)
    float_names = set(floats)
    others = [n for n in names if n not in float_names]
    if others:
        rest = pf.read(columns=others).to_pandas()
        for name in others:                       # at its place in the file's order
            df.insert(names.index(name), name, rest[name])
    return df


def concat_tables(tables: list[pd.DataFrame]) -> pd.DataFrame:
    """Stack tables of several logs into one; segment ids are renumbered so they stay
    unique, ``t_s`` keeps each log's own time base, and ``attrs["spinid"]["logs"]`` lists
    every log's metadata with the segment ids it now owns."""
    if len(tables) == 1:
        return tables[0]
    if not tables:
        raise LogError("no tables to concatenate")
    cols = set(tables[0].columns)
    for t in tables[1:]:
        if set(t.columns) != cols:
            a = tables[0].attrs.get("spinid", {}).get("log", "the first log")
            b = t.attrs.get("spinid", {}).get("log", "a later log")
            diff = sorted(cols.symmetric_difference(t.columns))
            raise LogError(f"{b}: its table has different columns from {a} "
                           f"({', '.join(diff[:6])}); ingest these logs separately")
    parts, logs, offset = [], [], 0
    for t in tables:
        part = t.copy()
        part[schema.SEGMENT] = part[schema.SEGMENT] + offset
        segs = sorted(int(s) for s in part[schema.SEGMENT].unique())
        meta = dict(t.attrs.get("spinid", {}))
        meta["table_segments"] = segs
        logs.append(meta)
        offset = (segs[-1] + 1) if segs else offset
        parts.append(part)
    out = pd.concat(parts, ignore_index=True)
    out.attrs = {"spinid": TableMeta(
        logs=logs, sources=[s for m in logs for s in m.get("sources", [])],
        rate_hz=sorted({m.get("rate_hz") for m in logs}),
        warnings=[w for m in logs for w in m.get("warnings", [])])}
    return out
