"""amarlc.jit: the copy propagation's analysis on bit sets (`available_copies`) finds exactly the copies numba's
own (`ir_utils.copy_propagate`) finds, on loops that inline helpers, and a loop compiled with the pass computes
what the plain Python function does. (bench/jit.py checks the same on the runner's loop, cold.)"""

from __future__ import annotations

import collections

import numpy as np
import pytest
from numba import njit, types
from numba.core import ir_utils
from numba.core.compiler import CompilerBase, DefaultPassBuilder, run_frontend
from numba.core.compiler_machinery import FunctionPass, register_pass
from numba.core.typed_passes import NopythonTypeInference

from amarlc import jit

pytestmark = pytest.mark.skipif(jit.LoopCompiler is None, reason="a numba without the internals the pass uses")

_SEEN: list = []


@register_pass(mutates_CFG=False, analysis_only=True)
class _BothAnalyses(FunctionPass):
    """Where amarlc's pass runs: numba's analysis and the bit sets', kept for the test to compare."""

    _name = "amarlc_test_both_copy_analyses"

    def __init__(self):
        FunctionPass.__init__(self)

    def run_pass(self, state):
        theirs, _ = ir_utils.copy_propagate(state.func_ir.blocks, state.typemap)
        _SEEN.append((theirs, jit.available_copies(state.func_ir.blocks, state.typemap)))
        return False


class _Comparing(CompilerBase):
    def define_pipelines(self):
        pm = DefaultPassBuilder.define_nopython_pipeline(self.state)
        pm.add_pass_after(_BothAnalyses, NopythonTypeInference)
        pm.finalize()
        return [pm]


@njit(inline="always")
def _bump(a, i, v):
    a[i] += v
    return a[i]


@njit(inline="always")
def _pick(a, b, first):
    c = a if first else b
    return c


@njit(inline="always")
def _drain(total, i):
    while total > 5.0 and i < 3:
        total -= 1.0
        i += 1
    return total


def _loop(x, y, n):
    """Copies of arrays through inlined helpers, in loops and branches; an in-place update of an array (which
    kills the copies of it); a helper inlined twice."""
    total = 0.0
    z = x
    for i in range(n):
        w = _pick(x, y, i % 2 == 0)
        total += _bump(w, i % w.shape[0], 1.0)
        if total > 10.0:
            z = y
        z += 1.0
        u = x
        if i % 3 == 0:
            x += 0.5  # kills the copy u = x
        total += u[1]
        total = _drain(total, i)
        v = _pick(y, x, total > 2.0)
        total += v[0]
    return total + z.sum()


def _inputs():
    return np.arange(5.0), np.linspace(0.0, 1.0, 5), 23


@pytest.mark.parametrize("fn", [_loop, _pick.py_func, _drain.py_func])
def test_the_bit_sets_find_numbas_available_copies(fn):
    _SEEN.clear()
    compiled = njit(pipeline_class=_Comparing)(fn)
    args = {_loop: _inputs(), _drain.py_func: (9.0, 0)}.get(fn, (np.zeros(2), np.ones(2), True))
    compiled(*args)
    assert _SEEN
    for theirs, mine in _SEEN:
        assert mine == theirs
    if fn is _loop:  # not a vacuous comparison: copies available in most blocks
        assert sum(1 for copies in mine.values() if copies) > len(mine) // 2


def _reassigning(a, b, n):
    """Plain Python whose variables are assigned again in loops and branches (the IR before numba's SSA form, where
    a copy is killed in a block that assigns its source or its target)."""
    c = a
    for i in range(n):
        d = c
        if i % 2:
            c = b
            a += d
        else:
            b = a
            d = b
        while d is not c:
            d = c
            c = a
        a = d
    return a + b + c


@pytest.mark.parametrize("kind", [types.float64, types.float64[:]])  # numbers; arrays (+= updates them in place)
@pytest.mark.parametrize("fn", [_reassigning, _loop])
def test_the_bit_sets_agree_on_ir_with_reassignments(fn, kind):
    blocks = run_frontend(fn).blocks
    typemap = collections.defaultdict(lambda: kind)
    theirs, _ = ir_utils.copy_propagate(blocks, typemap)
    mine = jit.available_copies(blocks, typemap)
    assert mine == theirs and sum(map(len, mine.values())) > 0


def test_a_loop_compiled_with_the_pass_computes_what_python_does():
    x, y, n = _inputs()
    want = _loop(x.copy(), y.copy(), n)
    got = njit(pipeline_class=jit.LoopCompiler)(_loop)(x.copy(), y.copy(), n)
    assert got == want
