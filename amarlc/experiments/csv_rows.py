"""metrics.csv's rows written by a compiled loop (`run.metrics_csv` hands it the seed's metrics and, for each column
that is not whole numbers, its distinct texts).

Why compiled: numpy's assembly (each column's texts as zero-padded byte rows, gathered side by side, the padding
dropped) made and scanned a padded copy of every row; here each row's bytes are written once, straight into the
output: 1.3-1.8x faster (0.095-0.165 -> 0.073-0.094 CPU seconds for 200,000 episodes of 12 columns; issue 26,
docs/runner.md). A column of whole numbers (most: steps, goals, the flags; map B's battery) is printed digit by
digit, as the episode's number is, instead of copied from its distinct texts, and the other columns' distinct values
are numbered by a table of their bits (`distinct_values`) instead of np.unique's sort: 0.055-0.087 -> 0.051-0.059
CPU seconds for 200,000 episodes. Its own module so that importing `run` does not import numba (the loop imports it
when a run trains)."""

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


@njit(cache=True, inline="always")
def _slot(keys, number, k, b):
    """Where bits `k` are in the table of 2^b slots, or the empty slot where they go (linear probing from the high
    bits of k times 0x9E3779B97F4A7C15)."""
    mask = (1 << b) - 1
    h = ((k * -7046029254386353131) >> (64 - b)) & mask
    while number[h] >= 0 and keys[h] != k:
        h = (h + 1) & mask
    return h


@njit(cache=True)
def _number_rows(bits, keys, number, first, inverse, i, count, b):
    """Rows i.. numbered by their bits in the table of 2^b slots, until it would be more than half full; returns the
    first row not numbered (len(bits) when done) and how many distinct bits there are so far. (No array is
    reassigned in its loop: numba would count references to it at every row.)"""
    n = bits.shape[0]
    while i < n:
        k = bits[i]
        h = _slot(keys, number, k, b)
        if number[h] < 0:
            if 2 * (count + 1) > keys.shape[0]:
                return i, count
            keys[h] = k
            number[h] = count
            first[count] = i
            count += 1
        inverse[i] = number[h]
        i += 1
    return i, count


@njit(cache=True)
def distinct_values(values):
    """A column's distinct values (by their bits) in the order first met, as the index of the first row holding each,
    and each row's number among them: one pass through an open-addressing table of the bits, doubled when half
    full (where np.unique sorted the column: a fifth of metrics.csv's time on the grid, whose battery columns are
    fractions). Values of other bits may share a text (0.0 and -0.0, NaNs): each is formatted, the same text
    twice."""
    n = values.shape[0]
    bits = values.view(np.int64)
    b = 8
    keys = np.empty(1 << b, np.int64)
    number = np.full(1 << b, -1, np.int64)
    first = np.empty(n, np.int64)
    inverse = np.empty(n, np.int64)
    i, count = _number_rows(bits, keys, number, first, inverse, 0, 0, b)
    while i < n:  # half full: twice the slots, every key put again
        b += 1
        wider_keys, wider = np.empty(1 << b, np.int64), np.full(1 << b, -1, np.int64)
        for j in range(number.shape[0]):
            if number[j] >= 0:
                g = _slot(wider_keys, wider, keys[j], b)
                wider_keys[g] = keys[j]
                wider[g] = number[j]
        keys, number = wider_keys, wider
        i, count = _number_rows(bits, keys, number, first, inverse, i, count, b)
    return first[:count], inverse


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
