"""Per-sample formulas over long sample stacks, evaluated a block of rows at a time.

A formula applied to a whole log at once (rotation matrices ``(n, 3, 3)``, the terms of the
residuals of eqs. 9-10) creates several temporaries as long as the log; evaluated block by
block it holds one block's worth of them. Each row's arithmetic is the same, so the result
equals the whole-stack evaluation; every block is made C-contiguous first, so the rounding
does not depend on the inputs' memory layout either (column views of a table are strided).
"""

from __future__ import annotations

from collections.abc import Callable

import numpy as np

#: rows per block (a few MB of temporaries per (n, 3) intermediate)
BLOCK_ROWS = 1 << 15


def map_rows(fn: Callable[..., np.ndarray], *arrays: np.ndarray | None,
             block: int = BLOCK_ROWS) -> np.ndarray:
    """``fn(*blocks)`` for consecutive blocks of rows of ``arrays`` (equally long stacks
    ``(n, ...)``, or ``None`` passed through), stacked into one ``(n, ...)`` array.

    ``fn`` must treat rows independently (no derivatives or means over rows).
    """
    n = len(next(a for a in arrays if a is not None))
    out = None
    for a in range(0, n, block) or [0]:
        part = np.asarray(fn(*(None if x is None else np.ascontiguousarray(x[a:a + block])
                               for x in arrays)))
        if out is None:
            out = np.empty((n, *part.shape[1:]), dtype=part.dtype)
        out[a:a + len(part)] = part
    return out
