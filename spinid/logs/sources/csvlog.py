"""CSV flight logs read with pandas: one table, addressed by literal column names.

The single "topic" of a CSV is ``""``; a profile's field paths are header texts (e.g.
NeuroBEM's ``"quat w"``) and its time is a column (``time = "t"``).
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pandas as pd

from spinid.logs.fieldpath import PathError
from spinid.logs.sources.base import Source, TopicData, TopicMeta

TOPIC = ""


class CsvSource(Source):
    """A CSV file with a header row."""

    format = "csv"
    family = "csv"

    def __init__(self, path: Path, msg_dirs=()) -> None:
        super().__init__(path)
        if path.stat().st_size == 0:
            raise self.fail("file is empty")
        try:
            self.frame = pd.read_csv(path, skipinitialspace=True, on_bad_lines="error")
        except (pd.errors.ParserError, UnicodeDecodeError, ValueError) as exc:
            raise self.fail(f"not a readable CSV table ({type(exc).__name__}: "
                            f"{str(exc).strip().splitlines()[-1]})") from None
        if self.frame.empty:
            raise self.fail("CSV has a header but no data rows")
        self.frame.columns = [str(c).strip() for c in self.frame.columns]
        self.topics[TOPIC] = TopicMeta(TOPIC, "csv", len(self.frame), True,
                                       tuple(self.frame.columns))
        self.start_ns = None

    def resolve(self, topic: str, path: str) -> int | None:
        if path not in self.frame.columns:
            raise PathError(f"CSV has no column {path!r} (columns: "
                            f"{', '.join(self.frame.columns)})")
        return 1

    def read(self, requests: dict[str, list[str]], *, progress: bool = False,
             vectorised: bool = True) -> dict[str, TopicData]:
        fields = {}
        for path in requests.get(TOPIC, []):
            col = pd.to_numeric(self.frame[path], errors="coerce")
            bad = col.isna() & self.frame[path].notna()
            if bad.any():
                row = int(np.flatnonzero(bad.to_numpy())[0]) + 2
                raise self.fail(f"column {path!r}: non-numeric value "
                                f"{self.frame[path].iloc[row - 2]!r} on line {row}")
            fields[path] = col.to_numpy(dtype=np.float64)[:, None]
        return {TOPIC: TopicData(None, fields)}
