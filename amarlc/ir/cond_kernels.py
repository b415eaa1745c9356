"""The compiled helpers every evaluator of a condition program inlines (the search kernel's, the runner's loop):
one definition of how a count is compared and how bits are counted, next to the opcode table they read.
Imported only by compiled loops (it loads numba)."""

from __future__ import annotations

from numba import njit

from amarlc.ir.cond_program import CMP_AT_LEAST, CMP_AT_MOST


@njit(cache=True, inline="always")
def popcount(x):
    """The number of bits set in x (flags collected, agents in a set)."""
    n = 0
    while x:
        x &= x - 1
        n += 1
    return n


@njit(cache=True, inline="always")
def compare(value, cmp, n):
    """value against n by a program's comparison code: at least, at most, else exactly."""
    if cmp == CMP_AT_LEAST:
        return value >= n
    if cmp == CMP_AT_MOST:
        return value <= n
    return value == n
