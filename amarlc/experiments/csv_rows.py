"""metrics.csv's rows written by a compiled loop (`run.metrics_csv` hands it the seed's metrics and, for each column
that is not whole numbers, its distinct texts).

Why compiled: numpy's assembly (each column's texts as zero-padded byte rows, gathered side by side, the padding
dropped) made and scanned a padded copy of every row; here each row's bytes are written once, straight into the
output: 1.3-1.8x faster (0.095-0.165 -> 0.073-0.094 CPU seconds for 200,000 episodes of 12 columns; issue 26,
docs/runner.md). A column of whole numbers (most: steps, battery, goals, flags) is printed digit by digit, as the
episode's number is, where it had been sorted into distinct values and copied from their texts (0.07-0.11 -> 0.04
CPU seconds). Its own module so that importing `run` does not import numba (the loop imports it when a run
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


@njit(cache=True, inline="always")
def _put_int(out, at, v):
    """`str(v)` into out[at:], returning where it ends."""
    if v < 0:
        out[at] = 45  # "-"
        at += 1
        v = -v
    d = _digits(v)
    for x in range(d - 1, -1, -1):
        out[at + x] = 48 + v % 10
        v //= 10
    return at + d


@njit(cache=True)
def csv_rows(seed_text, m, whole, where, first, starts, lengths, text, widest):
    """A seed's rows: `seed_text` (its number and a comma), the episode's number and a comma, then each column c,
    followed by a comma (the last by a newline): where whole[c] (its values are whole numbers under 2^53), its value
    m[r, c] as `str(int(x))`; else its text number where[c, r], entry first[c] + where[c, r] of `starts` and
    `lengths`, its bytes in `text` (each text ends with its separator). `widest`: the most bytes a row of the
    columns takes (their separators too), so that the output is allocated before the rows are written, in one
    pass. Returns the rows' bytes as one uint8 array."""
    E, C = m.shape
    S = seed_text.shape[0]
    out = np.empty(E * (S + _digits(E) + 1 + widest), np.uint8)
    at = 0
    for r in range(E):
        for x in range(S):
            out[at + x] = seed_text[x]
        at += S
        at = _put_int(out, at, r)
        out[at] = 44  # ","
        at += 1
        for c in range(C):
            if whole[c]:
                at = _put_int(out, at, np.int64(m[r, c]))
                out[at] = 10 if c == C - 1 else 44  # "\n" or ","
                at += 1
            else:
                k = first[c] + where[c, r]
                s, n = starts[k], lengths[k]
                for x in range(n):
                    out[at + x] = text[s + x]
                at += n
    return out[:at]
