"""metrics.csv's rows written by a compiled loop (`run.metrics_csv` hands it each column's distinct texts).

Why compiled: numpy's assembly (each column's texts as zero-padded byte rows, gathered side by side, the padding
dropped) made and scanned a padded copy of every row; here each row's bytes are copied once, straight into the
output: 1.3-1.8x faster (0.095-0.165 -> 0.073-0.094 CPU seconds for 200,000 episodes of 12 columns; issue 26,
docs/runner.md). Its own module so that importing `run` does not import numba (the loop imports it when a run
trains)."""

from __future__ import annotations

import numpy as np
from numba import njit


@njit(cache=True)
def _digits(x):
    d = 1
    while x >= 10:
        x //= 10
        d += 1
    return d


@njit(cache=True)
def csv_rows(seed_text, where, first, starts, lengths, text):
    """A seed's rows: `seed_text` (its number and a comma), the episode's number and a comma, then column c's
    text number where[c, r] (each text ends with its separator): entry first[c] + where[c, r] of `starts` and
    `lengths`, its bytes in `text`. Returns the rows' bytes as one uint8 array."""
    C, E = where.shape
    S = seed_text.shape[0]
    total = 0
    for r in range(E):
        total += S + _digits(r) + 1
        for c in range(C):
            total += lengths[first[c] + where[c, r]]
    out = np.empty(total, np.uint8)
    at = 0
    for r in range(E):
        for x in range(S):
            out[at + x] = seed_text[x]
        at += S
        d = _digits(r)
        v = r
        for x in range(d - 1, -1, -1):
            out[at + x] = 48 + v % 10
            v //= 10
        out[at + d] = 44  # ","
        at += d + 1
        for c in range(C):
            k = first[c] + where[c, r]
            s, n = starts[k], lengths[k]
            for x in range(n):
                out[at + x] = text[s + x]
            at += n
    return out
